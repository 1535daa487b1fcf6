//! The scene file (TOML): meshes, material overrides, the sensor rig, the trajectory and run
//! settings, validated once into a [`RunConfig`]. Every error names the file, the key and what
//! is allowed.
//!
//! ```toml
//! name = "room"                 # optional; default: the file's stem
//! [[mesh]]
//! path = "room.glb"             # relative to the scene file
//! translation = [0, 0, 0]       # metres
//! rotation_deg = [0, 0, 0]      # roll, pitch, yaw (R = Rz·Ry·Rx); or `rotation` in radians
//! scale = 1.0                   # or [sx, sy, sz]
//! up = "y"                      # "y" (default, glTF and most OBJ) or "z"
//! [[object]]                    # a labelled instance that may move (its own id)
//! name = "car1"                 # unique
//! path = "car.obj"              # its mesh, in its own frame (scale and up as a mesh's)
//! # node = "chair_1"            # or one node of a glTF file, taken out of its [[mesh]]
//! class = "car"
//! translation = [0, -5, 0]      # the pose at t = 0 (or the only pose)
//! velocity = [0, 10, 0]         # m/s, world frame; with angular_velocity_deg = [0, 0, 20]
//! # file = "car1.txt"           # or timed poses: a TUM file, or [[object.keyframe]] entries
//! [material."Glass"]            # overrides by material name
//! reflectivity = 0.1
//! transmission = 0.9
//! [material."Wall"]             # the camera's texture: "image" (default with a glTF base-colour
//! texture = "noise"             # texture), "noise" (value noise of the hit point) or "none"
//! texture_scale_m = 0.01        # noise cell size, m, > 0 (default 0.01)
//! texture_contrast = 0.5        # noise contrast 0..1 (default 0.5): tex = 1 + c·(2n − 1)
//! [[sensor]]
//! name = "front"
//! kind = "camera"               # the sensor's own keys follow (see its module doc)
//! translation = [1, 2, 1.5]
//! rotation_deg = [0, 0, 90]     # body frame: x forward, y left, z up
//! [trajectory]                  # moves the whole rig
//! rate_hz = 10                  # one frame every 1/rate_hz seconds
//! # file = "path.txt"           # or a recorded path, TUM format (t tx ty tz qx qy qz qw)
//! [[trajectory.keyframe]]
//! t = 0.0
//! translation = [0, 0, 0]
//! rotation_deg = [0, 0, 0]
//! [run]
//! frames = 1                    # default: 1, or the whole trajectory
//! seed = 1
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use glam::{Mat4, Quat, Vec3};
use sha2::{Digest, Sha256};

use crate::error::{Error, Result};
use crate::keys::table::{above, finite, int, key_table, numbers, numbers_above, Allowed};
use crate::keys::{Ctx, PoseKeys};
use crate::pose::{Pose, Trajectory, Twist};
use crate::scene::class::Classes;
use crate::scene::motion::Motion;
use crate::scene::{MaterialOverride, MeshPlacement, ObjectSpec, UpAxis};
use crate::sensor::{self, plugin::SensorConfig};

/// The validated run configuration of one scene file.
#[derive(Debug)]
pub struct RunConfig {
    /// The scene file.
    pub path: PathBuf,
    /// Scene name (output folder name).
    pub name: String,
    /// SHA-256 (hex) of the scene file and every file it loads (meshes, sensor tables).
    pub scene_hash: String,
    /// Meshes to load.
    pub meshes: Vec<MeshPlacement>,
    /// Material overrides by name.
    pub materials: BTreeMap<String, MaterialOverride>,
    /// The semantic classes the meshes and materials name.
    pub classes: Classes,
    /// The sensor rig.
    pub sensors: Vec<SensorSpec>,
    /// Rig trajectory (empty: the rig stays at the world origin).
    pub trajectory: Trajectory,
    /// Frame rate, Hz.
    pub rate_hz: f64,
    /// Number of frames.
    pub frames: u32,
    /// Seed of every noise source.
    pub seed: u64,
    /// The glTF animation that moves the files' nodes (by name).
    pub animation: Option<String>,
}

impl RunConfig {
    /// Time of frame `i`, s.
    pub fn frame_time(&self, i: u32) -> f64 {
        self.trajectory.start() + i as f64 / self.rate_hz
    }

