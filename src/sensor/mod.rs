//! Sensors: each one makes rays, casts them through the shared [`crate::cast::Caster`], and
//! turns hits into measurements ([`crate::output::Product`]s). A sensor is a plugin: its
//! config parser, its passes (each a WGSL entry point and its Rust twin, run by the run's
//! [`Engine`]) and one line in [`parse_config`].

pub mod block_match;
pub mod camera;
pub mod ir_proximity;
pub mod lidar;
pub mod light_striper;
pub mod odometry;
pub mod pinhole;
pub mod projector;
pub mod sonar;
pub mod stereo;
pub mod structured_light;
pub mod tof;
pub mod transducers;

use std::fmt::Debug;

use crate::bag::Message;
use crate::cast::Caster;
use crate::config::Ctx;
use crate::engine::{Engine, SceneBuffers};
use crate::error::Result;
use crate::output::Product;
use crate::pose::{Pose, Trajectory};

/// Every `kind` the scene file accepts.
pub const KINDS: &[&str] =
    &["camera", "lidar", "sonar", "structured_light", "tof", "stereo", "light_striper", "ir_proximity", "odometry"];

/// A sensor's validated configuration (parsed before any GPU work, so bad input fails fast).
pub trait SensorConfig: Debug + Send + Sync {
    /// The scene-file `kind`.
    fn kind(&self) -> &'static str;
    /// Parameters for the manifest (intrinsics, preset, ranges…).
    fn describe(&self) -> serde_json::Value;
    /// File suffixes (`<kind>.<ext>`) written per frame; a frame is complete when all exist.
    fn outputs(&self) -> Vec<String>;
    /// Frames of the sensor's own below its mount frame `name` (a camera's optical frame, a
    /// sonar's transducers): (child frame, pose in `name`). The bag's `/tf_static` holds them.
    fn frames(&self, _name: &str) -> Vec<(String, Pose)> {
        Vec::new()
    }
    /// Frames before this one whose captures the sensor's state depends on (the sonar's
    /// three-reading average: 2). A run that starts mid-sequence (a shard, a resume) captures
    /// them first, without writing, so that it writes what one process would.
    fn history_frames(&self) -> u32 {
        0
    }
    /// Files the sensor's configuration reads (pattern tables…): part of the scene hash.
    fn files(&self) -> Vec<std::path::PathBuf> {
        Vec::new()
    }
    /// Files of the whole run, each assembled from one per-frame file once every frame is
    /// written (the odometry's `ticks.csv`).
    fn series(&self) -> Vec<Series> {
        Vec::new()
    }
    /// Checks the sensor's mount on the rig (`ctx` at the sensor's table).
    fn check_mount(&self, _mount: &Pose, _ctx: &Ctx) -> Result<()> {
        Ok(())
    }
    /// Whether the sensor publishes `base_link`'s parent on `/tf` in the bag (the odometry's
    /// `odom` → `base_link`); the rig's `world` → `base_link` then goes through it.
    fn parents_base_link(&self) -> bool {
        false
    }
    /// What the run should be warned of (sensor `name`, frames from `t0` to `t1` s at `rate_hz`).
    fn warnings(&self, _name: &str, _trajectory: &Trajectory, _t0: f64, _t1: f64, _rate_hz: f64) -> Vec<String> {
        Vec::new()
    }
    /// Creates the sensor's passes and buffers on `engine` (once per run).
    fn build(&self, engine: Engine) -> Result<Box<dyn Sensor>>;
}

/// A file of the whole run beside a sensor's frames: a header line, then the lines after the
/// first of every frame's file `<frame>_<from>`, in frame order.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Series {
    /// The run's file name, in the sensor's folder.
    pub file: String,
    /// The per-frame file suffix it is assembled from.
    pub from: String,
    /// Its first line.
    pub header: String,
}

/// What a sensor sees of the run for one frame.
pub struct FrameCtx<'a> {
    /// Where the passes run (the engine the sensor was built on).
    pub engine: Engine<'a>,
    /// The cast stage.
    pub caster: &'a Caster,
    /// Scene materials and labels on the engine.
    pub scene: &'a SceneBuffers,
    /// Frame index.
    pub frame: u32,
    /// Frame time, s.
    pub time_s: f64,
    /// The sensor's world pose at `time_s` (rig pose ∘ mount).
    pub pose: Pose,
    /// The rig trajectory (for sensors that fire over time).
    pub trajectory: &'a Trajectory,
    /// The sensor's mount on the rig.
    pub mount: Pose,
    /// Run seed.
    pub seed: u64,
    /// Index of the sensor in the rig (RNG key).
    pub sensor_index: u32,
    /// The sensor's name (its folder, topic prefix and frame).
    pub name: &'a str,
    /// Whether the run writes a bag: the capture then also returns the frame's messages.
    pub bag: bool,
}

impl FrameCtx<'_> {
    /// An empty message list for this sensor's frame, to fill when the run writes a bag.
    pub fn topics(&self) -> crate::bag::Topics<'_> {
        crate::bag::Topics::new(self.name, self.time_s)
    }
}

/// What a sensor makes of one frame: its files, and its bag messages when the run writes one.
#[derive(Debug, Default)]
pub struct Capture {
    /// The frame's files.
    pub products: Vec<Product>,
    /// The frame's messages (empty unless [`FrameCtx::bag`]).
    pub messages: Vec<Message>,
}

/// A sensor ready to capture frames.
pub trait Sensor: Send {
    /// Captures one frame.
    fn capture(&mut self, ctx: &FrameCtx) -> Result<Capture>;
    /// Forgets what earlier frames left (the state at frame 0).
    fn reset(&mut self) {}
}

/// Parses the kind-specific keys of a `[[sensor]]` table (the registry of kinds).
pub fn parse_config(kind: &str, table: toml::Table, ctx: &Ctx) -> Result<Box<dyn SensorConfig>> {
    match kind {
        "camera" => Ok(Box::new(camera::CameraConfig::parse(table, ctx)?)),
        "lidar" => Ok(Box::new(lidar::LidarConfig::parse(table, ctx)?)),
        "sonar" => Ok(Box::new(sonar::SonarConfig::parse(table, ctx)?)),
        "structured_light" => Ok(Box::new(structured_light::StructuredLightConfig::parse(table, ctx)?)),
        "tof" => Ok(Box::new(tof::TofConfig::parse(table, ctx)?)),
        "stereo" => Ok(Box::new(stereo::StereoConfig::parse(table, ctx)?)),
        "light_striper" => Ok(Box::new(light_striper::LightStriperConfig::parse(table, ctx)?)),
        "ir_proximity" => Ok(Box::new(ir_proximity::IrProximityConfig::parse(table, ctx)?)),
        "odometry" => Ok(Box::new(odometry::OdometryConfig::parse(table, ctx)?)),
        _ => Err(ctx.err("kind", format!("unknown sensor kind {kind:?}; expected one of {}", KINDS.join(", ")))),
    }
}
