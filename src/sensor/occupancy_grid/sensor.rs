//! The occupancy grid's frame: its sources' readings placed in the world by the rig pose (true
//! or an odometry's), cut to the height band and turned into the passes' integer rays and
//! cones; the passes' update; the map, its probabilities, its preview and its score.

use glam::{DAffine3, DVec3, Vec3};
use rayon::prelude::*;

use super::config::{Model, OccupancyGridConfig, Poses};
use super::grid::GridSpec;
use super::layout::{
    fixed, probability, GpuGridCone, GpuGridParams, GpuGridRay, MARK_SEEN, MAX_REACH_CELLS, SHADER, SUB,
};
use super::model::{axis, logit, murphy_table, sub_cells, tan_bound};
use super::score::{self, Score};
use super::{truth, twin};
use crate::engine::{BindLayout, Binding, Buffer, Engine, Pass};
use crate::error::{Error, Result};
use crate::output::plot::Canvas;
use crate::pose::Pose;
use crate::product::{ImageF32, ImageRgb8, Product, Topic};
use crate::sensor::plugin::{Capture, FrameCtx, Given, Readings, Sensor};

/// An occupancy grid with its passes and, once its first frame has placed it, its buffers.
pub struct OccupancyGrid {
    cfg: OccupancyGridConfig,
    layout: BindLayout,
    passes: [Pass; 3],
    params: Buffer,
    state: Option<State>,
}

/// The grid once placed: its extent, the truth, the model in force, the device buffers and
/// what the previews draw.
struct State {
    spec: GridSpec,
    truth: Vec<bool>,
    model: Model,
    cells: Buffer,
    marks: Buffer,
    delta: Buffer,
    rays: Buffer,
    cones: Buffer,
    lut: Buffer,
    /// Each source's start in the Murphy table (cone sources under Murphy's model).
    lut_at: Vec<Option<u32>>,
    lut_values: Vec<i32>,
    /// The rig positions the readings were placed from, frame by frame.
    trail: Vec<[f64; 2]>,
    /// Each frame's score so far.
    scores: Vec<(u32, Score)>,
}

/// One frame's beams as the passes take them, and as the preview draws them.
struct FrameBeams {
    rays: Vec<GpuGridRay>,
    cones: Vec<GpuGridCone>,
    shapes: Vec<Shape>,
    /// Whether a source's Murphy table was added (the table buffer is stale).
    lut_changed: bool,
}