    /// What the run should be warned of before it starts (each sensor's warnings).
    pub fn warnings(&self) -> Vec<String> {
        let (t0, t1) = (self.frame_time(0), self.frame_time(self.frames.saturating_sub(1)));
        self.sensors.iter().flat_map(|s| s.config.warnings(&s.name, &self.trajectory, t0, t1, self.rate_hz)).collect()
    }

    /// Checks that the rig has a sensor to render and, for a bag (or a live stream of its
    /// messages), that every sensor's name is a ROS name.
    pub fn check_sensors(&self, bag: bool) -> Result<()> {
        if self.sensors.is_empty() {
            return Err(Error::config(&self.path, "sensor", "the scene has no [[sensor]] to render"));
        }
        if bag {
            for (i, s) in self.sensors.iter().enumerate() {
                crate::bag::check_name(&self.path, i, &s.name)?;
            }
        }
        Ok(())
    }

    /// Whether a sensor gives `base_link` its parent in the bag (an odometry).
    pub fn odometry_parents_base_link(&self) -> bool {
        self.sensors.iter().any(|s| s.config.parents_base_link())
    }
}

/// One sensor of the rig: its name, mount pose on the rig, and its kind's validated config.
#[derive(Debug)]
pub struct SensorSpec {
    /// Unique name; also the output sub-folder.
    pub name: String,
    /// Mount pose in the rig frame.
    pub mount: Pose,
    /// The kind-specific configuration.
    pub config: Box<dyn SensorConfig>,
    /// Whether it writes its ground-truth files ([`GROUND_TRUTH_FILES`]).
    pub ground_truth: bool,
}

/// The files `ground_truth = false` leaves out: a camera's and a depth camera's truth images
/// and KITTI labels, a lidar's SemanticKITTI labels (its points keep their label fields).
pub const GROUND_TRUTH_FILES: [&str; 8] = [
    "semantic.png",
    "semantic_color.png",
    "instance.png",
    "instance_color.png",
    "velocity.exr",
    "flow.exr",
    "label_2.txt",
    ".label",
];

impl SensorSpec {
    /// The file suffixes it writes each frame.
    pub fn outputs(&self) -> Vec<String> {
        let all = self.config.outputs();
        all.into_iter().filter(|f| self.ground_truth || !GROUND_TRUTH_FILES.contains(&f.as_str())).collect()
    }
}

key_table! {
    /// The top level of a scene file.
    pub struct SceneKeys("scene") {
        name: String, "–", "the file's stem", Allowed::Text("letters, digits, `_`, `-`, `.`"), "the run's name: its output folder";
        mesh: Vec<toml::Table>, "–", "none", Allowed::Tables(&MeshKeys::TABLE), "the meshes (`[[mesh]]`); at least one";
        object: Vec<toml::Table>, "–", "none", Allowed::Tables(&ObjectKeys::TABLE), "labelled instances that may move (`[[object]]`)";
        material: toml::Table, "–", "none", Allowed::Map(&MaterialOverride::TABLE), "overrides of the mesh files' materials by name (`[material.\"Name\"]`)";
        sensor: Vec<toml::Table>, "–", "none", Allowed::Tables(&SensorKeys::TABLE), "the rig's sensors (`[[sensor]]`), each with its kind's keys";
        trajectory: toml::Table, "–", "the rig stays at the origin", Allowed::Table(&TrajectoryKeys::TABLE), "how the rig moves";
        run: toml::Table, "–", "1 frame, or the whole trajectory; seed 0", Allowed::Table(&RunKeys::TABLE), "frames and seed";
        animation: String, "–", "none", Allowed::Text("the name of an animation of a glTF file the scene loads"), "moves the nodes of every glTF file that has an animation of this name, looping (translation, rotation and scale channels; STEP, LINEAR, CUBICSPLINE): each mesh node it moves is an instance of its own, `<entry>/<node>`, of the entry's class; an [[object]] naming a moved node follows it";
    }
}

key_table! {
    /// A `[[mesh]]` entry: a mesh file placed in the world.
    pub struct MeshKeys("mesh") {
        path: PathBuf, "–", "required", Allowed::Text("a glTF (`.glb`, `.gltf`) or OBJ file, relative to the scene file"), "the mesh file";
        scale: toml::Value, "–", "1", Allowed::AnyOf(&[above(0.0, 1e6), numbers_above(0.0, 1e6, 3, 3)]), "uniform `s` or per axis `[sx, sy, sz]`, each > 0";
        up: UpAxis, "–", "`y`", Allowed::Choice(&["y", "z"]), "the file's up axis (`y`: glTF and most OBJ)";
        class: String, "–", "`unlabeled`", Allowed::Text("a SemanticKITTI class (`car`, `person`, `road`, `sidewalk`, `building`, `vegetation`, `pole`…: its id) or a name of letters, digits, `-`, `_` (ids from 1000)"), "what its triangles are, in the semantic labels (a material's `class` wins)";
        ..pose: PoseKeys;
    }
}

