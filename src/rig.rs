//! The rig: a run's cast stage, scene buffers and sensors on one engine, capturing frames in
//! memory. A frame is captured along the scene's trajectory ([`Rig::capture`], what `render`
//! writes) or along a path a caller builds pose by pose ([`Rig::capture_at`], Python's
//! `render_at`); both go through one capture, so one pose at one time gives the same bits.

use crate::bag::{self, Message};
use crate::cast::{Backend, Caster};
use crate::config::{RunConfig, SensorSpec};
use crate::engine::{Engine, SceneBuffers};
use crate::error::{Error, Result};
use crate::pose::{Pose, Trajectory};
use crate::scene::{motion::Motion, Scene};
use crate::sensor::plugin::{Capture, FrameCtx, Given, Sensor};

/// One frame of the rig: (sensor index, product) and, with a bag, the frame's messages.
#[derive(Debug, Default)]
pub struct RigFrame {
    /// The files, by sensor index.
    pub products: Vec<(usize, crate::product::Product)>,
    /// The objects of the frame (`objects/<frame:06>.json`), when the scene has any.
    pub objects: Option<serde_json::Value>,
    /// The bag messages: the rig's, then each sensor's.
    pub messages: Vec<Message>,
}

/// Where a frame is captured: its index, its time and the rig's path through it.
#[derive(Debug, Clone, Copy)]
pub struct FrameAt<'t> {
    /// The frame's index: the key of its noise, and how a sensor's state counts frames.
    pub index: u32,
    /// Its time, s.
    pub time_s: f64,
    /// The rig's path: its pose at `time_s`, before it (what the sensors with state integrate)
    /// and after it (over the frame's own sweep: a scan, a rolling shutter).
    pub trajectory: &'t Trajectory,
}

/// A run's cast stage, scene buffers and sensors on one engine: captures frames in memory.
pub struct Rig<'g> {
    engine: Engine<'g>,
    /// The cast stage.
    pub caster: Caster,
    scene_buffers: SceneBuffers,
    sensors: Vec<Box<dyn Sensor>>,
    /// The frame each sensor's state is ready for (the one after the last it captured).
    ready_for: Vec<u32>,
    /// Whether the rig's `/tf` carries `world` → `base_link` (not when an odometry parents it).
    base_tf: bool,
    /// The scene, kept where objects move or a caller may place them.
    scene: Option<Scene>,
    /// The time the objects are placed at (NaN: not yet placed as they now move).
    placed_at: f64,
    /// The frame period (the interval a frame's rays sweep the moving objects over), s.
    period_s: f64,
    /// Where the cast stage runs (for a rebuild when a caller first places a still object).
    backend: Backend,
    /// The scene's entries (instance id − 1).
    entries: Vec<crate::scene::Entry>,
    /// Per sensor: whether a sensor after it uses it (it then hands over its readings).
    used: Vec<bool>,
    /// Whether the sensors draw their 8-bit previews ([`Rig::without_previews`]).
    previews: bool,
}

