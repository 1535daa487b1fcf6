//! The sonar's passes (WGSL or their twins) and per-frame ping: transducers placed on the rig, rays over each
//! beam, bounces, back-scatter to every receiver with visibility, echo envelopes, readings,
//! and the files (readings, envelopes, polar plot).

use glam::{DVec3, Vec3A};

use super::config::{Beam, Firing, SonarConfig, SonarKeys};
use super::layout::{GpuSonarParams, GpuTransducer};
use super::twin;
use crate::engine::Binding;
use crate::engine::{BindLayout, Buffer, Engine, Pass};
use crate::error::{Error, Result};
use crate::layout::{GpuHit, GpuRay};
use crate::output::plot::{self, Canvas, Entry, Mark, GLYPH_PX};
use crate::output::png;
use crate::pose::Pose;
use crate::product::table::{Column, Table};
use crate::product::topic::{Radiation, RangeSpec};
use crate::product::{ImageF32, Product, Topic};
use crate::rays::{Layout, Query};
use crate::sensor::plugin::{BeamReading, Capture, FrameCtx, Gives, Readings, Sensor, SensorConfig};

/// Envelope units per threshold (`ENVELOPE_SCALE` in `src/sensor/sonar/sonar.wgsl`).
const ENVELOPE_SCALE: f64 = 1024.0;
const RAY: u64 = std::mem::size_of::<GpuRay>() as u64;
const HIT: u64 = std::mem::size_of::<GpuHit>() as u64;

/// A sonar (one transducer or a ring) with its passes and buffers.
pub struct Sonar {
    cfg: SonarConfig,
    layout: BindLayout,
    rays_pass: Pass,
    count_pass: Pass,
    scan_pass: Pass,
    totals_pass: Pass,
    scatter_pass: Pass,
    bin_pass: Pass,
    reflect_pass: Pass,
    params: Buffer,
    transducers: Buffer,
    rays: Buffer,
    hits: Buffer,
    paths: Buffer,
    shadows: Buffer,
    contribs: Buffer,
    shadow_hits: Buffer,
    envelope: Buffer,
    scan: Buffer,
    echoes: Buffer,
    chunk: u32,
    bins: u32,
    energy_norm: f32,
    history: Vec<[f64; 2]>,
}

/// Blocks of the compaction's prefix sum over `paths` (`scan_blocks_of` in the shader).
fn scan_blocks(paths: u64) -> u64 {
    paths.div_ceil(twin::SCAN_BLOCK as u64)
}

/// 1 / Σ D² over one emitter's equal-solid-angle rays (cell centres): each ray's share of the
/// radiated energy is D²·energy_norm.
fn energy_norm(c: &SonarConfig) -> f32 {
    let norm: f64 = (0..c.rays)
        .map(|k| {
            let cos_t = 1.0 - (k as f64 + 0.5) / c.rays as f64 * (1.0 - c.max_angle().cos());
            c.directivity(cos_t.clamp(-1.0, 1.0).acos()).powi(2)
        })
        .sum();
    (1.0 / norm.max(1e-30)) as f32
}

/// One ping's results.
#[derive(Debug, Clone)]
pub struct Ping {
    /// Transducer poses in the world (x = acoustic axis).
    pub poses: Vec<Pose>,
    /// Raw reading per transducer, m (+inf: no echo).
    pub readings: Vec<f64>,
    /// Reading after the three-reading average (equal to `readings` without `average3`).
    pub filtered: Vec<f64>,
    /// True distance along each axis to the nearest surface, m (+inf: none).
    pub axis_distance: Vec<f64>,
    /// Separate echoes above threshold after the dead zone, per transducer.
    pub echo_count: Vec<u32>,
    /// The class and instance of the surface each raw reading came from (the strongest echo
    /// of its bin); (0, 0) without a reading.
    pub labels: Vec<(u16, u16)>,
    /// Echo energy per transducer and bin (in threshold units), transducers × bins.
    pub envelope: Vec<f32>,
    /// Bins per transducer.
    pub bins: u32,
}

