//! The objects of a frame (`objects/<frame:06>.json`): every `[[object]]`'s class, instance,
//! oriented 3D box (centre, size, yaw and the full rotation) in the world and in each sensor's
//! frame, its velocity, and how many of each sensor's points, pixels or readings hit it.

use serde_json::{json, Value};

use crate::pose::{Pose, Trajectory};
use crate::product::{CloudFormat, Product, Values};
use crate::scene::ObjectBox;

/// The folder (and pseudo-sensor name) of the objects' files.
pub const FOLDER: &str = "objects";

/// How many of a sensor's products' points, pixels or readings lie on each instance:
/// `(instance, count)` for the instances seen, ascending.
pub fn hits<'a>(products: impl Iterator<Item = &'a Product>) -> Vec<(u16, u64)> {
    let mut counts = std::collections::BTreeMap::<u16, u64>::new();
    let mut add = |i: u16| *counts.entry(i).or_default() += 1;
    for p in products {
        match p {
            Product::Cloud { format: CloudFormat::Ply, points } => points.iter().for_each(|p| add(p.instance)),
            Product::Png16 { kind, image } if kind == "instance" => image.data.iter().for_each(|&i| add(i)),
            Product::Table { table, .. } => {
                if let Some(Values::Int(v)) = table.columns.iter().find(|c| c.name == "instance").map(|c| &c.values) {
                    v.iter().for_each(|&i| add(i as u16));
                }
            }
            _ => {}
        }
    }
    counts.into_iter().filter(|(i, _)| *i != 0).collect()
}

fn pose_json(p: &Pose) -> Value {
    let t = p.translation;
    let x = p.rotation * glam::DVec3::X;
    json!({ "centre": [t.x, t.y, t.z], "yaw_rad": x.y.atan2(x.x), "quaternion_xyzw": p.quat_xyzw() })
}

/// The objects of frame `frame` at time `t` (s) for a rig on `trajectory` with `sensors`
/// (name, mount): `hits[k]` is sensor `k`'s count per instance.
pub fn frame_json(
    trajectory: &Trajectory,
    sensors: &[(&str, Pose)],
    boxes: &[ObjectBox],
    (frame, t): (u32, f64),
    hits: &[Vec<(u16, u64)>],
) -> Value {
    let rig = trajectory.pose_at(t);
    let objects: Vec<Value> = boxes
        .iter()
        .map(|b| {
            let world = b.at(t);
            let twist = b.motion.twist_at(t);
            let v = b.motion.point_velocity(t, world.translation);
            let mut box_world = pose_json(&world);
            let size = b.size_at(t);
            box_world["size"] = json!([size.x, size.y, size.z]);
            let sensors: serde_json::Map<String, Value> = sensors
                .iter()
                .zip(hits)
                .map(|((name, mount), h)| {
                    let local = rig.compose(mount).inverse().compose(&world);
                    let mut v = pose_json(&local);
                    v["hits"] = json!(h.iter().find(|(i, _)| *i == b.instance).map_or(0, |(_, n)| *n));
                    (name.to_string(), v)
                })
                .collect();
            json!({
                "name": b.name, "instance": b.instance, "class": b.class,
                "box": box_world,
                "velocity_m_s": [v.x, v.y, v.z],
                "angular_velocity_rad_s": [twist.angular.x, twist.angular.y, twist.angular.z],
                "sensors": sensors,
            })
        })
        .collect();
    json!({
        "frame": frame, "time_s": t,
        "frames": "box centre and size (length, width, height along the object's x, y, z) in the world; yaw of its x axis about z; per sensor the same in the sensor's body frame (x forward, y left, z up) and the points, pixels or readings on it",
        "objects": objects,
    })
}