impl<'g> Rig<'g> {
    /// Builds the BVH of `scene`, the cast stage on `backend` and every sensor of `cfg` on
    /// `engine`. The rig keeps the scene where objects move; else the cast stage takes its
    /// triangles over ([`Caster::for_scene_taking`]) and the rest is dropped once the scene
    /// buffers hold what the passes read, so that no copy of the triangles outlives the set-up.
    pub fn new(engine: Engine<'g>, cfg: &RunConfig, scene: Scene, backend: Backend) -> Result<Rig<'g>> {
        Self::build(engine, cfg, scene, backend, false)
    }

    /// As [`Rig::new`], keeping a scene with `[[object]]` entries so that a caller can place
    /// them ([`Rig::set_object_motion`]).
    pub fn placeable(engine: Engine<'g>, cfg: &RunConfig, scene: Scene, backend: Backend) -> Result<Rig<'g>> {
        Self::build(engine, cfg, scene, backend, true)
    }

    fn build(
        engine: Engine<'g>,
        cfg: &RunConfig,
        mut scene: Scene,
        backend: Backend,
        placeable: bool,
    ) -> Result<Rig<'g>> {
        let period_s = 1.0 / cfg.rate_hz;
        let keep = placeable && !scene.objects.is_empty();
        let caster = if keep {
            Caster::for_scene(engine.gpu(), &scene, 0.0, period_s, backend)?
        } else {
            Caster::for_scene_taking(engine.gpu(), &mut scene, 0.0, period_s, backend)?
        };
        let scene_buffers = SceneBuffers::new(&engine, &scene);
        let sensors: Vec<_> = cfg.sensors.iter().map(|s| s.config.build(engine)).collect::<Result<_>>()?;
        let ready_for = vec![0; sensors.len()];
        let base_tf = !cfg.odometry_parents_base_link();
        let entries = scene.entries.clone();
        let scene = (keep || caster.is_two_level()).then_some(scene);
        crate::heap::trim();
        let used = cfg
            .sensors
            .iter()
            .map(|s| cfg.sensors.iter().any(|o| o.config.uses().iter().any(|(_, name, _)| *name == s.name)))
            .collect();
        Ok(Rig {
            engine,
            caster,
            scene_buffers,
            sensors,
            ready_for,
            base_tf,
            scene,
            placed_at: 0.0,
            period_s,
            backend,
            entries,
            used,
            previews: true,
        })
    }

    /// Leaves the 8-bit previews out of every frame (what a caller that keeps arrays, not
    /// files, has no use for: Python's).
    pub fn without_previews(mut self) -> Rig<'g> {
        self.previews = false;
        self
    }

    /// The scene's entries (instance id − 1): its `[[mesh]]` and `[[object]]` entries, then
    /// the nodes an animation moves.
    pub fn entries(&self) -> &[crate::scene::Entry] {
        &self.entries
    }

    /// The index of object `name` among the scene's, or an error listing those a caller can
    /// place (none unless the rig was built [`Rig::placeable`] or its objects move).
    pub fn object(&self, name: &str) -> Result<usize> {
        let Some(scene) = &self.scene else {
            return Err(Error::Argument(format!("no object {name:?} to place: the scene has no [[object]] entries")));
        };
        scene.objects.iter().position(|o| o.name == name).ok_or_else(|| {
            let names: Vec<_> = scene.objects.iter().map(|o| format!("{:?}", o.name)).collect();
            Error::Argument(format!("no object {name:?} in the scene; its objects: {}", names.join(", ")))
        })
    }

    /// The instance id of the surface of triangle `prim` (0: none).
    pub fn instance_of(&self, prim: u32) -> u16 {
        self.scene_buffers.prim_label.get(prim as usize).map_or(0, |&l| (l >> 16) as u16)
    }

    /// Makes object `name` move as `motion` from now on. An object that stood still until now
    /// becomes an instance of the two-level tree: the cast stage is built again, once.
    pub fn set_object_motion(&mut self, name: &str, motion: Motion) -> Result<()> {
        let k = self.object(name)?;
        let Some(scene) = &mut self.scene else { unreachable!("Rig::object found it in the scene") };
        let o = &mut scene.objects[k];
        let in_tree = self.caster.is_two_level() && o.placed();
        o.motion = motion.clone();
        o.driven = true;
        let entry = o.entry as usize;
        if !in_tree {
            let _span = crate::profile::span("moving objects: cast stage rebuilt");
            scene.place_at(0.0);
            self.caster = Caster::for_scene(self.engine.gpu(), scene, 0.0, self.period_s, self.backend)?;
        }
        // The object's box and its entry's motion change; the rest of the buffers stand.
        let mut boxes = self.scene_buffers.boxes.to_vec();
        boxes[k].motion = motion.clone();
        self.scene_buffers.boxes = boxes.into();
        let mut motions = self.scene_buffers.motions.to_vec();
        motions[entry] = motion;
        self.scene_buffers.motions = motions.into();
        self.placed_at = f64::NAN;
        Ok(())
    }