impl Sonar {
    /// Builds the passes and buffers; visibility rays are processed in receiver chunks that fit
    /// one binding (even if every echo of the chunk were live).
    pub fn new(engine: Engine, cfg: SonarConfig) -> Result<Sonar> {
        let n = cfg.count();
        let paths = n as u64 * cfg.rays as u64;
        let max = engine.max_binding_bytes();
        // At most 32 receivers a chunk: the live echoes of a path are one u32 of bits.
        let chunk = ((max / (paths * RAY.max(HIT))) as u32).min(n).min(32);
        if chunk == 0 {
            return Err(Error::Limit(format!(
                "{paths} sonar rays per ping do not fit one binding of {}",
                engine.adapter()
            )));
        }
        let bins = (cfg.max_range_m / cfg.resolution_m).ceil() as u32;
        use Binding::*;
        let layout = engine.layout(
            "rangesim.sonar",
            &[
                Uniform, Read, ReadWrite, Read, Read, ReadWrite, ReadWrite, ReadWrite, Read, ReadWrite, ReadWrite,
                ReadWrite, Read,
            ],
        );
        let module = engine.shader(&super::layout::SHADER);
        let shadow_n = paths * chunk as u64;
        Ok(Sonar {
            rays_pass: engine.pass("rangesim.sonar.rays", &module, "make_rays", &layout, twin::make_rays),
            count_pass: engine.pass("rangesim.sonar.count", &module, "count_echoes", &layout, twin::count_echoes),
            scan_pass: engine.pass("rangesim.sonar.scan", &module, "scan_blocks", &layout, twin::scan_blocks),
            totals_pass: engine.pass("rangesim.sonar.totals", &module, "scan_totals", &layout, twin::scan_totals),
            scatter_pass: engine.pass("rangesim.sonar.scatter", &module, "scatter", &layout, twin::scatter),
            bin_pass: engine.pass("rangesim.sonar.bin", &module, "bin_echoes", &layout, twin::bin_echoes),
            reflect_pass: engine.pass("rangesim.sonar.reflect", &module, "reflect_paths", &layout, twin::reflect_paths),
            layout,
            params: engine.uniform("rangesim.sonar.params", std::mem::size_of::<GpuSonarParams>() as u64),
            transducers: engine
                .storage("rangesim.sonar.transducers", n as u64 * std::mem::size_of::<GpuTransducer>() as u64),
            rays: engine.storage("rangesim.sonar.rays", paths * RAY),
            hits: engine.storage("rangesim.sonar.hits", paths * HIT),
            paths: engine.storage("rangesim.sonar.paths", paths * 16),
            shadows: engine.storage("rangesim.sonar.shadows", shadow_n * RAY),
            contribs: engine.storage("rangesim.sonar.contribs", shadow_n * 16),
            shadow_hits: engine.storage("rangesim.sonar.shadow_hits", shadow_n * HIT),
            envelope: engine.storage("rangesim.sonar.envelope", 2 * n as u64 * bins as u64 * 4),
            scan: engine.storage("rangesim.sonar.scan", (2 * paths + scan_blocks(paths) + 1) * 4),
            echoes: engine.storage("rangesim.sonar.echoes", shadow_n * 16),
            chunk,
            bins,
            energy_norm: energy_norm(&cfg),
            history: vec![[f64::INFINITY; 2]; n as usize],
            cfg,
        })
    }

    /// Transducer poses in the sensor frame.
    pub fn local_poses(&self) -> Vec<Pose> {
        self.cfg.local_poses()
    }

    fn firing_time(&self, i: usize) -> f64 {
        match self.cfg.firing {
            Firing::Simultaneous => 0.0,
            Firing::Groups => (i as u32 % self.cfg.groups) as f64 * self.cfg.group_delay_s,
        }
    }

    fn params(&self, ctx: &FrameCtx, bounce: u32, rx_first: u32, rx_count: u32) -> GpuSonarParams {
        let c = &self.cfg;
        GpuSonarParams {
            transducers: c.count(),
            rays: c.rays,
            rx_first,
            rx_count,
            bins: self.bins,
            beam: (c.beam == Beam::Lobe) as u32,
            seed: (ctx.seed ^ (ctx.seed >> 32)) as u32,
            frame: ctx.frame,
            sensor: ctx.sensor_index,
            ka: c.ka() as f32,
            half_angle: c.half_angle_deg.to_radians() as f32,
            max_angle: c.max_angle() as f32,
            speed: c.speed() as f32,
            bin_m: c.resolution_m as f32,
            max_range: c.max_range_m as f32,
            threshold: c.threshold() as f32,
            absorption_db_per_m: c.absorption_db_per_m as f32,
            bounce,
            energy_norm: self.energy_norm,
            cos_max_angle: c.max_angle().cos() as f32,
        }
    }

