//! What a sensor publishes in a frame, as typed data: `bag/` maps each [`Topic`] to its ROS
//! message (`sensor_msgs/Image`, `CameraInfo`, `PointCloud2`, `LaserScan`, `Range`,
//! `nav_msgs/Odometry`, `tf2_msgs/TFMessage`) and serialises it; a sensor never sees CDR.
//!
//! Names: a topic without a leading `/` lies under the sensor's own (`depth/image` of sensor
//! `front` is `/front/depth/image`); a frame that is empty or starts with `_` is the sensor's
//! frame with that suffix (`_optical` → `front_optical`), any other frame is taken as it is.
//! Every message is stamped at the frame's time unless it carries its own.

use std::sync::Arc;

use super::image::{ImageF32, ImageU16};
pub use super::intrinsics::{optical, Intrinsics};
use super::point::Point;
use crate::pose::Pose;

/// The pixels of a published image.
#[derive(Debug, Clone)]
pub enum Pixels {
    /// The first channel of a float image (`32FC1`).
    F32(ImageF32),
    /// A 16-bit image: millimetres (`16UC1`) or brightness (`mono16`).
    U16(ImageU16, &'static str),
}

/// What every `Range` reading of a sensor shares.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeSpec {
    /// The kind of radiation.
    pub radiation: Radiation,
    /// Full width of the beam, rad.
    pub field_of_view_rad: f64,
    /// Least reported range, m.
    pub min_range_m: f64,
    /// Greatest reported range, m.
    pub max_range_m: f64,
}

/// A `Range` reading's radiation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Radiation {
    /// Sound (sonar).
    Ultrasound,
    /// Light (infrared proximity).
    Infrared,
}

/// A planar scan: beams counter-clockwise from `angle_min_rad`, `angle_step_rad` apart.
#[derive(Debug, Clone)]
pub struct PlanarScan {
    /// The first beam's angle, rad.
    pub angle_min_rad: f64,
    /// The angle between beams, rad.
    pub angle_step_rad: f64,
    /// Time between beams, s.
    pub time_step_s: f64,
    /// Time of a whole scan, s.
    pub scan_time_s: f64,
    /// Least range, m.
    pub min_range_m: f64,
    /// Greatest range, m.
    pub max_range_m: f64,
    /// Each beam's range, m (+inf: no return).
    pub ranges: Vec<f32>,
    /// Each beam's intensity.
    pub intensities: Vec<f32>,
}

/// An estimate of the rig's motion: its pose in `frame`, its body twist and their covariances
/// (row-major 6 × 6 over x, y, z and rotations about x, y, z).
#[derive(Debug, Clone)]
pub struct Estimate {
    /// The pose's parent frame.
    pub frame: String,
    /// The moving frame.
    pub child: String,
    /// The pose of `child` in `frame`.
    pub pose: Pose,
    /// Its covariance.
    pub pose_covariance: [f64; 36],
    /// Linear velocity in `child`, m/s.
    pub linear: [f64; 3],
    /// Angular velocity in `child`, rad/s.
    pub angular: [f64; 3],
    /// The twist's covariance.
    pub twist_covariance: [f64; 36],
}