key_table! {
    /// An `[[object]]` entry: a mesh file as one labelled instance, standing still or moving.
    pub struct ObjectKeys("object") {
        name: String, "–", "required", Allowed::Text("unique; letters, digits, `_`, `-`, `.`"), "the object's name";
        path: PathBuf, "–", "required", Allowed::Text("a glTF (`.glb`, `.gltf`) or OBJ file, relative to the scene file"), "its mesh, in the object's own frame";
        node: String, "–", "the whole file", Allowed::Text("the name of a node of the glTF file"), "that node's subtree only, in the node's frame; a [[mesh]] of the same file leaves it out, and without a pose or motion it stands where the file has it";
        scale: toml::Value, "–", "1", Allowed::AnyOf(&[above(0.0, 1e6), numbers_above(0.0, 1e6, 3, 3)]), "uniform `s` or per axis `[sx, sy, sz]`, each > 0";
        up: UpAxis, "–", "`y`", Allowed::Choice(&["y", "z"]), "the file's up axis (`y`: glTF and most OBJ)";
        class: String, "–", "`unlabeled`", Allowed::Text("a SemanticKITTI class (`car`, `person`, `bicycle`…) or a name of letters, digits, `-`, `_`"), "what it is, in the semantic labels (a material's `class` wins)";
        velocity: [f64; 3], "m/s", "none", numbers(-1e4, 1e4, 3, 3), "constant velocity of its origin (world frame) from its pose at t = 0; not with `file` or keyframes";
        angular_velocity_deg: [f64; 3], "°/s", "none", numbers(-1e5, 1e5, 3, 3), "constant angular velocity about its origin (world frame, the axis times the rate)";
        file: PathBuf, "–", "none", Allowed::Text("a TUM file (`t tx ty tz qx qy qz qw`), relative to the scene file"), "its timed poses; not with keyframes or velocities";
        keyframe: Vec<toml::Table>, "–", "none", Allowed::Tables(&KeyframeKeys::TABLE), "its poses at times, interpolated (`[[object.keyframe]]`)";
        ..pose: PoseKeys;
    }
}

key_table! {
    /// What every `[[sensor]]` entry has before its kind's keys.
    pub struct SensorKeys("sensor") {
        name: String, "–", "`sensor<i>`", Allowed::Text("unique; letters, digits, `_`, `-`, `.`"), "its output folder, topic prefix and frame";
        kind: String, "–", "required", Allowed::Text("a kind below"), "what sensor it is";
        ground_truth: bool, "–", "true", Allowed::Bool, "write its ground-truth files: a camera's and a depth camera's semantic, instance, velocity, flow and KITTI label files, a lidar's .label (false saves their time and disk)";
        ..mount: PoseKeys;
    }
}

key_table! {
    /// `[trajectory]`: how the rig moves.
    pub struct TrajectoryKeys("trajectory") {
        rate_hz: f64, "Hz", "10", above(0.0, 1e6), "frames per second";
        file: PathBuf, "–", "none", Allowed::Text("a TUM file (`t tx ty tz qx qy qz qw`), relative to the scene file"), "a recorded path; not with keyframes";
        keyframe: Vec<toml::Table>, "–", "none", Allowed::Tables(&KeyframeKeys::TABLE), "poses at times, interpolated (`[[trajectory.keyframe]]`)";
    }
}

key_table! {
    /// A `[[trajectory.keyframe]]`: the rig's pose at a time.
    pub struct KeyframeKeys("keyframe") {
        t: f64, "s", "required", finite(), "its time; strictly increasing";
        ..pose: PoseKeys;
    }
}

key_table! {
    /// `[run]`: how much to render.
    pub struct RunKeys("run") {
        frames: u64, "–", "1, or the whole trajectory", int(1, MAX_FRAMES as i64), "frames to render";
        seed: u64, "–", "0", int(0, i64::MAX), "seed of every noise source";
    }
}