    /// Places the moving objects for the frame at time `t` (s), in the scene (at `t`) and in
    /// the cast stage's top-level tree (over the frame period from `t`: a ray given its own
    /// time sees each object where it is then), unless they are there already.
    fn place_objects(&mut self, t: f64) -> Result<()> {
        let Some(scene) = &mut self.scene else { return Ok(()) };
        if self.placed_at == t || !self.caster.is_two_level() {
            return Ok(());
        }
        let _span = crate::profile::span("moving objects: placement");
        scene.place_at(t);
        self.caster.place(self.engine.gpu(), scene, t, self.period_s)?;
        self.placed_at = t;
        Ok(())
    }

    /// Forgets every sensor's state: the next frame of each starts afresh, as frame 0 does
    /// (and [`Rig::warm_up`] replays the history of those with state).
    pub fn reset(&mut self) {
        for s in &mut self.sensors {
            s.reset();
        }
        self.ready_for.fill(u32::MAX);
    }

    /// Brings every sensor with state across frames to where one process would have it before
    /// frame `i`: when its last capture was not frame `i − 1`, it starts afresh and captures its
    /// history frames before `i`, writing nothing; so do the sensors it is built on
    /// ([`SensorConfig::uses`](crate::sensor::plugin::SensorConfig::uses)), frame by frame
    /// before it, so that it sees what they gave then.
    pub fn warm_up(&mut self, cfg: &RunConfig, i: u32, seed: u64) -> Result<()> {
        for k in 0..self.sensors.len() {
            let history = cfg.sensors[k].config.history_frames();
            if history == 0 || self.ready_for[k] == i {
                continue;
            }
            let used = self.used_by(cfg, k);
            self.sensors[k].reset();
            for &u in &used {
                self.sensors[u].reset();
            }
            for j in i.saturating_sub(history)..i {
                let at = FrameAt { index: j, time_s: cfg.frame_time(j), trajectory: &cfg.trajectory };
                let mut earlier = vec![Given::default(); k];
                for &u in &used {
                    let mut c = self.capture_one(cfg, u, &at, seed, false, &earlier)?;
                    earlier[u] = given(&cfg.sensors[u], &mut c);
                }
                self.capture_one(cfg, k, &at, seed, false, &earlier)?;
            }
        }
        Ok(())
    }

    /// The sensors before sensor `k` that it is built on.
    fn used_by(&self, cfg: &RunConfig, k: usize) -> Vec<usize> {
        cfg.sensors[k]
            .config
            .uses()
            .iter()
            .filter_map(|(_, name, _)| cfg.sensors[..k].iter().position(|s| &s.name == name))
            .collect()
    }

    /// Captures sensor `k` at `at`, after the sensors before it gave `earlier`.
    fn capture_one(
        &mut self,
        cfg: &RunConfig,
        k: usize,
        at: &FrameAt,
        seed: u64,
        bag: bool,
        earlier: &[Given],
    ) -> Result<Capture> {
        let spec = &cfg.sensors[k];
        self.place_objects(at.time_s)?;
        let ctx = FrameCtx {
            engine: self.engine,
            caster: &self.caster,
            scene: &self.scene_buffers,
            frame: at.index,
            time_s: at.time_s,
            frame_period_s: self.period_s,
            pose: at.trajectory.pose_at(at.time_s).compose(&spec.mount),
            trajectory: at.trajectory,
            mount: spec.mount,
            seed,
            sensor_index: k as u32,
            name: &spec.name,
            bag,
            ground_truth: spec.ground_truth,
            previews: self.previews,
            earlier,
            give: self.used[k],
        };
        let _span = crate::profile::frame_span("sensor frame", || spec.config.kind().to_string());
        let capture = self.sensors[k].capture(&ctx)?;
        self.ready_for[k] = at.index + 1;
        Ok(capture)
    }

