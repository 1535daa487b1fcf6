//! Where a sensor's transducers sit in its frame, shared by the sensors made of several small
//! beams (sonar, IR proximity): one at the mount, a `ring` facing outward, or an `array` of
//! explicit poses. Each transducer's frame has x along its beam axis.
//!
//! | key | default | allowed |
//! |---|---|---|
//! | `ring` | none | `{ count = N, radius_m = 0.2, height_m = 0, start_deg = 0 }`: N (1..256) facing outward, radius 0..10 m, height −10..10 m, start −360..360° |
//! | `array` | none | `[{ translation, rotation_deg }, …]`: 1..256 transducers at explicit poses (x = axis) |
//!
//! `ring` and `array` exclude each other; with neither, one transducer sits at the mount.

use serde::Deserialize;

use crate::error::Result;
use crate::keys::Ctx;
use crate::pose::Pose;

/// Ring geometry.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Ring {
    /// Transducers, evenly spaced.
    pub count: u32,
    /// Ring radius, m.
    #[serde(default = "default_ring_radius")]
    pub radius_m: f64,
    /// Height above the sensor frame origin, m.
    #[serde(default)]
    pub height_m: f64,
    /// Azimuth of transducer 0, °.
    #[serde(default)]
    pub start_deg: f64,
}

fn default_ring_radius() -> f64 {
    0.2
}

/// The transducer layout of a sensor: a ring, an array, or (neither) one at the origin.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Transducers {
    /// Ring, or a single transducer at the mount.
    pub ring: Option<Ring>,
    /// Transducers at explicit poses in the sensor frame (x = axis), instead of a ring.
    pub array: Option<Vec<Pose>>,
}

impl Transducers {
    /// Validates the `ring` and `array` keys of a `[[sensor]]` table (errors name the file and
    /// the key, `ring.count`, `array[2].rotation_deg`…).
    pub fn parse(ring: Option<Ring>, array: Option<Vec<toml::Table>>, ctx: &Ctx) -> Result<Transducers> {
        let mut t = Transducers::default();
        if let Some(r) = ring {
            let rc = ctx.at("ring");
            rc.range("count", r.count as f64, 1.0, 256.0)?;
            rc.range("radius_m", r.radius_m, 0.0, 10.0)?;
            rc.range("height_m", r.height_m, -10.0, 10.0)?;
            rc.range("start_deg", r.start_deg, -360.0, 360.0)?;
            t.ring = Some(r);
        }
        if let Some(items) = array {
            if t.ring.is_some() {
                return Err(ctx.err("array", "give `ring` or `array`, not both"));
            }
            if items.is_empty() || items.len() > 256 {
                return Err(ctx.err("array", "1 to 256 transducers"));
            }
            let poses = items
                .into_iter()
                .enumerate()
                .map(|(i, t)| crate::keys::parse_pose(t, &ctx.at(&format!("array[{i}]"))))
                .collect::<Result<Vec<_>>>()?;
            t.array = Some(poses);
        }
        Ok(t)
    }

    /// Transducers.
    pub fn count(&self) -> u32 {
        match (&self.array, self.ring) {
            (Some(a), _) => a.len() as u32,
            (None, Some(r)) => r.count,
            (None, None) => 1,
        }
    }

    /// Transducer poses in the sensor frame: the array, a ring facing outward, or one at the
    /// origin.
    pub fn local_poses(&self) -> Vec<Pose> {
        match (&self.array, self.ring) {
            (Some(a), _) => a.clone(),
            (None, Some(r)) => (0..r.count)
                .map(|i| {
                    let a = (r.start_deg + 360.0 * i as f64 / r.count as f64).to_radians();
                    Pose::from_rpy([r.radius_m * a.cos(), r.radius_m * a.sin(), r.height_m], [0.0, 0.0, a])
                })
                .collect(),
            (None, None) => vec![Pose::IDENTITY],
        }
    }

    /// The transducers' frames `<name>_<i>` in the sensor frame `name` (for `/tf_static`).
    pub fn frames(&self, name: &str) -> Vec<(String, Pose)> {
        self.local_poses().into_iter().enumerate().map(|(i, p)| (format!("{name}_{i}"), p)).collect()
    }

    /// Height of the ring above the sensor frame (0 without one), m.
    pub fn height_m(&self) -> f64 {
        self.ring.map_or(0.0, |r| r.height_m)
    }
}