/// `scale = s` or `scale = [sx, sy, sz]`, each finite and > 0.
fn parse_scale(c: &Ctx, v: Option<toml::Value>) -> Result<Vec3> {
    let num = |v: &toml::Value| match v {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    };
    let s = match &v {
        None => return Ok(Vec3::ONE),
        Some(toml::Value::Array(a)) if a.len() == 3 => a.iter().map(num).collect::<Option<Vec<f64>>>(),
        Some(x) => num(x).map(|s| vec![s; 3]),
    };
    match s {
        Some(s) if s.iter().all(|v| v.is_finite() && *v > 0.0 && *v <= 1e6) => {
            Ok(Vec3::new(s[0] as f32, s[1] as f32, s[2] as f32))
        }
        _ => Err(
            c.err("scale", "expected a number or an array of 3 numbers [sx, sy, sz], each finite, > 0 and ≤ 1000000")
        ),
    }
}

/// Reads and validates a scene file.
pub fn load(path: &Path) -> Result<RunConfig> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let doc: toml::Table = toml::from_str(&text).map_err(|e| Error::format(path, e.to_string()))?;
    let name = path.file_stem().map_or("scene".into(), |s| s.to_string_lossy().into_owned());
    let dir = path.parent().unwrap_or(Path::new("."));
    from_table(doc, &text, path, dir, &name)
}

/// Validates a scene given as TOML text (the file's schema): `origin` names it in errors
/// (as `<string>`), relative paths resolve against `dir`, and its name is `scene` unless it
/// gives one.
pub fn from_str(text: &str, origin: &Path, dir: &Path) -> Result<RunConfig> {
    let doc: toml::Table = toml::from_str(text).map_err(|e| Error::format(origin, e.to_string()))?;
    from_table(doc, text, origin, dir, "scene")
}

/// Validates a scene given as a JSON value of the file's schema (tables as objects, arrays of
/// tables as arrays of objects), as [`from_str`] does; JSON `null` has no TOML form and is
/// refused where it stands.
pub fn from_json(value: &serde_json::Value, origin: &Path, dir: &Path) -> Result<RunConfig> {
    let doc = toml::Table::try_from(value).map_err(|e| {
        let why = if value.is_object() { e.to_string() } else { "expected a table (a dict) at the top".into() };
        Error::format(origin, why)
    })?;
    let text = toml::to_string(&doc).map_err(|e| Error::format(origin, e.to_string()))?;
    from_table(doc, &text, origin, dir, "scene")
}

/// Validates the parsed scene `doc` (read from `text`, hashed with the files it loads).
fn from_table(mut doc: toml::Table, text: &str, path: &Path, dir: &Path, default_name: &str) -> Result<RunConfig> {
    let ctx = Ctx::in_dir(path, dir);
    SceneKeys::TABLE.check_known(&doc, &ctx)?;
    let name = match doc.remove("name") {
        Some(v) => ctx.parse::<String>(v).map_err(|_| ctx.err("name", "must be a string"))?,
        None => default_name.to_string(),
    };
    check_file_name(&ctx, "name", &name)?;
    let mut classes = Classes::default();
    let mut meshes = parse_meshes(&ctx, doc.remove("mesh"), dir, &mut classes)?;
    let mut object_files = Vec::new();
    meshes.extend(parse_objects(&ctx, doc.remove("object"), dir, &mut classes, &mut object_files)?);
    let materials = parse_materials(&ctx, doc.remove("material"))?;
    for (name, o) in &materials {
        if let Some(class) = &o.class {
            classes.resolve(class, &ctx.at(&format!("material.{name:?}")))?;
        }
    }
    let sensors = parse_sensors(&ctx, doc.remove("sensor"))?;
    let animation = match doc.remove("animation") {
        Some(toml::Value::String(a)) if !a.is_empty() => Some(a),
        Some(_) => return Err(ctx.err("animation", "must be the name of an animation (a non-empty string)")),
        None => None,
    };
    if meshes.iter().any(|m| m.object.is_some()) {
        if let Some(i) = sensors.iter().position(|s| s.name == crate::objects::FOLDER) {
            let why =
                "is the folder of the objects' boxes in a scene with [[object]] entries; name the sensor otherwise";
            return Err(ctx.at(&format!("sensor[{i}]")).err("name", format!("{:?} {why}", crate::objects::FOLDER)));
        }
    }
    let (trajectory, rate_hz, trajectory_file) = parse_trajectory(&ctx, doc.remove("trajectory"), dir)?;
    let run = match doc.remove("run") {
        Some(toml::Value::Table(t)) => RunKeys::read(t, &ctx.at("run"))?,
        Some(_) => return Err(ctx.err("run", "must be a table ([run])")),
        None => RunKeys::default(),
    };
    let default_frames = (trajectory.duration() * rate_hz + 1e-9).floor() as u64 + 1;
    let frames = run.frames.unwrap_or(default_frames);
    check_frames(path, "run.frames", frames)?;
    let mut inputs: Vec<PathBuf> = meshes.iter().map(|m| m.path.clone()).collect();
    inputs.extend(trajectory_file);
    inputs.extend(object_files);
    inputs.extend(sensors.iter().flat_map(|s| s.config.files()));
    let scene_hash = hash_files(text, &inputs)?;
    Ok(RunConfig {
        path: path.to_path_buf(),
        name,
        scene_hash,
        meshes,
        materials,
        classes,
        sensors,
        trajectory,
        rate_hz,
        frames: frames as u32,
        seed: run.seed.unwrap_or(0),
        animation,
    })
}