/// One published message of a sensor's frame.
#[derive(Debug, Clone)]
pub enum Topic {
    /// An image in `frame`.
    Image {
        /// Topic.
        topic: &'static str,
        /// Frame.
        frame: &'static str,
        /// Its pixels.
        pixels: Pixels,
    },
    /// The calibration of a camera in `frame`; `tx_px_m` is the projection's fourth column
    /// (−fx · baseline for a stereo pair's right camera, else 0).
    CameraInfo {
        /// Topic.
        topic: &'static str,
        /// Frame.
        frame: &'static str,
        /// Intrinsics.
        intrinsics: Intrinsics,
        /// Projection's Tx, px · m.
        tx_px_m: f64,
    },
    /// A depth image's finite pixels back-projected through `intrinsics`, as `x y z` points.
    DepthCloud {
        /// Topic.
        topic: &'static str,
        /// Frame (the image's optical frame).
        frame: &'static str,
        /// The depth image, m along the optical axis.
        depth: ImageF32,
        /// Its intrinsics.
        intrinsics: Intrinsics,
    },
    /// Finite `x y z` points.
    Xyz {
        /// Topic.
        topic: &'static str,
        /// Frame.
        frame: &'static str,
        /// The points, m.
        points: Vec<[f32; 3]>,
    },
    /// Finite `x y z` points, each with unsigned 16-bit tags (name, one value per point): a
    /// `PointCloud2` of x, y, z (float32) then each tag (uint16).
    Tagged {
        /// Topic.
        topic: &'static str,
        /// Frame.
        frame: &'static str,
        /// The points, m.
        points: Vec<[f32; 3]>,
        /// The tags, as many values each as there are points.
        tags: Vec<(&'static str, Vec<u16>)>,
    },
    /// Lidar returns with every field of [`Point`].
    Points {
        /// Topic.
        topic: &'static str,
        /// Frame.
        frame: &'static str,
        /// The returns.
        points: Arc<[Point]>,
    },
    /// A planar scan.
    Scan {
        /// Topic.
        topic: &'static str,
        /// Frame.
        frame: &'static str,
        /// The scan.
        scan: PlanarScan,
    },
    /// One `Range` per transducer on `topic`: reading i `(stamp time s, range m)` in frame
    /// `<sensor>_<i>`.
    Ranges {
        /// Topic.
        topic: &'static str,
        /// What the readings share.
        spec: RangeSpec,
        /// The readings.
        readings: Vec<(f64, f64)>,
    },
    /// An odometry estimate.
    Odometry {
        /// Topic.
        topic: &'static str,
        /// The estimate.
        motion: Estimate,
    },
    /// An occupancy grid map (`nav_msgs/OccupancyGrid`) in `frame`: `width` × `height` cells of
    /// `resolution_m`, row by row from the cell at `origin` (its lower-left corner, m), each
    /// P(occupied) in per cent (0 to 100) or −1 unknown.
    Map {
        /// Topic.
        topic: &'static str,
        /// Frame.
        frame: &'static str,
        /// Cell side, m.
        resolution_m: f64,
        /// Cells along x.
        width: u32,
        /// Cells along y.
        height: u32,
        /// Cell (0, 0)'s lower-left corner, m.
        origin: [f64; 2],
        /// The cells.
        cells: Vec<i8>,
    },
    /// Transforms: (parent, child, pose of child in parent).
    Transforms {
        /// Topic.
        topic: &'static str,
        /// The transforms.
        transforms: Vec<(String, String, Pose)>,
    },
}

/// What a depth camera publishes in its optical frame, as the openni/freenect and Kinect v2
/// drivers do: millimetres with 0 invalid (`depth/image_raw`, `16UC1`) and the calibration
/// (`depth/camera_info`), the infrared brightness (`ir/image_raw`, `mono16`), and the cloud of
/// the valid pixels of the float `depth` (`points`).
pub fn depth_camera(depth_mm: &ImageU16, ir: ImageU16, depth: &ImageF32, intrinsics: Intrinsics) -> Vec<Topic> {
    const FRAME: &str = "_optical";
    vec![
        Topic::Image { topic: "depth/image_raw", frame: FRAME, pixels: Pixels::U16(depth_mm.clone(), "16UC1") },
        Topic::CameraInfo { topic: "depth/camera_info", frame: FRAME, intrinsics, tx_px_m: 0.0 },
        Topic::Image { topic: "ir/image_raw", frame: FRAME, pixels: Pixels::U16(ir, "mono16") },
        Topic::DepthCloud { topic: "points", frame: FRAME, depth: depth.clone(), intrinsics },
    ]
}
