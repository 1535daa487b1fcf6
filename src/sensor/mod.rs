//! Sensors: each kind is a folder (`camera/`, `lidar/`, …) holding its configuration and key
//! table (`mod.rs`), its passes' WGSL beside their Rust twins (`<kind>.wgsl`, `twin.rs`), the
//! parameter structs both share (`layout.rs`) and whatever only it needs. What several kinds
//! use lives in [`shared`]; what a sensor is to the run, in [`plugin`]. A kind is added by its
//! folder and one line in the `kinds!` registry below, which declares its module and lists its
//! `KIND` in [`KINDS`] (rustfmt does not follow modules declared in a macro: `./dev fmt`
//! formats the kinds' folders too).

pub mod plugin;
pub mod shared;

use crate::engine::wgsl::ShaderSource;
use crate::error::Result;
use crate::keys::Ctx;
use plugin::{Kind, SensorConfig};

/// Declares each kind's folder as a module and lists its `KIND` in [`KINDS`].
macro_rules! kinds {
    ($($kind:ident,)*) => {
        $(pub mod $kind;)*

        /// Every `kind` the scene file accepts, in the order the docs list them.
        pub const KINDS: &[&Kind] = &[$(&$kind::KIND),*];
    };
}

// The registry: one line a kind.
kinds! {
    camera,
    lidar,
    sonar,
    structured_light,
    tof,
    stereo,
    light_striper,
    ir_proximity,
    odometry,
    occupancy_grid,
}

/// The names of [`KINDS`], for messages.
pub fn kind_names() -> Vec<&'static str> {
    KINDS.iter().map(|k| k.name).collect()
}

/// Parses the kind-specific keys of a `[[sensor]]` table.
pub fn parse_config(kind: &str, table: toml::Table, ctx: &Ctx) -> Result<Box<dyn SensorConfig>> {
    match KINDS.iter().find(|k| k.name == kind) {
        Some(k) => (k.parse)(table, ctx),
        None => {
            Err(ctx.err("kind", format!("unknown sensor kind {kind:?}; expected one of {}", kind_names().join(", "))))
        }
    }
}

/// Every shader of the project once: the cast core's and each kind's.
pub fn shaders() -> Vec<&'static ShaderSource> {
    let mut out: Vec<&'static ShaderSource> = vec![&crate::cast::RAYCAST_SHADER];
    for s in KINDS.iter().flat_map(|k| k.shaders.iter()) {
        if !out.iter().any(|o| o.name == s.name) {
            out.push(s);
        }
    }
    out
}