/// A line of the score plot: its name, colour and value.
type Series = (&'static str, [u8; 3], fn(&Score) -> f64);

/// A frame's cone as the preview draws it: apex (world x, y), axis angle, half-angle (rad),
/// the reading (m; none: no echo) and the reach.
struct Shape([f64; 2], f64, f64, Option<f64>, f64);

/// Most of a frame's rays the preview draws (every k-th of a larger scan).
const PREVIEW_RAYS: usize = 2000;

impl OccupancyGrid {
    /// Builds the passes (the buffers wait for the first frame, which knows the extent).
    pub fn new(engine: Engine, cfg: OccupancyGridConfig) -> Result<OccupancyGrid> {
        use Binding::*;
        let layout =
            engine.layout("rangesim.occupancy_grid", &[Uniform, Read, Read, Read, ReadWrite, ReadWrite, ReadWrite]);
        let module = engine.shader(&SHADER);
        let p = |label: &'static str, entry: &str, cpu| engine.pass(label, &module, entry, &layout, cpu);
        Ok(OccupancyGrid {
            passes: [
                p("rangesim.occupancy_grid.mark_rays", "mark_rays", twin::mark_rays),
                p("rangesim.occupancy_grid.cone_cells", "cone_cells", twin::cone_cells),
                p("rangesim.occupancy_grid.apply", "apply", twin::apply),
            ],
            layout,
            params: engine.uniform("rangesim.occupancy_grid.params", std::mem::size_of::<GpuGridParams>() as u64),
            state: None,
            cfg,
        })
    }

    /// The sources' readings of this frame, in the order of the source names.
    fn sources<'a>(&self, ctx: &'a FrameCtx) -> Result<Vec<(&'a Given, &'a Readings)>> {
        self.cfg
            .sources
            .iter()
            .map(|name| {
                let g = ctx.earlier.iter().find(|g| &g.name == name).ok_or_else(|| {
                    Error::Limit(format!("occupancy grid {:?}: its source {name:?} ran no frame before it", ctx.name))
                })?;
                let r = g.readings.as_ref().ok_or_else(|| {
                    Error::Limit(format!("occupancy grid {:?}: its source {name:?} gave no readings", ctx.name))
                })?;
                Ok((g, r))
            })
            .collect()
    }

    /// The rig pose the readings are placed from.
    fn rig_pose(&self, ctx: &FrameCtx) -> Result<Pose> {
        match &self.cfg.poses {
            Poses::Truth => Ok(ctx.trajectory.pose_at(ctx.time_s)),
            Poses::Odometry(name) => {
                ctx.earlier.iter().find(|g| &g.name == name).and_then(|g| g.estimate).ok_or_else(|| {
                    Error::Limit(format!("occupancy grid {:?}: odometry {name:?} gave no estimate", ctx.name))
                })
            }
        }
    }

    /// Places the grid on its first frame: the extent (given, or the scene's bounds in the
    /// band), the true map, the model and the buffers, every cell at the prior.
    fn place(&self, ctx: &FrameCtx, sources: &[(&Given, &Readings)]) -> Result<State> {
        let c = &self.cfg;
        let triangles: Vec<[Vec3; 3]> = ctx.caster.triangles().collect();
        let ground = ctx.trajectory.pose_at(ctx.trajectory.start()).translation.z;
        let band = [c.band_m[0] + ground, c.band_m[1] + ground];
        let spec = truth::spec_for(&triangles, c.resolution_m, band, c.area)?;
        let bytes = ctx.engine.max_binding_bytes();
        if spec.cells() as u64 * 4 > bytes {
            return Err(Error::Limit(format!(
                "occupancy grid {:?}: {} × {} cells need {} MiB in one binding; {} allows {} MiB",
                ctx.name,
                spec.width,
                spec.height,
                (spec.cells() as u64 * 4) >> 20,
                ctx.engine.adapter(),
                bytes >> 20
            )));
        }
        let cones: Vec<bool> = sources.iter().map(|(_, r)| r.half_angle_rad > 0.0).collect();
        let truth = truth::true_grid(&triangles, &spec);
        Ok(State::new(ctx.engine, c, spec, truth, &cones))
    }
}

impl State {
    /// A grid over `spec` on `engine`, every cell at the prior, for sources of which `cones`
    /// says which have cones (the model, when `cfg` leaves it, is Murphy's when all have).
    fn new(e: Engine, c: &OccupancyGridConfig, spec: GridSpec, truth: Vec<bool>, cones: &[bool]) -> State {
        let model = c.model.unwrap_or(if cones.iter().all(|&k| k) { Model::Murphy } else { Model::LogOdds });
        let prior = vec![fixed(logit(c.prior_occupied)); spec.cells()];
        let words = spec.cells() as u64 * 4;
        State {
            truth,
            model,
            cells: e.storage_init("rangesim.occupancy_grid.cells", bytemuck::cast_slice(&prior)),
            marks: e.storage("rangesim.occupancy_grid.marks", words),
            delta: e.storage("rangesim.occupancy_grid.delta", words),
            rays: e.storage("rangesim.occupancy_grid.rays", std::mem::size_of::<GpuGridRay>() as u64),
            cones: e.storage("rangesim.occupancy_grid.cones", std::mem::size_of::<GpuGridCone>() as u64),
            lut: e.storage("rangesim.occupancy_grid.lut", 16),
            lut_at: vec![None; cones.len()],
            lut_values: Vec::new(),
            trail: Vec::new(),
            scores: Vec::new(),
            spec,
        }
    }
}

