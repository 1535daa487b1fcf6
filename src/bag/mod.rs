//! ROS 2 bags: `render --bag` writes the run as a rosbag2 folder (`metadata.yaml` and
//! `bag_0.mcap`, storage `mcap`, serialization `cdr`) that `ros2 bag`, RViz and Foxglove open.
//!
//! A sensor says what it publishes as typed data ([`crate::product::Topic`]); this module maps
//! that to ROS messages ([`topics`]) and holds what they share: the message types ([`msgs`]),
//! stamps, the common messages (images, camera info, point clouds) and the writer ([`write`]).
//!
//! Stamps are the frame's simulated time after [`EPOCH_UNIX_S`] (2024-01-01T00:00:00Z), so a
//! run's frame at t = 0.1 s is stamped 1704067200.100000000. Frames: `world` → `base_link`
//! (the rig) on `/tf` every frame, `base_link` → `<sensor>` (its mount) on `/tf_static`, and a
//! sensor's own child frames (a camera's `<sensor>_optical`, a sonar's `<sensor>_<i>`).

pub mod msgs;
pub mod topics;
pub mod write;

use crate::error::{Error, Result};
use crate::pose::{Pose, Trajectory};
use crate::product::topic::Intrinsics;
use crate::product::{ImageF32, ImageU16};
use msgs::{Header, RosMsg};

/// Unix time of simulated time 0, s: 2024-01-01T00:00:00Z.
pub const EPOCH_UNIX_S: u64 = 1_704_067_200;

pub use crate::pose::{BASE_LINK, WORLD};

/// One serialized message on a topic.
#[derive(Debug, Clone)]
pub struct Message {
    /// The topic, `/…`.
    pub topic: String,
    /// Its type.
    pub kind: &'static msgs::MsgType,
    /// Nanoseconds since the Unix epoch (the header stamp): the log time.
    pub stamp_ns: u64,
    /// CDR bytes, encapsulation header first.
    pub data: Vec<u8>,
}

impl Message {
    /// Serializes `msg` (little-endian CDR) onto `topic` at `stamp`.
    pub fn new<M: RosMsg>(topic: impl Into<String>, stamp: msgs::Time, msg: &M) -> Message {
        // The structs hold only CDR-expressible fields, so encoding cannot fail.
        let data = cdr::serialize::<_, _, cdr::CdrLe>(msg, cdr::Infinite).unwrap_or_default();
        Message { topic: topic.into(), kind: M::TYPE, stamp_ns: stamp.nanos(), data }
    }
}

/// Decodes a message's CDR bytes (as [`Message::data`] holds them).
pub fn decode<M: RosMsg>(data: &[u8]) -> std::result::Result<M, String> {
    cdr::deserialize::<M>(data).map_err(|e| format!("{}: {e}", M::TYPE.name))
}

/// The stamp of simulated time `t_s`.
pub fn stamp(t_s: f64) -> msgs::Time {
    let ns = (t_s * 1e9).round().max(-(EPOCH_UNIX_S as f64) * 1e9) as i64 + EPOCH_UNIX_S as i64 * 1_000_000_000;
    msgs::Time { sec: (ns / 1_000_000_000) as i32, nanosec: (ns % 1_000_000_000) as u32 }
}

/// A header at simulated time `t_s` in `frame`.
pub fn header(t_s: f64, frame: impl Into<String>) -> Header {
    Header { stamp: stamp(t_s), frame_id: frame.into() }
}

/// Checks that a sensor name can be a ROS topic and frame name: a letter first, then letters,
/// digits and `_`.
pub fn check_name(path: &std::path::Path, index: usize, name: &str) -> Result<()> {
    let ok = name.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if ok {
        Ok(())
    } else {
        Err(Error::config(
            path,
            format!("sensor[{index}].name"),
            format!("{name:?} cannot name ROS topics and frames (--bag): use a letter, then letters, digits, '_'"),
        ))
    }
}