    /// Pings once from the sensor's world pose.
    pub fn ping(&mut self, ctx: &FrameCtx) -> Result<Ping> {
        let engine = ctx.engine;
        let poses: Vec<Pose> = self.local_poses().iter().map(|p| ctx.pose.compose(p)).collect();
        let table: Vec<GpuTransducer> = poses
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let v = |d: DVec3| {
                    let w = p.rotation * d;
                    [w.x as f32, w.y as f32, w.z as f32, 0.0]
                };
                let t = p.translation;
                let position = [t.x as f32, t.y as f32, t.z as f32, self.firing_time(i) as f32];
                GpuTransducer { position, axis: v(DVec3::X), side: v(DVec3::Y) }
            })
            .collect();
        engine.write(&self.transducers, 0, bytemuck::cast_slice(&table));
        let zeros = vec![0u8; 2 * self.cfg.count() as usize * self.bins as usize * 4];
        engine.write(&self.envelope, 0, &zeros);
        let bind = engine.bind(
            "rangesim.sonar",
            &self.layout,
            &[
                &self.params,
                &self.transducers,
                &self.rays,
                &self.hits,
                &ctx.scene.materials,
                &self.paths,
                &self.shadows,
                &self.contribs,
                &self.shadow_hits,
                &self.envelope,
                &self.scan,
                &self.echoes,
                &ctx.scene.prim_label_id,
            ],
        );
        let n = self.cfg.count();
        let paths = n * self.cfg.rays;
        let blocks = scan_blocks(paths as u64) as u32;
        let write =
            |b, first, count| engine.write(&self.params, 0, bytemuck::bytes_of(&self.params(ctx, b, first, count)));
        write(0, 0, self.chunk);
        engine.dispatch(&self.rays_pass, &bind, paths)?;
        for bounce in 0..self.cfg.max_bounces {
            // The first casts leave the transducers as cones; later ones leave scattered
            // reflections.
            let layout = if bounce == 0 { Layout::Linear } else { Layout::Scattered };
            engine.cast(ctx.caster, &self.rays, &self.hits, paths, Query::Closest, layout)?;
            let mut first = 0;
            while first < n {
                let count = self.chunk.min(n - first);
                write(bounce, first, count);
                // Count the live echoes, compact them, and cast and bin only those.
                engine.dispatch(&self.count_pass, &bind, paths)?;
                engine.dispatch(&self.scan_pass, &bind, blocks)?;
                engine.dispatch(&self.totals_pass, &bind, 1)?;
                let total = engine.read_back_with(
                    &self.scan,
                    (paths + blocks) as u64 * 4,
                    4,
                    bytemuck::pod_read_unaligned::<u32>,
                )?;
                if total > 0 {
                    engine.dispatch(&self.scatter_pass, &bind, paths)?;
                    // From scattered echo points toward the receivers.
                    engine.cast(ctx.caster, &self.shadows, &self.shadow_hits, total, Query::Any, Layout::Scattered)?;
                    engine.dispatch(&self.bin_pass, &bind, total)?;
                }
                first += count;
            }
            engine.dispatch(&self.reflect_pass, &bind, paths)?;
        }
        let bytes = engine.read_back(&self.envelope, 0, 2 * n as u64 * self.bins as u64 * 4)?;
        let words: Vec<u32> = bytemuck::pod_collect_to_vec(&bytes);
        let (units, keys) = words.split_at(words.len() / 2);
        let axis_distance = self.axis_distances(ctx, &poses)?;
        Ok(self.readings(poses, units, keys, &ctx.scene.labels_by_id, axis_distance))
    }

    /// Nearest surface along each acoustic axis (reference for the plot and the JSON).
    fn axis_distances(&self, ctx: &FrameCtx, poses: &[Pose]) -> Result<Vec<f64>> {
        let rays: Vec<GpuRay> = poses
            .iter()
            .map(|p| {
                let o = p.translation.as_vec3();
                let d = (p.rotation * DVec3::X).as_vec3();
                GpuRay::new(o.into(), d.into(), 0.0, f32::INFINITY)
            })
            .collect();
        let hits = ctx.caster.cast_host(ctx.engine.gpu(), &rays, Query::Closest, Layout::Linear)?;
        Ok(hits.iter().map(|h| h.t as f64).collect())
    }

    /// Threshold detection on the envelopes, then the three-reading average; each reading's
    /// surface is its bin's strongest echo's (`keys`: per bin the strongest echo's key, whose
    /// low 24 bits index `labels_by_id`).
    fn readings(
        &mut self,
        poses: Vec<Pose>,
        units: &[u32],
        keys: &[u32],
        labels_by_id: &[u32],
        axis_distance: Vec<f64>,
    ) -> Ping {
        let bins = self.bins as usize;
        let res = self.cfg.resolution_m;
        let dead = (self.cfg.dead_zone_m / res).ceil() as usize;
        let on = ENVELOPE_SCALE as u32;
        let mut readings = Vec::new();
        let mut echo_count = Vec::new();
        let mut labels = Vec::new();
        for (env, keys) in units.chunks(bins).zip(keys.chunks(bins)) {
            let first = (dead..bins).find(|&b| env[b] >= on);
            readings.push(first.map_or(f64::INFINITY, |b| b as f64 * res));
            let label = first.and_then(|b| labels_by_id.get((keys[b] & 0xFF_FFFF) as usize));
            labels.push(crate::scene::class::unpack(label.copied().unwrap_or(0)));
            let edges = (dead..bins).filter(|&b| env[b] >= on && (b == dead || env[b - 1] < on)).count();
            echo_count.push(edges as u32);
        }
        let filtered = readings
            .iter()
            .zip(self.history.iter_mut())
            .map(|(&r, h)| {
                let all = [r, h[0], h[1]];
                *h = [r, h[0]];
                if !self.cfg.average3 {
                    return r;
                }
                let finite: Vec<f64> = all.iter().copied().filter(|v| v.is_finite()).collect();
                if finite.is_empty() {
                    f64::INFINITY
                } else {
                    finite.iter().sum::<f64>() / finite.len() as f64
                }
            })
            .collect();
        Ping {
            poses,
            readings,
            filtered,
            axis_distance,
            echo_count,
            labels,
            envelope: units.iter().map(|&u| (u as f64 / ENVELOPE_SCALE) as f32).collect(),
            bins: self.bins,
        }
    }
}