/// Most frames of one run.
pub const MAX_FRAMES: u64 = 10_000_000;

/// Checks a frame count (`key` names where it came from).
pub fn check_frames(path: &Path, key: &str, frames: u64) -> Result<()> {
    if (1..=MAX_FRAMES).contains(&frames) {
        Ok(())
    } else {
        Err(Error::config(path, key, format!("{frames} is out of range: allowed 1 to {MAX_FRAMES}")))
    }
}

/// Names used as folder names must be plain: letters, digits, `_`, `-`, `.`.
fn check_file_name(ctx: &Ctx, key: &str, name: &str) -> Result<()> {
    let ok = !name.is_empty()
        && !name.starts_with('.')
        && name.chars().all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c));
    if ok {
        Ok(())
    } else {
        Err(ctx.err(key, format!("{name:?} is not allowed: use letters, digits, '_', '-', '.'")))
    }
}

fn array_of_tables(ctx: &Ctx, key: &str, v: Option<toml::Value>) -> Result<Vec<toml::Table>> {
    match v {
        None => Ok(Vec::new()),
        Some(toml::Value::Array(items)) => items
            .into_iter()
            .enumerate()
            .map(|(i, item)| match item {
                toml::Value::Table(t) => Ok(t),
                _ => Err(ctx.err(&format!("{key}[{i}]"), "must be a table")),
            })
            .collect(),
        Some(_) => Err(ctx.err(key, format!("must be an array of tables ([[{key}]])"))),
    }
}

fn parse_meshes(ctx: &Ctx, v: Option<toml::Value>, dir: &Path, classes: &mut Classes) -> Result<Vec<MeshPlacement>> {
    let tables = array_of_tables(ctx, "mesh", v)?;
    if tables.is_empty() {
        return Err(ctx.err("mesh", "the scene needs at least one [[mesh]] entry"));
    }
    tables
        .into_iter()
        .enumerate()
        .map(|(i, mut t)| {
            let c = ctx.at(&format!("mesh[{i}]"));
            let pose = PoseKeys::take(&mut t, &c)?;
            let keys = MeshKeys::read(t, &c)?;
            let scale = parse_scale(&c, keys.scale)?;
            let Some(file) = keys.path else {
                return Err(c.err("path", "missing field `path`: every [[mesh]] names its file"));
            };
            let path = dir.join(&file);
            if !path.is_file() {
                return Err(c.err("path", format!("mesh file {} does not exist", path.display())));
            }
            let q = pose.rotation;
            let transform = Mat4::from_scale_rotation_translation(
                scale,
                Quat::from_xyzw(q.x as f32, q.y as f32, q.z as f32, q.w as f32),
                pose.translation.as_vec3(),
            );
            let class = match &keys.class {
                Some(name) => classes.resolve(name, &c)?,
                None => crate::scene::class::UNLABELED,
            };
            Ok(MeshPlacement { path, up: keys.up.unwrap_or(UpAxis::Y), transform, class, object: None })
        })
        .collect()
}