/// Sub-cells from the grid's corner of world point `p`.
fn to_sub(spec: &GridSpec, p: [f64; 2]) -> [i32; 2] {
    let k = SUB as f64 / spec.resolution_m;
    [((p[0] - spec.origin[0]) * k).round() as i32, ((p[1] - spec.origin[1]) * k).round() as i32]
}

/// The part `t0..t1` (fractions of the segment `a`→`b`) whose z lies in the band, if any.
fn clip_to_band(a: DVec3, b: DVec3, band: [f64; 2]) -> Option<(f64, f64)> {
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    let dz = b.z - a.z;
    if dz.abs() < 1e-12 {
        return (a.z >= band[0] && a.z <= band[1]).then_some((0.0, 1.0));
    }
    let (ta, tb) = ((band[0] - a.z) / dz, (band[1] - a.z) / dz);
    t0 = t0.max(ta.min(tb));
    t1 = t1.min(ta.max(tb));
    (t0 <= t1).then_some((t0, t1))
}

/// The cell box (first i, first j, width, height) of a sector with apex `o`, axis angle
/// `theta`, half-angle `beta` and radius `reach` (world m), a cell of margin around it, cut to
/// the grid; none when nothing of it is on the grid.
fn sector_cells(spec: &GridSpec, o: [f64; 2], theta: f64, beta: f64, reach: f64) -> Option<[i32; 4]> {
    let mut pts = vec![o];
    for a in [theta - beta, theta + beta] {
        pts.push([o[0] + reach * a.cos(), o[1] + reach * a.sin()]);
    }
    for k in -4..=4 {
        let a = k as f64 * std::f64::consts::FRAC_PI_2;
        if a >= theta - beta && a <= theta + beta {
            pts.push([o[0] + reach * a.cos(), o[1] + reach * a.sin()]);
        }
    }
    let cell = |v: f64, o: f64| ((v - o) / spec.resolution_m).floor() as i64;
    let lo_x = pts.iter().map(|p| cell(p[0], spec.origin[0])).min()? - 1;
    let hi_x = pts.iter().map(|p| cell(p[0], spec.origin[0])).max()? + 1;
    let lo_y = pts.iter().map(|p| cell(p[1], spec.origin[1])).min()? - 1;
    let hi_y = pts.iter().map(|p| cell(p[1], spec.origin[1])).max()? + 1;
    let (i0, i1) = (lo_x.max(0), hi_x.min(spec.width as i64 - 1));
    let (j0, j1) = (lo_y.max(0), hi_y.min(spec.height as i64 - 1));
    (i0 <= i1 && j0 <= j1).then_some([i0 as i32, j0 as i32, (i1 - i0 + 1) as i32, (j1 - j0 + 1) as i32])
}

/// Ray `b` of a source mounted at `mount` (its max range `max_range`, clearing `clear` m when
/// it has no return) placed by `rig`: its part in the band (rig frame), on the world's plane.
fn place_ray(
    spec: &GridSpec,
    band: [f64; 2],
    rig: &DAffine3,
    mount: &DAffine3,
    b: &crate::sensor::plugin::BeamReading,
    max_range: f64,
    clear: f64,
) -> Option<GpuGridRay> {
    let origin = mount.transform_point3(b.origin);
    let dir = mount.transform_vector3(b.axis);
    let (len, hit) = match b.range_m.is_finite() && b.range_m <= max_range {
        true => (b.range_m, true),
        false if clear > 0.0 => (clear, false),
        false => return None,
    };
    let end = origin + dir * len;
    let (t0, t1) = clip_to_band(origin, end, band)?;
    // A return outside the band clears the part inside it, and fills nothing.
    let mut hit = hit && t1 >= 1.0;
    let (a, mut z) = (origin + (end - origin) * t0, origin + (end - origin) * t1);
    let reach_max = MAX_REACH_CELLS * spec.resolution_m;
    if (z - a).length() > reach_max {
        z = a + (z - a).normalize() * reach_max;
        hit = false;
    }
    let (wa, wz) = (rig.transform_point3(a), rig.transform_point3(z));
    Some(GpuGridRay { o: to_sub(spec, [wa.x, wa.y]), e: to_sub(spec, [wz.x, wz.y]), hit: hit as u32, _pad: [0; 3] })
}