impl Ping {
    fn json(&self, cfg: &SonarConfig, sensor_pose: &Pose) -> serde_json::Value {
        let num = |v: f64| if v.is_finite() { serde_json::json!(v) } else { serde_json::Value::Null };
        let items: Vec<_> = (0..self.readings.len())
            .map(|i| {
                let local = sensor_pose.rotation.inverse() * (self.poses[i].rotation * DVec3::X);
                serde_json::json!({
                    "index": i,
                    "angle_deg": local.y.atan2(local.x).to_degrees(),
                    "reading_m": num(self.readings[i]),
                    "filtered_m": num(self.filtered[i]),
                    "axis_distance_m": num(self.axis_distance[i]),
                    "echo_count": self.echo_count[i],
                    "class": self.labels[i].0,
                    "instance": self.labels[i].1,
                })
            })
            .collect();
        serde_json::json!({ "max_range_m": cfg.max_range_m, "no_echo": "null reading (max range, +inf in range.exr)", "transducers": items })
    }

    /// `ranges.csv`: one row per transducer, `inf` for no echo (or nothing on the axis).
    fn table(&self, sensor_pose: &Pose) -> Table {
        let angle = |p: &Pose| {
            let local = sensor_pose.rotation.inverse() * (p.rotation * DVec3::X);
            local.y.atan2(local.x).to_degrees()
        };
        Table::csv(vec![
            Column::int("index", 0..self.readings.len() as i64),
            Column::fixed("angle_deg", 3, self.poses.iter().map(angle)),
            Column::fixed("reading_m", 4, self.readings.iter().copied()),
            Column::fixed("filtered_m", 4, self.filtered.iter().copied()),
            Column::fixed("axis_distance_m", 4, self.axis_distance.iter().copied()),
            Column::int("echo_count", self.echo_count.iter().map(|&c| c as i64)),
            Column::int("class", self.labels.iter().map(|l| l.0 as i64)),
            Column::int("instance", self.labels.iter().map(|l| l.1 as i64)),
        ])
    }
}

/// Cross-section of the scene with the horizontal plane z = `z`: segments (x0, y0, x1, y1).
fn floor_plan(triangles: impl IntoIterator<Item = [glam::Vec3; 3]>, z: f32) -> Vec<[f64; 4]> {
    let mut segs = Vec::new();
    for t in triangles {
        let v = t.map(Vec3A::from);
        let mut pts: Vec<Vec3A> = Vec::with_capacity(2);
        for k in 0..3 {
            let (a, b) = (v[k], v[(k + 1) % 3]);
            if (a.z - z) * (b.z - z) < 0.0 {
                let s = (z - a.z) / (b.z - a.z);
                pts.push(a + (b - a) * s);
            }
        }
        if pts.len() == 2 {
            segs.push([pts[0].x as f64, pts[0].y as f64, pts[1].x as f64, pts[1].y as f64]);
        }
    }
    segs
}