/// The `[[object]]` entries as placements after the meshes (`files` gets their TUM files).
fn parse_objects(
    ctx: &Ctx,
    v: Option<toml::Value>,
    dir: &Path,
    classes: &mut Classes,
    files: &mut Vec<PathBuf>,
) -> Result<Vec<MeshPlacement>> {
    let mut out: Vec<MeshPlacement> = Vec::new();
    for (i, mut t) in array_of_tables(ctx, "object", v)?.into_iter().enumerate() {
        let c = ctx.at(&format!("object[{i}]"));
        let posed = ["translation", "rotation_deg", "rotation"].iter().any(|k| t.contains_key(*k));
        let pose = PoseKeys::take(&mut t, &c)?;
        let keys = ObjectKeys::read(t, &c)?;
        let Some(name) = keys.name else {
            return Err(c.err("name", "missing field `name`: every [[object]] is named"));
        };
        check_file_name(&c, "name", &name)?;
        if out.iter().any(|o| o.object.as_ref().is_some_and(|o| o.name == name)) {
            return Err(c.err("name", format!("{name:?} is used by another object; names must be unique")));
        }
        let Some(file) = keys.path else {
            return Err(c.err("path", "missing field `path`: every [[object]] names its mesh file"));
        };
        let path = dir.join(&file);
        if !path.is_file() {
            return Err(c.err("path", format!("mesh file {} does not exist", path.display())));
        }
        let constant = keys.velocity.is_some() || keys.angular_velocity_deg.is_some();
        let motion = match (keys.file, keys.keyframe, constant) {
            (Some(_), Some(_), _) => {
                return Err(c.err("file", "give `file` or `[[object.keyframe]]` entries, not both"))
            }
            (Some(_), _, true) | (_, Some(_), true) => {
                return Err(
                    c.err("velocity", "a constant velocity moves from the object's pose; not with `file` or keyframes")
                )
            }
            (Some(f), None, false) => {
                let tum = dir.join(&f);
                if !tum.is_file() {
                    return Err(c.err("file", format!("trajectory file {} does not exist", tum.display())));
                }
                let trajectory = Trajectory::read_tum(&tum)?;
                files.push(tum);
                Motion::Path(trajectory)
            }
            (None, Some(frames), false) => Motion::Path(Trajectory::new(parse_keyframes(&c, frames)?)),
            (None, None, true) => Motion::Constant {
                start: pose,
                twist: Twist {
                    linear: glam::DVec3::from(keys.velocity.unwrap_or([0.0; 3])),
                    angular: glam::DVec3::from(keys.angular_velocity_deg.unwrap_or([0.0; 3]).map(f64::to_radians)),
                },
            },
            (None, None, false) => Motion::Still(pose),
        };
        // Without a pose or a motion an object stands where its file puts it.
        let motion = (posed || !matches!(motion, Motion::Still(_))).then_some(motion);
        if matches!(motion, Some(Motion::Path(_))) && pose != Pose::IDENTITY {
            return Err(c.err("translation", "timed poses place the object; give its pose in them, not here"));
        }
        let class = match &keys.class {
            Some(name) => classes.resolve(name, &c)?,
            None => crate::scene::class::UNLABELED,
        };
        let transform = Mat4::from_scale(parse_scale(&c, keys.scale)?);
        let object = Some(ObjectSpec { name, node: keys.node, motion });
        out.push(MeshPlacement { path, up: keys.up.unwrap_or(UpAxis::Y), transform, class, object });
    }
    Ok(out)
}

fn parse_materials(ctx: &Ctx, v: Option<toml::Value>) -> Result<BTreeMap<String, MaterialOverride>> {
    let Some(v) = v else { return Ok(BTreeMap::new()) };
    let toml::Value::Table(t) = v else {
        return Err(ctx.err("material", "must be a table of [material.\"Name\"] tables"));
    };
    t.into_iter()
        .map(|(name, v)| {
            let c = ctx.at(&format!("material.{name:?}"));
            let toml::Value::Table(t) = v else {
                return Err(c.err("", "must be a table of material keys"));
            };
            let o = MaterialOverride::read(t, &c)?;
            if let Some((field, allowed)) = o.invalid_field() {
                return Err(c.err(field, format!("invalid value; allowed: {allowed}")));
            }
            Ok((name, o))
        })
        .collect()
}