/// `p` as an affine map (a matrix: cheaper than the quaternion per point).
fn affine(p: &Pose) -> DAffine3 {
    DAffine3::from_rotation_translation(p.rotation, p.translation)
}

/// A squared distance in sub-cells of `m` metres, saturated.
fn sub2(m: f64, res: f64) -> u32 {
    let s = sub_cells(m.max(0.0), res).min(u16::MAX as i64) as u64;
    (s * s).min(u32::MAX as u64) as u32
}

impl OccupancyGrid {
    /// This frame's rays and cones from every source, and their shapes for the preview.
    fn beams(&self, st: &mut State, rig: &Pose, sources: &[(&Given, &Readings)]) -> Result<FrameBeams> {
        let c = &self.cfg;
        let res = st.spec.resolution_m;
        let reach_max = MAX_REACH_CELLS * res;
        let (mut rays, mut cones, mut shapes) = (Vec::new(), Vec::new(), Vec::new());
        let mut lut_changed = false;
        let mut total = 0u64;
        for (s, (given, readings)) in sources.iter().enumerate() {
            let clear = c.clear_range_m.unwrap_or(readings.max_range_m).min(readings.max_range_m);
            let cone = readings.half_angle_rad > 0.0;
            if cone && st.model == Model::Murphy && st.lut_at[s].is_none() {
                let t = murphy_table(readings.half_angle_rad, readings.max_range_m, res, c.max_occupied);
                st.lut_at[s] = Some(st.lut_values.len() as u32);
                st.lut_values.extend_from_slice(&t.values);
                lut_changed = true;
            }
            if !cone && st.model == Model::Murphy {
                return Err(Error::Limit(format!(
                    "occupancy grid: Murphy's model is a sonar model; source {:?} has rays, not cones \
                     (set model = \"log_odds\")",
                    given.name
                )));
            }
            let world = rig.compose(&given.mount);
            if !cone {
                // Rays, each placed on its own (many: a lidar's scan, a depth camera's pixels).
                let (rig, mount) = (affine(rig), affine(&given.mount));
                let placed: Vec<GpuGridRay> = readings
                    .beams
                    .par_iter()
                    .filter_map(|b| place_ray(&st.spec, c.band_m, &rig, &mount, b, readings.max_range_m, clear))
                    .collect();
                rays.extend(placed);
                continue;
            }
            for b in &readings.beams {
                let reading = (b.range_m.is_finite() && b.range_m <= readings.max_range_m).then_some(b.range_m);
                {
                    let origin = given.mount.transform_point(b.origin);
                    if origin.z < c.band_m[0] || origin.z > c.band_m[1] {
                        continue;
                    }
                    let w = world.rotation * b.axis;
                    if w.x.hypot(w.y) < 1e-6 {
                        continue;
                    }
                    let apex = world.transform_point(b.origin);
                    let o = [apex.x, apex.y];
                    let theta = w.y.atan2(w.x);
                    let beta = readings.half_angle_rad;
                    if tan_bound(beta) > 4096 {
                        return Err(Error::Limit(format!(
                            "occupancy grid: source {:?} has a cone of half-angle {:.1}°; at most 86°",
                            given.name,
                            beta.to_degrees()
                        )));
                    }
                    let tol = c.tolerance_m.unwrap_or(readings.resolution_m).max(res);
                    let (s_lo2, s_hi2, reach) = match reading {
                        Some(r) => (sub2(r - tol, res), sub2(r + tol, res), (r + tol).min(readings.max_range_m)),
                        None if clear > 0.0 => (u32::MAX, 0, clear),
                        None => continue,
                    };
                    let reach = reach.min(reach_max);
                    let Some(cells) = sector_cells(&st.spec, o, theta, beta, reach) else { continue };
                    let n = cells[2] as u64 * cells[3] as u64;
                    cones.push(GpuGridCone {
                        o: to_sub(&st.spec, o),
                        axis: axis(w.x, w.y),
                        cells,
                        first: total as u32,
                        s_lo2,
                        s_hi2,
                        reach2: sub2(reach, res),
                        tan_max: tan_bound(beta),
                        murphy: (st.model == Model::Murphy) as u32,
                        lut: st.lut_at[s].unwrap_or(0),
                        lut_r: (readings.max_range_m / res).ceil() as u32 + 1,
                        _pad: [0; 4],
                    });
                    total += n;
                    shapes.push(Shape(o, theta, beta, reading, reach));
                }
            }
        }
        if total > u32::MAX as u64 / 2 {
            return Err(Error::Limit(format!("occupancy grid: the frame's cones cover {total} cells")));
        }
        Ok(FrameBeams { rays, cones, shapes, lut_changed })
    }

