//! Sensors: each kind is a folder (`camera/`, `lidar/`, …) holding its configuration and key
//! table (`mod.rs`), its passes' WGSL beside their Rust twins (`<kind>.wgsl`, `twin.rs`), the
//! parameter structs both share (`layout.rs`) and whatever only it needs. What several kinds
//! use lives in [`shared`]; what a sensor is to the run, in [`plugin`]. A kind is added by its
//! folder and one line in [`KINDS`].

pub mod camera;
pub mod ir_proximity;
pub mod lidar;
pub mod light_striper;
pub mod odometry;
pub mod plugin;
pub mod shared;
pub mod sonar;
pub mod stereo;
pub mod structured_light;
pub mod tof;

use crate::engine::wgsl::ShaderSource;
use crate::error::Result;
use crate::keys::Ctx;
use plugin::{Kind, SensorConfig};

/// Every `kind` the scene file accepts, in the order the docs list them.
pub const KINDS: &[&Kind] = &[
    &camera::KIND,
    &lidar::KIND,
    &sonar::KIND,
    &structured_light::KIND,
    &tof::KIND,
    &stereo::KIND,
    &light_striper::KIND,
    &ir_proximity::KIND,
    &odometry::KIND,
];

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