/// The world box (low and high corners) a polar plot shows: the scene cut within the sonar's
/// reach of `centre` (segments wholly beyond it are left out, the others clipped to it) and the
/// transducers, grown on every side by 5 % of the larger side and at least 0.3 m.
fn polar_view(plan: &[[f64; 4]], transducers: &[[f64; 2]], centre: [f64; 2], reach: f64) -> ([f64; 2], [f64; 2]) {
    let (rlo, rhi) = ([centre[0] - reach, centre[1] - reach], [centre[0] + reach, centre[1] + reach]);
    let within = |s: &&[f64; 4]| {
        s[0].max(s[2]) >= rlo[0] && s[0].min(s[2]) <= rhi[0] && s[1].max(s[3]) >= rlo[1] && s[1].min(s[3]) <= rhi[1]
    };
    let ends = plan.iter().filter(within).flat_map(|s| [[s[0], s[1]], [s[2], s[3]]]);
    let clipped = ends.map(|p| [p[0].clamp(rlo[0], rhi[0]), p[1].clamp(rlo[1], rhi[1])]);
    let (mut lo, mut hi) = (centre, centre);
    for p in clipped.chain(transducers.iter().copied()) {
        lo = [lo[0].min(p[0]), lo[1].min(p[1])];
        hi = [hi[0].max(p[0]), hi[1].max(p[1])];
    }
    let margin = (0.05 * (hi[0] - lo[0]).max(hi[1] - lo[1])).max(0.3);
    ([lo[0] - margin, lo[1] - margin], [hi[0] + margin, hi[1] + margin])
}

/// Largest map of a polar plot, px: the view is scaled to fit, one scale for x and y.
const POLAR_MAP_PX: [f64; 2] = [800.0, 600.0];

/// Colours of the polar plot: scene cut, beam edges, readings (matching, short, long, no
/// echo), true axis distance, transducers.
const CUT: [u8; 3] = [90, 90, 90];
const CONE: [u8; 3] = [190, 210, 240];
const MATCH: [u8; 3] = [0, 160, 0];
const SHORT: [u8; 3] = [240, 140, 0];
const LONG: [u8; 3] = [220, 0, 0];
const NO_ECHO: [u8; 3] = [160, 160, 160];
const TRUTH: [u8; 3] = [0, 0, 0];
const TRANSDUCER: [u8; 3] = [0, 0, 200];

/// The polar plot, a top view of the scene cut at the ring's height ([`polar_view`], up to
/// 800 × 600 px at one scale): every beam's edges out to its reading, the true axis distance
/// (black dot) and the reading as an arc, green when it matches, orange when shorter
/// (foreshortening, crosstalk), red when longer (specular error), grey at the view's edge (or
/// at max range, if nearer) when there was no echo; transducer indices around the ring. Below
/// the map, on white: a metre scale bar and the legend.
fn polar_plot(
    ping: &Ping,
    cfg: &SonarConfig,
    triangles: impl IntoIterator<Item = [glam::Vec3; 3]>,
    centre: DVec3,
) -> crate::product::ImageRgb8 {
    let plan = floor_plan(triangles, centre.z as f32);
    let origins: Vec<[f64; 2]> = ping.poses.iter().map(|p| [p.translation.x, p.translation.y]).collect();
    let (lo, hi) = polar_view(&plan, &origins, [centre.x, centre.y], cfg.max_range_m);
    let m_per_px = ((hi[0] - lo[0]) / POLAR_MAP_PX[0]).max((hi[1] - lo[1]) / POLAR_MAP_PX[1]);
    let map = [((hi[0] - lo[0]) / m_per_px).round(), ((hi[1] - lo[1]) / m_per_px).round()];
    let width = (map[0] as u32).max(400);
    let scale = if width >= 560 { 2 } else { 1 };
    let glyph = GLYPH_PX * scale;
    let cut = format!("scene at z = {:.2} m", centre.z);
    let legend: [Entry; 8] = [
        (Some(Mark::Line(MATCH)), "reading = true distance"),
        (Some(Mark::Line(SHORT)), "shorter (crosstalk, foreshortening)"),
        (Some(Mark::Line(LONG)), "longer (specular miss)"),
        (Some(Mark::Line(NO_ECHO)), "no echo"),
        (Some(Mark::Dot(TRUTH)), "true axis distance"),
        (Some(Mark::Line(CONE)), "beam edges"),
        (Some(Mark::Line(CUT)), &cut),
        (Some(Mark::Dot(TRANSDUCER)), "transducer (index)"),
    ];
    let (places, legend_rows) = plot::legend_layout(&legend, glyph, width - glyph, scale);
    let legend_top = map[1] as u32 + 3 * glyph;
    let mut c = Canvas::fit(width, legend_top + legend_rows + glyph / 2, [255; 3], [0.0, 0.0, map[0], map[1]], lo, hi);
    for s in &plan {
        c.line([s[0], s[1]], [s[2], s[3]], CUT, 1);
    }
    let half = cfg.main_lobe_rad() / 2.0;
    let mut angles = Vec::with_capacity(ping.poses.len());
    for (i, &o) in origins.iter().enumerate() {
        let axis = ping.poses[i].rotation * DVec3::X;
        let a = axis.y.atan2(axis.x);
        angles.push(a);
        let ray = |ang: f64, r: f64| [o[0] + r * ang.cos(), o[1] + r * ang.sin()];
        // Where the axis leaves the view, a little inside.
        let exit = [0, 1]
            .map(|k| {
                let d = if k == 0 { a.cos() } else { a.sin() };
                if d.abs() < 1e-9 {
                    f64::INFINITY
                } else {
                    ((if d > 0.0 { hi[k] } else { lo[k] }) - o[k]) / d
                }
            })
            .into_iter()
            .fold(f64::INFINITY, f64::min);
        let (reading, truth) = (ping.filtered[i], ping.axis_distance[i]);
        let tol = 2.0 * cfg.resolution_m + 0.02 * truth.min(cfg.max_range_m);
        let (r, colour) = if !reading.is_finite() {
            ((exit - 6.0 * m_per_px).min(cfg.max_range_m), NO_ECHO)
        } else if (reading - truth).abs() <= tol {
            (reading, MATCH)
        } else if reading < truth {
            (reading, SHORT)
        } else {
            (reading, LONG)
        };
        c.line(o, ray(a - half, r), CONE, 1);
        c.line(o, ray(a + half, r), CONE, 1);
        c.arc(o, r, a - half, a + half, colour, 3);
        if truth.is_finite() && truth < cfg.max_range_m {
            c.disc(ray(a, truth), 3.0, TRUTH);
        }
    }
    for &o in &origins {
        c.disc(o, 2.5, TRANSDUCER);
    }
    transducer_indices(&mut c, [centre.x, centre.y], &origins, &angles, m_per_px);
    scale_bar(&mut c, hi[0] - lo[0], m_per_px, [glyph as i64, map[1] as i64 + glyph as i64], scale);
    c.legend(&legend, &places, legend_top as i64, scale);
    c.into_image()
}