    /// Captures frame `i` of every sensor along the scene's trajectory, and with `bag` its
    /// messages: `/tf_static` on frame 0, then the rig's `/tf` and ground-truth odometry, then
    /// the sensors'.
    pub fn capture(&mut self, cfg: &RunConfig, i: u32, seed: u64, bag: bool) -> Result<RigFrame> {
        let at = FrameAt { index: i, time_s: cfg.frame_time(i), trajectory: &cfg.trajectory };
        self.capture_at(cfg, &at, seed, bag, None)
    }

    /// Captures the frame at `at`, of every sensor or of those `only` names by index and the
    /// sensors they are built on (the others capture nothing and keep their state), as
    /// [`Rig::capture`] does. A sensor with state takes up from its last capture: along a path
    /// built pose by pose, that is the previous call's frame.
    pub fn capture_at(
        &mut self,
        cfg: &RunConfig,
        at: &FrameAt,
        seed: u64,
        bag: bool,
        only: Option<&[usize]>,
    ) -> Result<RigFrame> {
        let mut wanted = vec![only.is_none(); self.sensors.len()];
        let mut todo: Vec<usize> = only.unwrap_or(&[]).to_vec();
        while let Some(k) = todo.pop() {
            wanted[k] = true;
            todo.extend(self.used_by(cfg, k).into_iter().filter(|&u| !wanted[u]));
        }
        let mut out = RigFrame::default();
        if bag {
            if at.index == 0 {
                out.messages.push(tf_static(cfg, at.time_s));
            }
            out.messages.extend(bag::rig_messages(at.trajectory, at.time_s, self.base_tf));
        }
        let mut hits = Vec::new();
        let mut earlier: Vec<Given> = Vec::with_capacity(self.sensors.len());
        for k in 0..self.sensors.len() {
            if !wanted[k] {
                earlier.push(Given::default());
                continue;
            }
            let mut capture = self.capture_one(cfg, k, at, seed, bag, &earlier)?;
            earlier.push(given(&cfg.sensors[k], &mut capture));
            if !self.scene_buffers.boxes.is_empty() {
                hits.push(crate::objects::hits(capture.products.iter()));
            }
            out.products.extend(capture.products.into_iter().map(|p| (k, p)));
            out.messages.extend(bag::topics::messages(&cfg.sensors[k].name, at.time_s, &capture.topics));
        }
        if !self.scene_buffers.boxes.is_empty() {
            let sensors: Vec<(&str, Pose)> =
                cfg.sensors.iter().zip(&wanted).filter(|(_, w)| **w).map(|(s, _)| (s.name.as_str(), s.mount)).collect();
            let boxes = &self.scene_buffers.boxes;
            let frame = (at.index, at.time_s);
            out.objects = Some(crate::objects::frame_json(at.trajectory, &sensors, boxes, frame, &hits));
            if bag {
                out.messages.push(bag::objects_markers(at.time_s, boxes, &self.scene_buffers.classes));
            }
        }
        Ok(out)
    }
}

/// The rig's `/tf_static` at `time_s`: each sensor's mount and frames on `base_link`.
pub fn tf_static(cfg: &RunConfig, time_s: f64) -> Message {
    let frames: Vec<_> = cfg.sensors.iter().map(|s| (s.name.clone(), s.mount, s.config.frames(&s.name))).collect();
    bag::tf_static(time_s, &frames)
}

/// What sensor `spec` gave in `capture` (taken out of it), for the sensors after it.
fn given(spec: &SensorSpec, capture: &mut Capture) -> Given {
    let (readings, estimate) = (capture.readings.take(), capture.estimate.take());
    Given { name: spec.name.clone(), mount: spec.mount, readings, estimate }
}
