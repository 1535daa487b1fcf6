//! What a sensor publishes ([`Topic`]) as ROS messages: one place maps each typed product of a
//! frame to its message, names it after the sensor and stamps it.

use super::msgs::{self, Header};
use super::{
    camera_info, depth_cloud, header, image_f32, image_u16, point_cloud, stamp, tagged_cloud, xyz_cloud, Field, Message,
};
use crate::product::topic::{Estimate, Pixels, Radiation, Topic};
use crate::product::Point;

/// The fields of a lidar cloud in the bag: the ROS velodyne driver's x, y, z, intensity, ring
/// and time (s from the scan start), the return index, the semantic class (`label`) and
/// `instance`, and the velocity relative to the sensor with its radial part; 44 bytes a point.
const LIDAR_FIELDS: [Field; 13] = [
    ("x", 0, msgs::FLOAT32),
    ("y", 4, msgs::FLOAT32),
    ("z", 8, msgs::FLOAT32),
    ("intensity", 12, msgs::FLOAT32),
    ("ring", 16, msgs::UINT16),
    ("return", 18, msgs::UINT8),
    ("time", 20, msgs::FLOAT32),
    ("label", 24, msgs::UINT16),
    ("instance", 26, msgs::UINT16),
    ("vx", 28, msgs::FLOAT32),
    ("vy", 32, msgs::FLOAT32),
    ("vz", 36, msgs::FLOAT32),
    ("radial_velocity", 40, msgs::FLOAT32),
];

/// Bytes of one point of [`LIDAR_FIELDS`].
const LIDAR_POINT_BYTES: u32 = 44;

/// Lidar returns as a `PointCloud2` (each at its firing time).
fn lidar_cloud(header: Header, points: &[Point]) -> msgs::PointCloud2 {
    let mut data = Vec::with_capacity(points.len() * LIDAR_POINT_BYTES as usize);
    for p in points {
        for v in [p.x, p.y, p.z, p.intensity] {
            data.extend(v.to_le_bytes());
        }
        data.extend(p.ring.to_le_bytes());
        data.extend([p.ret, 0]);
        data.extend(p.time.to_le_bytes());
        data.extend(p.label.to_le_bytes());
        data.extend(p.instance.to_le_bytes());
        for v in [p.velocity[0], p.velocity[1], p.velocity[2], p.radial_velocity] {
            data.extend(v.to_le_bytes());
        }
    }
    point_cloud(header, &LIDAR_FIELDS, LIDAR_POINT_BYTES, data)
}

fn odometry(h: Header, m: &Estimate) -> msgs::Odometry {
    let vec3 = |v: [f64; 3]| msgs::Vector3 { x: v[0], y: v[1], z: v[2] };
    msgs::Odometry {
        header: h,
        child_frame_id: m.child.clone(),
        pose: msgs::PoseWithCovariance { pose: (&m.pose).into(), covariance: msgs::Covariance(m.pose_covariance) },
        twist: msgs::TwistWithCovariance {
            linear: vec3(m.linear),
            angular: vec3(m.angular),
            covariance: msgs::Covariance(m.twist_covariance),
        },
    }
}

/// The messages of sensor `name`'s frame at simulated time `t_s`, in the order of `topics`.
pub fn messages(name: &str, t_s: f64, topics: &[Topic]) -> Vec<Message> {
    let topic = |t: &str| if t.starts_with('/') { t.to_string() } else { format!("/{name}/{t}") };
    let frame = |f: &str| if f.is_empty() || f.starts_with('_') { format!("{name}{f}") } else { f.to_string() };
    let h = |f: &str| header(t_s, frame(f));
    let now = stamp(t_s);
    let mut out = Vec::new();
    for item in topics {
        match item {
            Topic::Image { topic: t, frame: f, pixels } => {
                let m = match pixels {
                    Pixels::F32(image) => image_f32(h(f), image),
                    Pixels::U16(image, encoding) => image_u16(h(f), image, encoding),
                };
                out.push(Message::new(topic(t), now, &m));
            }
            Topic::CameraInfo { topic: t, frame: f, intrinsics, tx_px_m } => {
                let mut info = camera_info(h(f), intrinsics);
                info.p[3] = *tx_px_m;
                out.push(Message::new(topic(t), now, &info));
            }
            Topic::DepthCloud { topic: t, frame: f, depth, intrinsics } => {
                out.push(Message::new(topic(t), now, &depth_cloud(h(f), depth, intrinsics)));
            }
            Topic::Xyz { topic: t, frame: f, points } => {
                out.push(Message::new(topic(t), now, &xyz_cloud(h(f), points.iter().copied())));
            }
            Topic::Tagged { topic: t, frame: f, points, tags } => {
                out.push(Message::new(topic(t), now, &tagged_cloud(h(f), points, tags)));
            }
            Topic::Points { topic: t, frame: f, points } => {
                out.push(Message::new(topic(t), now, &lidar_cloud(h(f), points)));
            }
            Topic::Scan { topic: t, frame: f, scan } => {
                let n = scan.ranges.len();
                let m = msgs::LaserScan {
                    header: h(f),
                    angle_min: scan.angle_min_rad as f32,
                    angle_max: (scan.angle_min_rad + scan.angle_step_rad * n.saturating_sub(1) as f64) as f32,
                    angle_increment: scan.angle_step_rad as f32,
                    time_increment: scan.time_step_s as f32,
                    scan_time: scan.scan_time_s as f32,
                    range_min: scan.min_range_m as f32,
                    range_max: scan.max_range_m as f32,
                    ranges: scan.ranges.clone(),
                    intensities: scan.intensities.clone(),
                };
                out.push(Message::new(topic(t), now, &m));
            }
            Topic::Ranges { topic: t, spec, readings } => {
                let radiation_type = match spec.radiation {
                    Radiation::Ultrasound => msgs::ULTRASOUND,
                    Radiation::Infrared => msgs::INFRARED,
                };
                for (i, &(at, r)) in readings.iter().enumerate() {
                    let range = msgs::Range {
                        header: header(at, format!("{name}_{i}")),
                        radiation_type,
                        field_of_view: spec.field_of_view_rad as f32,
                        min_range: spec.min_range_m as f32,
                        max_range: spec.max_range_m as f32,
                        range: r as f32,
                    };
                    out.push(Message::new(topic(t), stamp(at), &range));
                }
            }
            Topic::Odometry { topic: t, motion } => {
                out.push(Message::new(topic(t), now, &odometry(h(&motion.frame), motion)));
            }
            Topic::Map { topic: t, frame: f, resolution_m, width, height, origin, cells } => {
                let m = msgs::OccupancyGrid {
                    header: h(f),
                    info: msgs::MapMetaData {
                        map_load_time: now,
                        resolution: *resolution_m as f32,
                        width: *width,
                        height: *height,
                        origin: msgs::Transform {
                            translation: msgs::Vector3 { x: origin[0], y: origin[1], z: 0.0 },
                            rotation: msgs::Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 },
                        },
                    },
                    data: cells.clone(),
                };
                out.push(Message::new(topic(t), now, &m));
            }
            Topic::Transforms { topic: t, transforms } => {
                let transforms = transforms
                    .iter()
                    .map(|(parent, child, pose)| msgs::TransformStamped {
                        header: h(parent),
                        child_frame_id: frame(child),
                        transform: pose.into(),
                    })
                    .collect();
                out.push(Message::new(topic(t), now, &msgs::TfMessage { transforms }));
            }
        }
    }
    out
}