    /// Uploads a frame's beams (growing the buffers as needed) and runs the passes.
    fn update(&self, engine: Engine, st: &mut State, rays: &[GpuGridRay], cones: &[GpuGridCone]) -> Result<()> {
        let grow = |buf: &mut Buffer, label: &str, bytes: &[u8]| {
            if bytes.len() as u64 > buf.size() {
                *buf = engine.storage(label, (bytes.len() as u64).next_power_of_two());
            }
            if !bytes.is_empty() {
                engine.write(buf, 0, bytes);
            }
        };
        grow(&mut st.rays, "rangesim.occupancy_grid.rays", bytemuck::cast_slice(rays));
        grow(&mut st.cones, "rangesim.occupancy_grid.cones", bytemuck::cast_slice(cones));
        let cone_cells = cones.last().map_or(0, |c| c.first + (c.cells[2] * c.cells[3]) as u32);
        let c = &self.cfg;
        let l_prior = logit(c.prior_occupied);
        let params = GpuGridParams {
            width: st.spec.width,
            height: st.spec.height,
            rays: rays.len() as u32,
            cones: cones.len() as u32,
            cone_cells,
            l_min: fixed(c.l_min),
            l_max: fixed(c.l_max),
            l_hit: fixed(c.l_occupied - l_prior),
            l_miss: fixed(c.l_free - l_prior),
            _pad: [0; 3],
        };
        engine.write(&self.params, 0, bytemuck::bytes_of(&params));
        let group = engine.bind(
            "rangesim.occupancy_grid",
            &self.layout,
            &[&self.params, &st.rays, &st.cones, &st.lut, &st.cells, &st.marks, &st.delta],
        );
        let [mark_rays, cone_cells_pass, apply] = &self.passes;
        if !rays.is_empty() {
            engine.dispatch(mark_rays, &group, rays.len() as u32)?;
        }
        if cone_cells > 0 {
            engine.dispatch(cone_cells_pass, &group, cone_cells)?;
        }
        engine.dispatch(apply, &group, st.spec.cells() as u32)
    }
}

impl OccupancyGrid {
    /// One frame's update: the sources' beams placed by `rig` and fused; the cones' shapes and
    /// the rays, for the preview.
    fn step(
        &self,
        engine: Engine,
        st: &mut State,
        rig: &Pose,
        sources: &[(&Given, &Readings)],
    ) -> Result<(Vec<Shape>, Vec<GpuGridRay>)> {
        let FrameBeams { rays, cones, shapes, lut_changed } = self.beams(st, rig, sources)?;
        if lut_changed {
            st.lut = engine.storage_init("rangesim.occupancy_grid.lut", bytemuck::cast_slice(&st.lut_values));
        }
        self.update(engine, st, &rays, &cones)?;
        Ok((shapes, rays))
    }
}