/// Each transducer's index on a white patch just outside the ring, along its axis, far enough
/// out that neighbouring indices do not touch.
fn transducer_indices(c: &mut Canvas, centre: [f64; 2], origins: &[[f64; 2]], angles: &[f64], m_per_px: f64) {
    let ring_px = origins.iter().map(|o| (o[0] - centre[0]).hypot(o[1] - centre[1])).fold(0.0, f64::max) / m_per_px;
    let label_px = Canvas::text_width(&(origins.len().max(1) - 1).to_string(), 1) as f64 + 6.0;
    let r_px = (ring_px + 12.0).max(origins.len() as f64 * label_px / std::f64::consts::TAU);
    for (i, a) in angles.iter().enumerate() {
        let at = c.to_px([centre[0] + r_px * m_per_px * a.cos(), centre[1] + r_px * m_per_px * a.sin()]);
        let label = i.to_string();
        let w = Canvas::text_width(&label, 1) as i64;
        let (x, y) = (at[0].round() as i64 - w / 2, at[1].round() as i64 - GLYPH_PX as i64 / 2);
        c.fill(x - 1, y - 1, w as u32 + 2, GLYPH_PX + 2, [255; 3]);
        c.text(x, y, &label, TRANSDUCER, 1);
    }
}

/// A scale bar of a round length (1, 2 or 5 × 10ⁿ m, at most a fifth of `span_m`) with its
/// length written after it, its top-left at pixel `at`.
fn scale_bar(c: &mut Canvas, span_m: f64, m_per_px: f64, at: [i64; 2], scale: u32) {
    let (_, step) = plot::ticks(0.0, span_m / 5.0, 2);
    let len = (step / m_per_px).round() as u32;
    let glyph = GLYPH_PX * scale;
    let mid = at[1] + glyph as i64 / 2;
    c.fill(at[0], mid - scale as i64, len, 2 * scale, [0; 3]);
    c.fill(at[0], at[1], 2 * scale, glyph, [0; 3]);
    c.fill(at[0] + len as i64 - 2 * scale as i64, at[1], 2 * scale, glyph, [0; 3]);
    c.text(at[0] + (len + glyph / 2) as i64, at[1], &format!("{} m", plot::tick_label(step, step)), [0; 3], scale);
}

impl Sensor for Sonar {
    fn reset(&mut self) {
        self.history.iter_mut().for_each(|h| *h = [f64::INFINITY; 2]);
    }

