//! The scene file's key machinery that every table shares: the error context that names the
//! file and the key ([`Ctx`]), the pose keys of mounts and keyframes ([`PoseKeys`]), the
//! declarative key tables ([`table`]) the docs and `crate::schema` are made from.

pub mod ctx;
pub mod table;

pub use ctx::Ctx;

use crate::error::Result;
use crate::pose::{Pose, MAX_COORDINATE_M};

use table::{key_table, numbers};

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
    /// The keys of `pose`: its translation and roll, pitch, yaw in radians.
    pub fn of(pose: &Pose) -> PoseKeys {
        PoseKeys { translation: Some(pose.translation.to_array()), rotation_deg: None, rotation: Some(pose.rpy()) }
    }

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