/// A 32-bit float image (`32FC1`) of the first channel of `image`.
pub fn image_f32(header: Header, image: &ImageF32) -> msgs::Image {
    let stride = image.channels.max(1) as usize;
    let data = image.data.iter().step_by(stride).flat_map(|v| v.to_le_bytes()).collect();
    msgs::Image {
        header,
        height: image.height,
        width: image.width,
        encoding: "32FC1".into(),
        is_bigendian: 0,
        step: 4 * image.width,
        data,
    }
}

/// A 16-bit image with `encoding` (`16UC1` for millimetres, `mono16` for brightness).
pub fn image_u16(header: Header, image: &ImageU16, encoding: &str) -> msgs::Image {
    msgs::Image {
        header,
        height: image.height,
        width: image.width,
        encoding: encoding.into(),
        is_bigendian: 0,
        step: 2 * image.width,
        data: image.data.iter().flat_map(|v| v.to_le_bytes()).collect(),
    }
}

/// `CameraInfo` for `k`. ROS puts pixel centres on integers, so its principal point is half a
/// pixel less than rangesim's: the ray through pixel (u, v) is ((u − cx_ros)/fx, (v − cy_ros)/fy, 1).
pub fn camera_info(header: Header, k: &Intrinsics) -> msgs::CameraInfo {
    let (cx, cy) = (k.cx - 0.5, k.cy - 0.5);
    let [k1, k2, p1, p2] = k.distortion;
    msgs::CameraInfo {
        header,
        height: k.height,
        width: k.width,
        distortion_model: "plumb_bob".into(),
        d: vec![k1, k2, p1, p2, 0.0],
        k: [k.fx, 0.0, cx, 0.0, k.fy, cy, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [k.fx, 0.0, cx, 0.0, 0.0, k.fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
        binning_x: 0,
        binning_y: 0,
        roi: msgs::RegionOfInterest::default(),
    }
}

/// A field of a point cloud: name, byte offset, type code.
pub type Field = (&'static str, u32, u8);

/// An unordered, dense `PointCloud2` of `count` points of `point_step` bytes each.
pub fn point_cloud(header: Header, fields: &[Field], point_step: u32, data: Vec<u8>) -> msgs::PointCloud2 {
    let count = data.len() as u32 / point_step.max(1);
    msgs::PointCloud2 {
        header,
        height: 1,
        width: count,
        fields: fields
            .iter()
            .map(|&(name, offset, datatype)| msgs::PointField { name: name.into(), offset, datatype, count: 1 })
            .collect(),
        is_bigendian: false,
        point_step,
        row_step: count * point_step,
        data,
        is_dense: true,
    }
}

/// A cloud of `x`, `y`, `z` (float32, 12 bytes a point) from finite points.
pub fn xyz_cloud(header: Header, points: impl Iterator<Item = [f32; 3]>) -> msgs::PointCloud2 {
    tagged_cloud(header, &points.collect::<Vec<_>>(), &[])
}

/// Points with 16-bit tags as a `PointCloud2`: x, y, z (float32) then each tag (uint16);
/// points with a non-finite coordinate are left out.
pub fn tagged_cloud(header: Header, points: &[[f32; 3]], tags: &[(&'static str, Vec<u16>)]) -> msgs::PointCloud2 {
    let mut fields: Vec<Field> = vec![("x", 0, msgs::FLOAT32), ("y", 4, msgs::FLOAT32), ("z", 8, msgs::FLOAT32)];
    fields.extend(tags.iter().enumerate().map(|(i, (name, _))| (*name, 12 + 2 * i as u32, msgs::UINT16)));
    let step = 12 + 2 * tags.len() as u32;
    let mut data = Vec::with_capacity(points.len() * step as usize);
    for (i, p) in points.iter().enumerate().filter(|(_, p)| p.iter().all(|v| v.is_finite())) {
        data.extend(p.iter().flat_map(|v| v.to_le_bytes()));
        data.extend(tags.iter().flat_map(|(_, values)| values[i].to_le_bytes()));
    }
    point_cloud(header, &fields, step, data)
}

/// The cloud of a depth image's finite pixels back-projected through `k` (z along the optical
/// axis), in the image's optical frame.
pub fn depth_cloud(header: Header, depth: &ImageF32, k: &Intrinsics) -> msgs::PointCloud2 {
    let points = depth.data.iter().enumerate().map(|(i, &z)| {
        let (u, v) = ((i as u32 % depth.width) as f64 + 0.5, (i as u32 / depth.width) as f64 + 0.5);
        let z = z as f64;
        [((u - k.cx) / k.fx * z) as f32, ((v - k.cy) / k.fy * z) as f32, z as f32]
    });
    xyz_cloud(header, points)
}

/// A sensor's frames for `/tf_static`: its name, its mount on the rig, and its own child frames
/// (name, pose in the sensor's frame).
pub type SensorFrames = (String, Pose, Vec<(String, Pose)>);

/// `/tf_static`: `base_link` → each sensor's mount, then each sensor's own frames.
pub fn tf_static(t_s: f64, sensors: &[SensorFrames]) -> Message {
    let mut transforms = Vec::new();
    for (name, mount, children) in sensors {
        transforms.push(msgs::TransformStamped {
            header: header(t_s, BASE_LINK),
            child_frame_id: name.clone(),
            transform: mount.into(),
        });
        for (child, pose) in children {
            transforms.push(msgs::TransformStamped {
                header: header(t_s, name.as_str()),
                child_frame_id: child.clone(),
                transform: pose.into(),
            });
        }
    }
    Message::new("/tf_static", stamp(t_s), &msgs::TfMessage { transforms })
}

/// Step of the central differences that give the rig's velocity, s.
const VELOCITY_STEP_S: f64 = 1e-3;

/// `/tf` (`world` → `base_link`, unless `base_tf` is false because an odometry publishes
/// `base_link`'s parent) and `/ground_truth/odom` at `t_s`: the rig's pose, and its velocity in
/// `base_link` from central differences of the trajectory over ±1 ms.
pub fn rig_messages(trajectory: &Trajectory, t_s: f64, base_tf: bool) -> Vec<Message> {
    let pose = trajectory.pose_at(t_s);
    let (a, b) = (trajectory.pose_at(t_s - VELOCITY_STEP_S), trajectory.pose_at(t_s + VELOCITY_STEP_S));
    let dt = 2.0 * VELOCITY_STEP_S;
    let inv = pose.rotation.inverse();
    let v = inv * (b.translation - a.translation) / dt;
    let w = inv * (b.rotation * a.rotation.inverse()).to_scaled_axis() / dt;
    let vec3 = |v: glam::DVec3| msgs::Vector3 { x: v.x, y: v.y, z: v.z };
    let tf = msgs::TfMessage {
        transforms: vec![msgs::TransformStamped {
            header: header(t_s, WORLD),
            child_frame_id: BASE_LINK.into(),
            transform: (&pose).into(),
        }],
    };
    let odom = msgs::Odometry {
        header: header(t_s, WORLD),
        child_frame_id: BASE_LINK.into(),
        pose: msgs::PoseWithCovariance { pose: (&pose).into(), covariance: msgs::Covariance([0.0; 36]) },
        twist: msgs::TwistWithCovariance { linear: vec3(v), angular: vec3(w), covariance: msgs::Covariance([0.0; 36]) },
    };
    let truth = Message::new("/ground_truth/odom", stamp(t_s), &odom);
    if base_tf {
        vec![Message::new("/tf", stamp(t_s), &tf), truth]
    } else {
        vec![truth]
    }
}

/// The objects of a frame as a `visualization_msgs/MarkerArray` on `/objects` (world frame):
/// a delete-all, then per object a box in its class's colour and its name above it (ids: the
/// instance, and the instance + 65536 for the name).
pub fn objects_markers(t_s: f64, boxes: &[crate::scene::ObjectBox], classes: &crate::scene::class::Classes) -> Message {
    let marker =
        |id: i32, kind: i32, action: i32, pose: &crate::pose::Pose, scale: [f64; 3], rgba: [f32; 4], text: String| {
            msgs::Marker {
                header: header(t_s, WORLD),
                ns: "objects".into(),
                id,
                kind,
                action,
                pose: pose.into(),
                scale: msgs::Vector3 { x: scale[0], y: scale[1], z: scale[2] },
                color: msgs::ColorRgba { r: rgba[0], g: rgba[1], b: rgba[2], a: rgba[3] },
                lifetime: msgs::Time { sec: 0, nanosec: 0 },
                frame_locked: false,
                points: Vec::new(),
                colors: Vec::new(),
                texture_resource: String::new(),
                texture: msgs::CompressedImage::default(),
                uv_coordinates: Vec::new(),
                text,
                mesh_resource: String::new(),
                mesh_file: msgs::MeshFile::default(),
                mesh_use_embedded_materials: false,
            }
        };
    let origin = crate::pose::Pose::IDENTITY;
    let mut markers =
        vec![marker(0, msgs::MARKER_CUBE, msgs::MARKER_DELETE_ALL, &origin, [0.0; 3], [0.0; 4], String::new())];
    for b in boxes {
        let pose = b.at(t_s);
        let [r, g, bl] = classes.color(b.class).map(|c| c as f32 / 255.0);
        let (id, s) = (b.instance as i32, b.size_at(t_s));
        markers.push(marker(
            id,
            msgs::MARKER_CUBE,
            msgs::MARKER_ADD,
            &pose,
            [s.x, s.y, s.z],
            [r, g, bl, 0.5],
            String::new(),
        ));
        let above = crate::pose::Pose { translation: pose.translation + glam::DVec3::Z * (s.z * 0.5 + 0.3), ..origin };
        let name = b.name.clone();
        markers.push(marker(id + 65536, msgs::MARKER_TEXT, msgs::MARKER_ADD, &above, [0.0, 0.0, 0.4], [1.0; 4], name));
    }
    Message::new("/objects", stamp(t_s), &msgs::MarkerArray { markers })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_count_from_the_epoch() {
        assert_eq!(stamp(0.0), msgs::Time { sec: EPOCH_UNIX_S as i32, nanosec: 0 });
        assert_eq!(stamp(0.1), msgs::Time { sec: EPOCH_UNIX_S as i32, nanosec: 100_000_000 });
        assert_eq!(stamp(2.75).nanos(), (EPOCH_UNIX_S + 2) * 1_000_000_000 + 750_000_000);
    }

    #[test]
    fn ros_names() {
        let p = std::path::Path::new("s.toml");
        assert!(check_name(p, 0, "front_1").is_ok());
        for bad in ["1front", "front-cam", "a.b", ""] {
            let e = check_name(p, 2, bad).unwrap_err().to_string();
            assert!(e.contains("s.toml") && e.contains("sensor[2].name"), "{e}");
        }
    }

    #[test]
    fn rig_velocity_in_the_body_frame() {
        // 1 m/s along world y, facing +y (yaw 90°) at t = 1: forward in base_link; turning 0.5 rad/s.
        let k = |t: f64| (t, Pose::from_rpy([0.0, t, 0.0], [0.0, 0.0, std::f64::consts::FRAC_PI_2 + 0.5 * (t - 1.0)]));
        let traj = Trajectory::new(vec![k(0.0), k(2.0)]);
        let m = rig_messages(&traj, 1.0, true);
        assert_eq!(m[1].topic, "/ground_truth/odom");
        // Twist's linear x sits after the header (8 + 4 + 6 "world\0" = 18), the child
        // "base_link" (padded to 20, + 4 + 10 = 34, padded to 40 for the doubles), the pose
        // (7 doubles) and its covariance (36): 40 + 43 × 8 = 384.
        let f = |o: usize| f64::from_le_bytes(m[1].data[4 + o..12 + o].try_into().unwrap());
        assert!((f(384) - 1.0).abs() < 1e-6, "vx {}", f(384));
        assert!(f(392).abs() < 1e-6 && f(400).abs() < 1e-6);
        // Angular z after linear (3) and angular x, y.
        assert!((f(384 + 5 * 8) - 0.5).abs() < 1e-6, "wz {}", f(384 + 40));
    }
}