fn parse_sensors(ctx: &Ctx, v: Option<toml::Value>) -> Result<Vec<SensorSpec>> {
    let tables = array_of_tables(ctx, "sensor", v)?;
    let mut specs: Vec<SensorSpec> = Vec::new();
    for (i, mut t) in tables.into_iter().enumerate() {
        let c = ctx.at(&format!("sensor[{i}]"));
        let name = match t.remove("name") {
            Some(toml::Value::String(s)) => s,
            Some(_) => return Err(c.err("name", "must be a string")),
            None => format!("sensor{i}"),
        };
        check_file_name(&c, "name", &name)?;
        if specs.iter().any(|s| s.name == name) {
            return Err(c.err("name", format!("{name:?} is used by another sensor; names must be unique")));
        }
        let kind = match t.remove("kind") {
            Some(toml::Value::String(s)) => s,
            _ => {
                return Err(c.err(
                    "kind",
                    format!("missing or not a string; expected one of {}", sensor::kind_names().join(", ")),
                ))
            }
        };
        let ground_truth = match t.remove("ground_truth") {
            None => true,
            Some(toml::Value::Boolean(b)) => b,
            Some(_) => return Err(c.err("ground_truth", "must be true or false")),
        };
        let mount = PoseKeys::take(&mut t, &c)?;
        let config = sensor::parse_config(&kind, t, &c)?;
        config.check_mount(&mount, &c)?;
        for (key, used, what) in config.uses() {
            let Some(s) = specs.iter().find(|s| s.name == used) else {
                let before: Vec<String> = specs.iter().map(|s| format!("{:?}", s.name)).collect();
                let before = if before.is_empty() { "none".to_string() } else { before.join(", ") };
                return Err(
                    c.err(key, format!("{used:?} is not a sensor listed before this one (before it: {before})"))
                );
            };
            if !what.contains(&s.config.gives()) {
                let wanted: Vec<&str> = what.iter().map(|g| g.what()).collect();
                return Err(c.err(key, format!("{used:?} is a {}; expected {}", s.config.kind(), wanted.join(" or "))));
            }
        }
        if config.parents_base_link() {
            if let Some(other) = specs.iter().find(|s| s.config.parents_base_link()) {
                return Err(c.err(
                    "kind",
                    format!("{:?} already gives base_link its odometry; a rig has one odometry", other.name),
                ));
            }
        }
        specs.push(SensorSpec { name, mount, config, ground_truth });
    }
    Ok(specs)
}

fn parse_trajectory(ctx: &Ctx, v: Option<toml::Value>, dir: &Path) -> Result<(Trajectory, f64, Option<PathBuf>)> {
    let Some(v) = v else { return Ok((Trajectory::default(), 10.0, None)) };
    let c = ctx.at("trajectory");
    let toml::Value::Table(t) = v else { return Err(c.err("", "must be a table ([trajectory])")) };
    let keys = TrajectoryKeys::read(t, &c)?;
    let rate = keys.rate_hz.unwrap_or(10.0);
    if let Some(file) = keys.file {
        if keys.keyframe.is_some() {
            return Err(c.err("file", "give `file` or `[[trajectory.keyframe]]` entries, not both"));
        }
        let path = dir.join(&file);
        if !path.is_file() {
            return Err(c.err("file", format!("trajectory file {} does not exist", path.display())));
        }
        return Ok((Trajectory::read_tum(&path)?, rate, Some(path)));
    }
    let keyframes = parse_keyframes(&c, keys.keyframe.unwrap_or_default())?;
    Ok((Trajectory::new(keyframes), rate, None))
}

/// `[[….keyframe]]` tables under `c`: times strictly increasing, each with its pose.
fn parse_keyframes(c: &Ctx, tables: Vec<toml::Table>) -> Result<Vec<(f64, Pose)>> {
    let mut keyframes: Vec<(f64, Pose)> = Vec::new();
    for (i, mut t) in tables.into_iter().enumerate() {
        let kc = c.at(&format!("keyframe[{i}]"));
        let pose = PoseKeys::take(&mut t, &kc)?;
        let Some(time) = KeyframeKeys::read(t, &kc)?.t else {
            return Err(kc.err("t", "missing field `t`: every keyframe has a time"));
        };
        if keyframes.last().is_some_and(|(prev, _)| time <= *prev) {
            return Err(kc.err("t", "keyframe times must be finite and strictly increasing"));
        }
        keyframes.push((time, pose));
    }
    Ok(keyframes)
}

/// SHA-256 of the scene text and every file it reads (meshes, sensor tables).
fn hash_files(text: &str, files: &[PathBuf]) -> Result<String> {
    let mut h = Sha256::new();
    h.update(text.as_bytes());
    for f in files {
        let bytes = std::fs::read(f).map_err(|e| Error::io(f, e))?;
        h.update(&bytes);
    }
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}