/// A grid fed directly with readings, without a run (for `rangesim bench`): the same passes
/// and placement as the sensor's frames.
pub struct Fuser<'e> {
    engine: Engine<'e>,
    grid: OccupancyGrid,
    state: State,
}

impl<'e> Fuser<'e> {
    /// A grid of `cfg` over `spec` on `engine` for sources of which `cones` says which have
    /// cones.
    pub fn new(engine: Engine<'e>, cfg: OccupancyGridConfig, spec: GridSpec, cones: &[bool]) -> Result<Fuser<'e>> {
        let state = State::new(engine, &cfg, spec, Vec::new(), cones);
        Ok(Fuser { engine, grid: OccupancyGrid::new(engine, cfg)?, state })
    }

    /// Fuses one frame of `sources` (their mounts and readings) placed by `rig`.
    pub fn fuse(&mut self, rig: &Pose, sources: &[(&Given, &Readings)]) -> Result<()> {
        self.grid.step(self.engine, &mut self.state, rig, sources).map(|_| ())
    }

    /// The first cell's log-odds: waits for the device to finish the updates.
    pub fn probe(&self) -> Result<i32> {
        Ok(self.engine.read_vec::<i32>(&self.state.cells, 1)?[0])
    }

    /// Each cell's P(occupied), row by row from (0, 0) (waits for the device).
    pub fn probabilities(&self) -> Result<Vec<f32>> {
        let cells: Vec<i32> = self.engine.read_vec(&self.state.cells, self.state.spec.cells())?;
        Ok(cells.iter().map(|&q| probability(q) as f32).collect())
    }

    /// Each cell's P(occupied) and whether a reading has reached it, row by row from (0, 0)
    /// (waits for the device).
    pub fn map(&self) -> Result<(Vec<f32>, Vec<bool>)> {
        let marks: Vec<u32> = self.engine.read_vec(&self.state.marks, self.state.spec.cells())?;
        Ok((self.probabilities()?, marks.iter().map(|&m| m & MARK_SEEN != 0).collect()))
    }

    /// The grid's cells and band.
    pub fn spec(&self) -> &GridSpec {
        &self.state.spec
    }
}

impl Sensor for OccupancyGrid {
    fn capture(&mut self, ctx: &FrameCtx) -> Result<Capture> {
        let sources = self.sources(ctx)?;
        if self.state.is_none() {
            self.state = Some(self.place(ctx, &sources)?);
        }
        let rig = self.rig_pose(ctx)?;
        let mut st = self.state.take().expect("placed above");
        let out = (|| {
            let (shapes, rays) = self.step(ctx.engine, &mut st, &rig, &sources)?;
            st.trail.push([rig.translation.x, rig.translation.y]);
            let n = st.spec.cells();
            let cells: Vec<i32> = ctx.engine.read_vec(&st.cells, n)?;
            let marks: Vec<u32> = ctx.engine.read_vec(&st.marks, n)?;
            let p: Vec<f32> = cells.iter().map(|&q| probability(q) as f32).collect();
            let seen: Vec<bool> = marks.iter().map(|&m| m & MARK_SEEN != 0).collect();
            let score = score::score(&st.spec, &st.truth, &p, &seen);
            st.scores.push((ctx.frame, score.clone()));
            let topics = if ctx.bag { vec![map_topic(&st.spec, &p, &seen)] } else { Vec::new() };
            Ok((self.products(ctx, &st, &p, &seen, (&shapes, &rays), &score), topics))
        })();
        self.state = Some(st);
        let (products, topics) = out?;
        Ok(Capture { products, topics, ..Capture::default() })
    }

