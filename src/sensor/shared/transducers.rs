//! Where a sensor's transducers sit in its frame, shared by the sensors made of several small
//! beams (sonar, IR proximity): one at the mount, a `ring` facing outward, or an `array` of
//! explicit poses. Each transducer's frame has x along its beam axis. The kinds embed the
//! `ring` and `array` keys ([`TransducerKeys`]); a `ring` table has the keys of [`RingKeys`]:
//!
//! | key | unit | default | allowed | meaning |
//! |---|---|---|---|---|
//! | `count` | – | required | 1 to 256 | transducers; transducer i at azimuth `start_deg` + 360°·i/count |
//! | `radius_m` | m | 0.2 | 0 to 10 | ring radius |
//! | `height_m` | m | 0 | -10 to 10 | height above the sensor frame's origin |
//! | `start_deg` | ° | 0 | -360 to 360 | azimuth of transducer 0 (0 = the sensor's x axis) |
//!
//! and each table of an `array` the pose keys ([`PoseKeys`], in the sensor frame, x along the beam):
//!
//! | key | unit | default | allowed | meaning |
//! |---|---|---|---|---|
//! | `translation` | m | `[0, 0, 0]` | 3 numbers, each -1e7 to 1e7 | position in the parent frame |
//! | `rotation_deg` | ° | `[0, 0, 0]` | 3 finite numbers | roll, pitch, yaw (R = Rz·Ry·Rx); not with `rotation` |
//! | `rotation` | rad | `[0, 0, 0]` | 3 finite numbers | roll, pitch, yaw in radians; not with `rotation_deg` |
//!
//! `ring` and `array` exclude each other; with neither, one transducer sits at the mount.

use crate::error::Result;
use crate::keys::table::{int, key_table, num, Allowed};
use crate::keys::{parse_pose, Ctx, PoseKeys};
use crate::pose::Pose;

key_table! {
    /// The transducer layout's keys, embedded in the sonar's and the IR proximity sensor's.
    pub struct TransducerKeys("transducers") {
        ring: toml::Table, "–", "none", Allowed::Table(&RingKeys::TABLE),
            "transducers evenly spaced on a circle, facing outward (not with `array`; with neither, one at the mount)";
        array: Vec<toml::Table>, "–", "none", Allowed::Tables(&PoseKeys::TABLE),
            "1 to 256 transducers at explicit poses in the sensor frame, x along the beam (not with `ring`)";
    }
}

key_table! {
    /// A `ring` table's keys.
    pub struct RingKeys("ring") {
        count: u32, "–", "required", int(1, 256), "transducers; transducer i at azimuth `start_deg` + 360°·i/count";
        radius_m: f64, "m", "0.2", num(0.0, 10.0), "ring radius";
        height_m: f64, "m", "0", num(-10.0, 10.0), "height above the sensor frame's origin";
        start_deg: f64, "°", "0", num(-360.0, 360.0), "azimuth of transducer 0 (0 = the sensor's x axis)";
    }
}

/// Ring geometry.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Ring {
    /// Transducers, evenly spaced.
    pub count: u32,
    /// Ring radius, m.
    pub radius_m: f64,
    /// Height above the sensor frame origin, m.
    pub height_m: f64,
    /// Azimuth of transducer 0, °.
    pub start_deg: f64,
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
    pub fn parse(keys: TransducerKeys, ctx: &Ctx) -> Result<Transducers> {
        let mut t = Transducers::default();
        if let Some(table) = keys.ring {
            let rc = ctx.at("ring");
            let r = RingKeys::read(table, &rc)?;
            let Some(count) = r.count else {
                return Err(rc.err("count", "missing: give the ring's transducers, 1 to 256"));
            };
            t.ring = Some(Ring {
                count,
                radius_m: r.radius_m.unwrap_or(0.2),
                height_m: r.height_m.unwrap_or(0.0),
                start_deg: r.start_deg.unwrap_or(0.0),
            });
        }
        if let Some(items) = keys.array {
            if t.ring.is_some() {
                return Err(ctx.err("array", "give `ring` or `array`, not both"));
            }
            if items.is_empty() || items.len() > 256 {
                return Err(ctx.err("array", "1 to 256 transducers"));
            }
            let poses = items
                .into_iter()
                .enumerate()
                .map(|(i, t)| parse_pose(t, &ctx.at(&format!("array[{i}]"))))
                .collect::<Result<Vec<_>>>()?;
            t.array = Some(poses);
        }
        Ok(t)
    }

    /// The keys of this layout.
    pub fn keys(&self) -> TransducerKeys {
        let table = |m: serde_json::Map<String, serde_json::Value>| toml::Table::try_from(m).unwrap_or_default();
        let ring = self.ring.map(|r| {
            let (count, radius_m, height_m, start_deg) = (r.count, r.radius_m, r.height_m, r.start_deg);
            let keys = RingKeys {
                count: Some(count),
                radius_m: Some(radius_m),
                height_m: Some(height_m),
                start_deg: Some(start_deg),
            };
            table(keys.to_json())
        });
        let array = self.array.as_ref().map(|a| a.iter().map(|p| table(PoseKeys::of(p).to_json())).collect());
        TransducerKeys { ring, array }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The module doc shows the `ring` and `array` tables as declared.
    #[test]
    fn module_doc_shows_the_tables() {
        let doc: String = include_str!("transducers.rs")
            .lines()
            .filter_map(|l| l.strip_prefix("//! "))
            .map(|l| format!("{l}\n"))
            .collect();
        for t in [&RingKeys::TABLE, &PoseKeys::TABLE] {
            assert!(doc.contains(&t.markdown()), "the module doc lacks the {} table:\n{}", t.name, t.markdown());
        }
    }
}
