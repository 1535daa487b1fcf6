//! The scene file's key machinery that every table shares: the error context that names the
//! file and the key ([`Ctx`]), the pose keys of mounts and keyframes ([`PoseKeys`]), the
//! declarative key tables ([`table`]) the docs and `crate::schema` are made from.

pub mod table;

use serde::de::DeserializeOwned;

use crate::error::{Error, Result};
use crate::pose::{Pose, MAX_COORDINATE_M};
use std::path::Path;

use table::{key_table, numbers};

/// Context for config errors: the file and the key path under construction.
#[derive(Debug, Clone)]
pub struct Ctx<'a> {
    /// The scene file.
    pub path: &'a Path,
    /// Dotted key prefix, e.g. `sensor[0]`.
    pub key: String,
}

impl<'a> Ctx<'a> {
    /// A context for `path` at the top level.
    pub fn new(path: &'a Path) -> Self {
        Ctx { path, key: String::new() }
    }
    /// Child context `prefix.key`.
    pub fn at(&self, key: &str) -> Ctx<'a> {
        let key = match (self.key.is_empty(), key.starts_with('[')) {
            (true, _) => key.to_string(),
            (false, true) => format!("{}{key}", self.key),
            (false, false) => format!("{}.{key}", self.key),
        };
        Ctx { path: self.path, key }
    }
    /// An error at this context's key (or at `key` below it when non-empty).
    pub fn err(&self, key: &str, message: impl Into<String>) -> Error {
        let key = if key.is_empty() { self.key.clone() } else { self.at(key).key };
        Error::config(self.path, key, message)
    }
    /// Deserializes `value` into `T`, naming the failing field in the error.
    pub fn parse<T: DeserializeOwned>(&self, value: toml::Value) -> Result<T> {
        serde_path_to_error::deserialize(value).map_err(|e| {
            let inner = e.path().to_string();
            let key = if inner == "." || inner.is_empty() { String::new() } else { inner };
            self.err(&key, e.into_inner().to_string())
        })
    }
    /// Sets `*dst` to `v` when the key was given, after checking it is within `lo..=hi`.
    pub fn set<T: Copy + Into<f64>>(&self, dst: &mut T, v: Option<T>, key: &str, lo: f64, hi: f64) -> Result<()> {
        if let Some(v) = v {
            self.range(key, v.into(), lo, hi)?;
            *dst = v;
        }
        Ok(())
    }

    /// Checks that `v` is finite and within `lo..=hi`.
    pub fn range(&self, key: &str, v: f64, lo: f64, hi: f64) -> Result<()> {
        if v.is_finite() && v >= lo && v <= hi {
            Ok(())
        } else {
            Err(self.err(key, format!("{v} is out of range: allowed {lo} to {hi}")))
        }
    }
}

key_table! {
    /// Pose keys of a mount, a mesh placement or a keyframe: `translation` (m) and
    /// `rotation_deg` or `rotation` (rad), roll, pitch, yaw with R = Rz·Ry·Rx.
    pub struct PoseKeys("pose") {
        translation: [f64; 3], "m", "`[0, 0, 0]`", numbers(-MAX_COORDINATE_M, MAX_COORDINATE_M, 3, 3), "position in the parent frame";
        rotation_deg: [f64; 3], "°", "`[0, 0, 0]`", numbers(f64::NEG_INFINITY, f64::INFINITY, 3, 3), "roll, pitch, yaw (R = Rz·Ry·Rx); not with `rotation`";
        rotation: [f64; 3], "rad", "`[0, 0, 0]`", numbers(f64::NEG_INFINITY, f64::INFINITY, 3, 3), "roll, pitch, yaw in radians; not with `rotation_deg`";
    }
}

/// Parses a table holding only pose keys (`translation`, `rotation_deg` or `rotation`).
pub fn parse_pose(table: toml::Table, ctx: &Ctx) -> Result<Pose> {
    PoseKeys::read(table, ctx)?.pose(ctx)
}

impl PoseKeys {
    /// Removes the pose keys from `table` and validates them.
    pub fn take(table: &mut toml::Table, ctx: &Ctx) -> Result<Pose> {
        PoseKeys::read(table::take_keys(table, &PoseKeys::TABLE), ctx)?.pose(ctx)
    }

    fn pose(&self, ctx: &Ctx) -> Result<Pose> {
        let t = self.translation.unwrap_or([0.0; 3]);
        let rpy = match (self.rotation_deg, self.rotation) {
            (Some(_), Some(_)) => return Err(ctx.err("rotation", "give `rotation_deg` or `rotation`, not both")),
            (Some(d), None) => d.map(f64::to_radians),
            (None, Some(r)) => r,
            (None, None) => [0.0; 3],
        };
        Ok(Pose::from_rpy(t, rpy))
    }
}