    fn capture(&mut self, ctx: &FrameCtx) -> Result<Capture> {
        let ping = self.ping(ctx)?;
        let mut topics = Vec::new();
        if ctx.bag {
            // One reading per transducer, stamped when it fired, in its own frame (x = axis).
            let spec = RangeSpec {
                radiation: Radiation::Ultrasound,
                field_of_view_rad: self.cfg.main_lobe_rad(),
                min_range_m: self.cfg.dead_zone_m,
                max_range_m: self.cfg.max_range_m,
            };
            let stamps = (0..ping.filtered.len()).map(|i| ctx.time_s + self.firing_time(i));
            topics.push(Topic::Ranges {
                topic: "range",
                spec,
                readings: stamps.zip(ping.filtered.iter().copied()).collect(),
            });
        }
        let n = ping.readings.len() as u32;
        let range =
            ImageF32 { width: n, height: 1, channels: 1, data: ping.filtered.iter().map(|&v| v as f32).collect() };
        // Echo image: one row per transducer, time (range) along x.
        let echo = ImageF32 { width: ping.bins, height: n, channels: 1, data: ping.envelope.clone() };
        let previews = ctx.previews.then(|| {
            let peak = echo.data.iter().copied().fold(0.0f32, f32::max).max(1.0);
            // Log energy, strongest red, weakest blue, silence black.
            let weakness = echo.data.iter().map(|v| 1.0 - (1.0 + v).ln() / (1.0 + peak).ln()).collect();
            let mut preview = png::depth_preview(&ImageF32 { data: weakness, ..echo.clone() }, 0.0, 1.0);
            for (px, v) in preview.data.chunks_mut(3).zip(&echo.data) {
                if *v <= 0.0 {
                    px.copy_from_slice(&[0, 0, 0]);
                }
            }
            let centre = ctx.pose.transform_point(DVec3::new(0.0, 0.0, self.cfg.transducers.height_m()));
            [
                Product::PngRgb { kind: "echo".into(), image: png::stretch_rows(preview) },
                Product::PngRgb {
                    kind: "polar".into(),
                    image: polar_plot(&ping, &self.cfg, ctx.caster.triangles(), centre),
                },
            ]
        });
        let mut products = vec![
            Product::Json { kind: "ranges".into(), value: ping.json(&self.cfg, &ctx.pose) },
            Product::Table { kind: "ranges".into(), table: ping.table(&ctx.pose) },
            Product::Exr { kind: "range".into(), image: range },
            Product::Exr { kind: "echo".into(), image: echo },
        ];
        products.extend(previews.into_iter().flatten());
        // The readings a grid fuses: each transducer's (averaged) reading along its axis.
        let beams =
            self.cfg.transducers.local_poses().into_iter().zip(&ping.filtered).map(|(t, &range_m)| BeamReading {
                origin: t.translation,
                axis: t.rotation * DVec3::X,
                range_m,
            });
        let readings = ctx.give.then(|| Readings {
            half_angle_rad: self.cfg.main_lobe_rad() / 2.0,
            max_range_m: self.cfg.max_range_m,
            resolution_m: self.cfg.resolution_m,
            beams: beams.collect(),
        });
        Ok(Capture { products, topics, readings, estimate: None })
    }
}

