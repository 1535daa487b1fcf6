//! What a sensor is to the rest of rangesim: a kind of the scene file ([`Kind`]), a validated
//! configuration ([`SensorConfig`]) and a sensor that captures frames ([`Sensor`]) through the
//! frame's context ([`FrameCtx`]).

use std::fmt::Debug;

use crate::cast::Caster;
use crate::engine::wgsl::ShaderSource;
use crate::engine::{Engine, SceneBuffers};
use crate::error::Result;
use crate::keys::table::KeyTable;
use crate::keys::Ctx;
use crate::output::Series;
use crate::pose::{Pose, Trajectory};
use crate::product::{Product, Topic};

/// A sensor's validated configuration (parsed before any GPU work, so bad input fails fast).
pub trait SensorConfig: Debug + Send + Sync {
    /// The scene-file `kind`.
    fn kind(&self) -> &'static str;
    /// The resolved value of every key of the kind (defaults and the preset's included), by
    /// the key table's names: the manifest's `parameters`, a table the kind's parser reads back
    /// into the same configuration (`tests/keys.rs` checks that for every shipped scene).
    fn keys(&self) -> serde_json::Map<String, serde_json::Value>;
    /// What the keys imply, for the manifest's `derived` (ambiguity ranges, beam counts, the
    /// frame the data are in…), each named with its unit.
    fn derived(&self) -> serde_json::Value {
        serde_json::json!({})
    }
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
    /// The sensors of the rig whose frames this one is built on (an occupancy grid's sources
    /// and odometry): the key that names each, its name and what it may give. They must come
    /// before this one in the rig.
    fn uses(&self) -> Vec<(&'static str, String, &'static [Gives])> {
        Vec::new()
    }
    /// What the sensor hands the sensors built on it each frame ([`Capture::readings`],
    /// [`Capture::estimate`]).
    fn gives(&self) -> Gives {
        Gives::Nothing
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
    /// Time to the next frame, s (the run's 1 / `rate_hz`): optical flow looks that far ahead.
    pub frame_period_s: f64,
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
    /// Whether the run writes a bag: the capture then also says what the frame publishes.
    pub bag: bool,
    /// Whether the sensor writes its ground-truth files (`ground_truth`, default true).
    pub ground_truth: bool,
    /// Whether the frame's 8-bit previews ([`Product::PngRgb`](crate::product::Product)) are
    /// drawn: for the files, not for Python's arrays, which leave them out.
    pub previews: bool,
    /// What the sensors before this one in the rig gave in this frame, by rig index (the
    /// sensors this one [uses](SensorConfig::uses) among them).
    pub earlier: &'a [Given],
    /// Whether a sensor after this one uses it: only then does it hand over its readings
    /// ([`Capture::readings`]).
    pub give: bool,
}

/// What a sensor hands the sensors built on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Gives {
    /// Nothing.
    Nothing,
    /// Range readings along rays ([`Readings`], a lidar's).
    Rays,
    /// Range readings of cones ([`Readings`] with a half-angle: a sonar's, an IR sensor's).
    Cones,
    /// An estimate of the rig's pose (an odometry's).
    Estimate,
}

impl Gives {
    /// What a sensor that gives it is, in words.
    pub fn what(self) -> &'static str {
        match self {
            Gives::Nothing => "a sensor that gives nothing to others",
            Gives::Rays => "a range sensor with rays (kind \"lidar\", or a depth camera)",
            Gives::Cones => "a range sensor with cones (kind \"sonar\" or \"ir_proximity\")",
            Gives::Estimate => "an odometry (kind \"odometry\")",
        }
    }
}

/// One range reading along a beam (a ray, or a cone's axis) in the sensor's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamReading {
    /// Where the beam leaves, m.
    pub origin: glam::DVec3,
    /// Unit direction (a cone's axis).
    pub axis: glam::DVec3,
    /// The range read, m (+inf: no return).
    pub range_m: f64,
}

/// A range sensor's readings of one frame, in its own frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Readings {
    /// Half-angle of each beam's cone, rad (0: the beams are rays).
    pub half_angle_rad: f64,
    /// Greatest range, m.
    pub max_range_m: f64,
    /// Range resolution, m (a reading stands for the ranges within it).
    pub resolution_m: f64,
    /// The beams.
    pub beams: Vec<BeamReading>,
}

/// What a sensor of the rig gave in a frame.
#[derive(Debug, Clone, Default)]
pub struct Given {
    /// Its name.
    pub name: String,
    /// Its mount on the rig.
    pub mount: Pose,
    /// Its readings, if it is a range sensor.
    pub readings: Option<Readings>,
    /// Its estimate of the rig's world pose, if it is an odometry.
    pub estimate: Option<Pose>,
}

/// What a sensor makes of one frame: its files, and what it publishes when the run writes a bag.
#[derive(Debug, Default)]
pub struct Capture {
    /// The frame's files.
    pub products: Vec<Product>,
    /// The frame's published messages (empty unless [`FrameCtx::bag`]).
    pub topics: Vec<Topic>,
    /// A range sensor's readings, for the sensors built on it.
    pub readings: Option<Readings>,
    /// An odometry's estimate of the rig's world pose.
    pub estimate: Option<Pose>,
}

/// A sensor ready to capture frames.
pub trait Sensor: Send {
    /// Captures one frame.
    fn capture(&mut self, ctx: &FrameCtx) -> Result<Capture>;
    /// Forgets what earlier frames left (the state at frame 0).
    fn reset(&mut self) {}
}

/// One `kind` of the scene file: its name, its parser and the shaders its passes run.
pub struct Kind {
    /// The scene file's `kind`.
    pub name: &'static str,
    /// Parses the kind-specific keys of a `[[sensor]]` table.
    pub parse: fn(toml::Table, &Ctx) -> Result<Box<dyn SensorConfig>>,
    /// Its keys (after the `name`, `kind` and mount keys every sensor has).
    pub keys: &'static KeyTable,
    /// The shaders of its passes (the shared ones it uses included).
    pub shaders: &'static [&'static ShaderSource],
}