    fn reset(&mut self) {
        self.state = None;
    }
}

/// The map as `nav_msgs/OccupancyGrid` on `/<name>/map` in the world frame: P(occupied) in
/// per cent, −1 where no reading ever reached.
fn map_topic(spec: &GridSpec, p: &[f32], seen: &[bool]) -> Topic {
    let cells = p.iter().zip(seen).map(|(&v, &s)| if s { (v * 100.0).round() as i8 } else { -1 }).collect();
    Topic::Map {
        topic: "map",
        frame: "world",
        resolution_m: spec.resolution_m,
        width: spec.width,
        height: spec.height,
        origin: spec.origin,
        cells,
    }
}

/// Colours of the preview.
const UNKNOWN: [u8; 3] = [196, 204, 218];
const TRAIL: [u8; 3] = [220, 30, 30];
const RAY: [u8; 3] = [40, 170, 60];
const CONE: [u8; 3] = [240, 140, 0];

impl OccupancyGrid {
    fn products(
        &self,
        ctx: &FrameCtx,
        st: &State,
        p: &[f32],
        seen: &[bool],
        drawn: (&[Shape], &[GpuGridRay]),
        score: &Score,
    ) -> Vec<Product> {
        let spec = &st.spec;
        let (w, h) = (spec.width as usize, spec.height as usize);
        let known = |k: usize| seen[k].then(|| p[k] as f64);
        let pgm = spec.pgm(known);
        let yaml = spec.yaml(&format!("{:06}_grid.pgm", ctx.frame));
        let mut data = vec![f32::NAN; w * h];
        for r in 0..h {
            for i in 0..w {
                let k = (h - 1 - r) * w + i;
                if seen[k] {
                    data[r * w + i] = p[k];
                }
            }
        }
        let row = score.csv_row(ctx.frame, ctx.time_s);
        let mut value = serde_json::to_value(score).unwrap_or_default();
        value["frame"] = serde_json::json!(ctx.frame);
        value["time_s"] = serde_json::json!(ctx.time_s);
        value["model"] = serde_json::json!(if st.model == Model::Murphy { "murphy" } else { "log_odds" });
        let mut out = vec![
            Product::Pgm { kind: "grid".into(), image: pgm },
            Product::Text { kind: "grid".into(), ext: "yaml", text: yaml },
            Product::Exr {
                kind: "probability".into(),
                image: ImageF32 { width: spec.width, height: spec.height, channels: 1, data },
            },
            Product::Json { kind: "score".into(), value },
            Product::Text { kind: "score".into(), ext: "csv", text: format!("{}\n{row}\n", Score::csv_header()) },
        ];
        if ctx.previews {
            out.push(Product::PngRgb { kind: "grid".into(), image: preview(st, p, seen, drawn) });
            out.push(Product::PngRgb { kind: "score".into(), image: score_plot(&st.scores) });
        }
        out
    }
}

/// The grid as people look at it: free white, occupied black, greys between, never-seen cells
/// blue-grey; the trajectory so far in red, this frame's rays (green) and cones (orange), and a
/// metre scale below.
fn preview(st: &State, p: &[f32], seen: &[bool], (cones, rays): (&[Shape], &[GpuGridRay])) -> ImageRgb8 {
    let spec = &st.spec;
    let (w, h) = (spec.width as f64, spec.height as f64);
    let px_per_cell = (720.0 / w.max(h)).clamp(0.25, 8.0);
    let (pw, ph) = ((w * px_per_cell).ceil().max(1.0) as u32, (h * px_per_cell).ceil().max(1.0) as u32);
    let strip = 28;
    let lo = spec.origin;
    let hi = [lo[0] + w * spec.resolution_m, lo[1] + h * spec.resolution_m];
    let mut canvas = Canvas::fit(pw.max(200), ph + strip, [255; 3], [0.0, 0.0, pw as f64, ph as f64], lo, hi);
    for y in 0..ph {
        let j = (((ph - 1 - y) as f64 + 0.5) / px_per_cell) as usize;
        for x in 0..pw {
            let i = ((x as f64 + 0.5) / px_per_cell) as usize;
            let k = j.min(spec.height as usize - 1) * spec.width as usize + i.min(spec.width as usize - 1);
            let c = if seen[k] { [(255.0 * (1.0 - p[k])).round() as u8; 3] } else { UNKNOWN };
            canvas.put(x as i64, y as i64, c);
        }
    }
    let world = |q: [i32; 2]| {
        let k = spec.resolution_m / SUB as f64;
        [spec.origin[0] + q[0] as f64 * k, spec.origin[1] + q[1] as f64 * k]
    };
    for r in rays.iter().step_by(rays.len().div_ceil(PREVIEW_RAYS).max(1)) {
        canvas.line(world(r.o), world(r.e), RAY, 1);
        if r.hit != 0 {
            canvas.disc(world(r.e), 1.5, RAY);
        }
    }
    for &Shape(o, theta, beta, reading, reach) in cones {
        let r = reading.unwrap_or(reach);
        for a in [theta - beta, theta + beta] {
            canvas.line(o, [o[0] + r * a.cos(), o[1] + r * a.sin()], CONE, 1);
        }
        canvas.arc(o, r, theta - beta, theta + beta, CONE, 1);
    }
    for pair in st.trail.windows(2) {
        canvas.line(pair[0], pair[1], TRAIL, 2);
    }
    if let Some(last) = st.trail.last() {
        canvas.disc(*last, 4.0, TRAIL);
    }
    // A scale bar of a round length near a fifth of the width.
    let metres_per_px = spec.resolution_m / px_per_cell;
    let target = pw as f64 * metres_per_px / 5.0;
    let step = 10f64.powf(target.log10().floor());
    let len = [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * step).rev().find(|l| *l <= target).unwrap_or(step);
    let bar = (len / metres_per_px).round().max(1.0) as u32;
    canvas.fill(8, ph as i64 + 10, bar, 4, [0; 3]);
    let label = if len >= 1.0 { format!("{len} m") } else { format!("{} cm", (len * 100.0).round()) };
    canvas.text(16 + bar as i64, ph as i64 + 8, &label, [0; 3], 1);
    canvas.into_image()
}

/// Accuracy, precision and recall (within one cell) against the frame, so far.
fn score_plot(scores: &[(u32, Score)]) -> ImageRgb8 {
    let (width, height) = (480u32, 240u32);
    let last = scores.last().map_or(1, |s| s.0.max(1)) as f64;
    let px = [40.0, 12.0, width as f64 - 12.0, height as f64 - 40.0];
    let mut canvas = Canvas::fit(width, height, [255; 3], px, [0.0, 0.0], [last, 1.0]);
    for v in [0.0, 0.5, 1.0] {
        canvas.line([0.0, v], [last, v], [210; 3], 1);
        let y = canvas.to_px([0.0, v])[1] as i64 - 4;
        canvas.text(4, y, &format!("{v:.1}"), [0; 3], 1);
    }
    let series: [Series; 3] = [
        ("accuracy", [30, 90, 200], |s| s.accuracy),
        ("precision (1 cell)", [40, 160, 60], |s| s.precision_within_1),
        ("recall (1 cell)", [220, 30, 30], |s| s.recall_within_1),
    ];
    let mut x = 40;
    for (name, colour, f) in series {
        for pair in scores.windows(2) {
            canvas.line([pair[0].0 as f64, f(&pair[0].1)], [pair[1].0 as f64, f(&pair[1].1)], colour, 2);
        }
        if let Some((frame, s)) = scores.last() {
            canvas.disc([*frame as f64, f(s)], 2.5, colour);
        }
        canvas.fill(x, height as i64 - 20, 10, 8, colour);
        canvas.text(x + 14, height as i64 - 20, name, [0; 3], 1);
        x += 24 + Canvas::text_width(name, 1) as i64;
    }
    canvas.text(4, height as i64 - 34, &format!("frame 0..{last}"), [90; 3], 1);
    canvas.into_image()
}