impl SensorConfig for SonarConfig {
    fn kind(&self) -> &'static str {
        "sonar"
    }

    fn gives(&self) -> Gives {
        Gives::Cones
    }

    fn keys(&self) -> serde_json::Map<String, serde_json::Value> {
        let groups = self.firing == Firing::Groups;
        SonarKeys {
            preset: Some(self.preset.clone()),
            frequency_hz: Some(self.frequency_hz),
            beam: Some(self.beam),
            radius_m: Some(self.radius_m),
            half_angle_deg: Some(self.half_angle_deg),
            temperature_c: Some(self.temperature_c),
            blanking_s: None,
            dead_zone_m: Some(self.dead_zone_m),
            max_range_m: Some(self.max_range_m),
            resolution_m: Some(self.resolution_m),
            rays: Some(self.rays),
            max_bounces: Some(self.max_bounces),
            threshold: Some(self.threshold()),
            absorption_db_per_m: Some(self.absorption_db_per_m),
            average3: Some(self.average3),
            firing: Some(self.firing),
            groups: groups.then_some(self.groups),
            group_delay_s: groups.then_some(self.group_delay_s),
            transducers: self.transducers.keys(),
        }
        .to_json()
    }

    fn derived(&self) -> serde_json::Value {
        serde_json::json!({
            "ka": self.ka(), "max_angle_deg": self.max_angle().to_degrees(), "speed_of_sound_m_s": self.speed(),
            "transducers": self.count(),
        })
    }

    fn outputs(&self) -> Vec<String> {
        ["ranges.json", "ranges.csv", "range.exr", "echo.exr", "echo.png", "polar.png"]
            .iter()
            .map(|s| s.to_string())
            .collect()
    }

    fn history_frames(&self) -> u32 {
        if self.average3 {
            2
        } else {
            0
        }
    }

    fn frames(&self, name: &str) -> Vec<(String, crate::pose::Pose)> {
        self.transducers.frames(name)
    }

    fn build(&self, engine: Engine) -> Result<Box<dyn Sensor>> {
        Ok(Box::new(Sonar::new(engine, self.clone())?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DQuat;

    /// The four walls of a 6 × 4 m room (x 0..6, y 0..4) from z = 0 to 2.7 m, two triangles each.
    fn room() -> Vec<[glam::Vec3; 3]> {
        let corners = [[0.0, 0.0], [6.0, 0.0], [6.0, 4.0], [0.0, 4.0]];
        let p = |c: [f32; 2], z: f32| glam::Vec3::new(c[0], c[1], z);
        (0..4)
            .flat_map(|k| {
                let (a, b) = (corners[k], corners[(k + 1) % 4]);
                [[p(a, 0.0), p(b, 0.0), p(b, 2.7)], [p(a, 0.0), p(b, 2.7), p(a, 2.7)]]
            })
            .collect()
    }

    /// A ring of `n` transducers 0.2 m around `centre`: even ones read their true 1 m, odd ones
    /// got no echo.
    fn ring_ping(centre: DVec3, n: usize) -> Ping {
        let poses = (0..n)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / n as f64;
                Pose {
                    translation: centre + 0.2 * DVec3::new(a.cos(), a.sin(), 0.0),
                    rotation: DQuat::from_rotation_z(a),
                }
            })
            .collect();
        let readings: Vec<f64> = (0..n).map(|i| if i % 2 == 0 { 1.0 } else { f64::INFINITY }).collect();
        Ping {
            poses,
            filtered: readings.clone(),
            axis_distance: readings.clone(),
            readings,
            echo_count: vec![1; n],
            labels: vec![(0, 0); n],
            envelope: Vec::new(),
            bins: 0,
        }
    }

    /// A 6 × 4 m room with the ring at (0.8, 0.8): the view is the room and a 0.3 m margin
    /// (5 % of 6 m), 6.6 × 4.6 m, not the 21.4 m square of the sonar's 10.7 m reach; drawn
    /// 800 px wide at 6.6 m / 800 px, the east wall x = 6 lands at column 6.3 / 6.6 · 800 ≈ 763.6
    /// and the row of y = 2 at 2.3 / 6.6 · 800 ≈ 278.8. A sonar reaching 2 m sees only the part
    /// of the room within 2 m of the ring: x, y in −0.3..3.1.
    #[test]
    fn polar_view_fits_the_scene_cut() {
        let centre = DVec3::new(0.8, 0.8, 0.5);
        let plan = floor_plan(room(), 0.5);
        assert_eq!(plan.len(), 8, "each wall triangle is cut once");
        let ping = ring_ping(centre, 16);
        let origins: Vec<[f64; 2]> = ping.poses.iter().map(|p| [p.translation.x, p.translation.y]).collect();
        let near = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).abs() < 1e-6 && (a[1] - b[1]).abs() < 1e-6;
        let (lo, hi) = polar_view(&plan, &origins, [0.8, 0.8], 10.7);
        assert!(near(lo, [-0.3, -0.3]) && near(hi, [6.3, 4.3]), "{lo:?} {hi:?}");
        let (lo, hi) = polar_view(&plan, &origins, [0.8, 0.8], 2.0);
        assert!(near(lo, [-0.3, -0.3]) && near(hi, [3.1, 3.1]), "{lo:?} {hi:?}");

        let img = polar_plot(&ping, &SonarConfig::polaroid6500(), room(), centre);
        assert_eq!(img.width, 800);
        assert!(img.height > 558 && img.height < 800, "map 558 px and a legend: {}", img.height);
        let px = |x: u32, y: u32| {
            let i = 3 * (y * img.width + x) as usize;
            [img.data[i], img.data[i + 1], img.data[i + 2]]
        };
        assert!((762..=765).any(|x| px(x, 279) == CUT), "east wall at column 764");
        assert_eq!(px(700, 279), [255; 3], "between the readings and the east wall");
        // Transducer 0 points east and read 1 m: its arc crosses the axis at x = 2.0 (under
        // the black dot of the true distance), and passes 6 px above it in the same column.
        let arc = ((2.0 + 0.3) / 6.6 * 800.0) as u32;
        let row = ((4.3 - 0.8) / 6.6 * 800.0) as u32 - 6;
        assert!((arc - 2..=arc + 2).any(|x| px(x, row) == MATCH), "matching arc of transducer 0");
    }
}
