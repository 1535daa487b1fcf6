//! The lidar's passes (WGSL or their twins) and per-frame capture: pose table, sub-rays, one cast per surface
//! layer, echo accumulation, return formation, then images and point clouds.

use glam::DVec3;

use super::config::PatternSpec;
use super::config::{LidarConfig, LidarKeys, Ranging, Returns};
use super::layout::{GpuLidarEcho, GpuLidarOut, GpuLidarParams, GpuPoseSample};
use super::pattern::Pattern;
use super::twin;
use crate::cast::When;
use crate::engine::Binding;
use crate::engine::{BindLayout, Buffer, Engine, Pass};
use crate::error::{Error, Result};
use crate::layout::{GpuHit, GpuRay};
use crate::output::plot::{Canvas, GLYPH_PX};
use crate::output::png;
use crate::product::topic::PlanarScan;
use crate::product::{CloudFormat, ImageF32, ImageRgb8, ImageU16, Point, Product, Topic};
use crate::rays::{Layout, Query};
use crate::sensor::plugin::{BeamReading, Capture, FrameCtx, Gives, Readings, Sensor, SensorConfig};
use crate::sensor::shared::truth::{self, Truth};

/// Pose samples over a scan (motion distortion is interpolated between them).
const POSE_SAMPLES: usize = 1025;

/// A lidar with its pattern, passes and buffers (allocated once per run).
pub struct Lidar {
    cfg: LidarConfig,
    pattern: Pattern,
    layout: BindLayout,
    rays_pass: Pass,
    accumulate_pass: Pass,
    returns_pass: Pass,
    params: Buffer,
    beams: Buffer,
    poses: Buffer,
    rays: Buffer,
    /// Each sub-ray's firing time after the scan start, s (moving objects are cast where
    /// they are then).
    ray_times: Buffer,
    hits: Buffer,
    state: Buffer,
    echoes: Buffer,
    outs: Buffer,
}

/// One scan's results per beam, in firing order.
#[derive(Debug, Clone)]
pub struct Scan {
    /// The pattern scanned.
    pub pattern: Pattern,
    /// One result per beam.
    pub beams: Vec<GpuLidarOut>,
    /// The returns with a finite range, labelled, in the sensor frame at their firing time.
    pub points: Vec<Point>,
}

impl Lidar {
    /// Builds the passes; fails when a scan's buffers do not fit one binding of the device.
    pub fn new(engine: Engine, cfg: LidarConfig) -> Result<Lidar> {
        let pattern = cfg.build_pattern();
        let sub = pattern.beams.len() as u64 * cfg.subrays as u64;
        let echo_bytes = sub * cfg.layers as u64 * std::mem::size_of::<GpuLidarEcho>() as u64;
        let ray_bytes = sub * std::mem::size_of::<GpuRay>() as u64;
        if ray_bytes.max(echo_bytes) > engine.max_binding_bytes() {
            return Err(Error::Limit(format!(
                "a scan of {} beams × {} sub-rays needs {} MiB in one binding; {} allows {} MiB",
                pattern.beams.len(),
                cfg.subrays,
                ray_bytes.max(echo_bytes) >> 20,
                engine.adapter(),
                engine.max_binding_bytes() >> 20
            )));
        }
        use Binding::*;
        let layout = engine
            .layout("rangesim.lidar", &[Uniform, Read, Read, ReadWrite, Read, Read, ReadWrite, ReadWrite, ReadWrite]);
        let module = engine.shader(&super::layout::SHADER);
        let pose_bytes = (POSE_SAMPLES * std::mem::size_of::<GpuPoseSample>()) as u64;
        Ok(Lidar {
            rays_pass: engine.pass("rangesim.lidar.rays", &module, "make_rays", &layout, twin::make_rays),
            accumulate_pass: engine.pass("rangesim.lidar.accumulate", &module, "accumulate", &layout, twin::accumulate),
            returns_pass: engine.pass("rangesim.lidar.returns", &module, "form_returns", &layout, twin::form_returns),
            layout,
            params: engine.uniform("rangesim.lidar.params", std::mem::size_of::<GpuLidarParams>() as u64),
            beams: engine.storage_init("rangesim.lidar.beams", bytemuck::cast_slice(&pattern.beams)),
            poses: engine.storage("rangesim.lidar.poses", pose_bytes),
            rays: engine.storage("rangesim.lidar.rays", ray_bytes),
            ray_times: {
                let n = cfg.subrays as usize;
                let times: Vec<f32> = pattern.beams.iter().flat_map(|b| std::iter::repeat_n(b.time, n)).collect();
                engine.storage_init("rangesim.lidar.ray_times", bytemuck::cast_slice(&times))
            },
            hits: engine.storage("rangesim.lidar.hits", sub * std::mem::size_of::<GpuHit>() as u64),
            state: engine.storage("rangesim.lidar.state", sub * 16),
            echoes: engine.storage("rangesim.lidar.echoes", echo_bytes),
            outs: engine
                .storage("rangesim.lidar.outs", pattern.beams.len() as u64 * std::mem::size_of::<GpuLidarOut>() as u64),
            pattern,
            cfg,
        })
    }

    fn params(&self, ctx: &FrameCtx, layer: u32, pose_dt: f32) -> GpuLidarParams {
        let c = &self.cfg;
        GpuLidarParams {
            beam_count: self.pattern.beams.len() as u32,
            subrays: c.subrays,
            layer,
            layers: c.layers,
            pose_count: POSE_SAMPLES as u32,
            ranging: (c.ranging == Ranging::Phase) as u32,
            returns: match c.returns {
                Returns::First => 0,
                Returns::Strongest => 1,
                Returns::Last => 2,
                Returns::Dual => 3,
            },
            seed: (ctx.seed ^ (ctx.seed >> 32)) as u32,
            frame: ctx.frame,
            sensor: ctx.sensor_index,
            pose_dt,
            divergence: (c.divergence_mrad * 1e-3) as f32,
            min_range: c.min_range_m as f32,
            max_range: c.max_range_m as f32,
            resolution: c.range_resolution_m as f32,
            range_noise: c.range_noise_m as f32,
            min_separation: c.min_separation_m as f32,
            threshold: c.threshold() as f32,
            extinction: c.extinction_per_m as f32,
            modulation_hz: c.modulation_hz as f32,
            modulation2_hz: c.modulation2_hz.unwrap_or(0.0) as f32,
            phase_noise: c.phase_noise_rad as f32,
            _pad: [0; 2],
        }
    }

    /// The sensor's world pose at `POSE_SAMPLES` times across the scan (rig pose at the
    /// frame time plus the offset, composed with the mount).
    fn pose_table(&self, ctx: &FrameCtx) -> (Vec<GpuPoseSample>, f32) {
        let dt = (self.pattern.duration_s / (POSE_SAMPLES - 1) as f64).max(1e-9);
        let table = (0..POSE_SAMPLES)
            .map(|i| {
                let p = ctx.trajectory.pose_at(ctx.time_s + i as f64 * dt).compose(&ctx.mount);
                let q = p.rotation;
                let t = p.translation;
                GpuPoseSample {
                    rotation: [q.x as f32, q.y as f32, q.z as f32, q.w as f32],
                    position: [t.x as f32, t.y as f32, t.z as f32, 0.0],
                }
            })
            .collect();
        (table, dt as f32)
    }

    /// How the sub-rays lie for the cast: a rotating head fires its lasers column by column,
    /// so a scan is an image one column (its beams × sub-rays) wide, and the CPU backend traces
    /// tiles of 8 neighbouring beams in 8 neighbouring columns together (far more coherent than
    /// one column's fan from the ground to the sky). Other patterns cast in firing order.
    fn cast_layout(&self) -> Layout {
        let (beams, columns) = (self.pattern.beams.len() as u32, self.pattern.columns.max(1));
        let width = beams / columns * self.cfg.subrays;
        if beams % columns == 0 && width >= 8 && width <= 4096 {
            Layout::Image { width, tile_width: 8 }
        } else {
            Layout::Linear
        }
    }

    /// Scans once: every beam's returns.
    pub fn scan(&self, ctx: &FrameCtx) -> Result<Scan> {
        let engine = ctx.engine;
        let (table, dt) = {
            let _span = crate::profile::span("lidar: firing poses");
            self.pose_table(ctx)
        };
        engine.write(&self.poses, 0, bytemuck::cast_slice(&table));
        let bind = engine.bind(
            "rangesim.lidar",
            &self.layout,
            &[
                &self.params,
                &self.beams,
                &self.poses,
                &self.rays,
                &self.hits,
                &ctx.scene.materials,
                &self.state,
                &self.echoes,
                &self.outs,
            ],
        );
        let beams = self.pattern.beams.len() as u32;
        let sub = beams * self.cfg.subrays;
        let write = |layer| engine.write(&self.params, 0, bytemuck::bytes_of(&self.params(ctx, layer, dt)));
        write(0);
        engine.dispatch(&self.rays_pass, &bind, sub)?;
        for layer in 0..self.cfg.layers {
            write(layer);
            let when = When { base_s: Some(ctx.time_s), times: Some(&self.ray_times) };
            if layer == 0 {
                engine.cast_at(ctx.caster, &self.rays, &self.hits, sub, Query::Closest, self.cast_layout(), when)?;
            } else {
                // Only the sub-rays that passed a transmissive surface continue.
                engine.cast_live_at(ctx.caster, &self.rays, &self.hits, sub, Query::Closest, when)?;
            }
            engine.dispatch(&self.accumulate_pass, &bind, sub)?;
        }
        engine.dispatch(&self.returns_pass, &bind, beams)?;
        let bytes = engine.read_back(&self.outs, 0, beams as u64 * std::mem::size_of::<GpuLidarOut>() as u64)?;
        let beams: Vec<GpuLidarOut> = bytemuck::pod_collect_to_vec(&bytes);
        let points = {
            let _span = crate::profile::span("lidar: labelled points");
            points(&self.pattern, &beams, &Truth::of(ctx))
        };
        Ok(Scan { pattern: self.pattern.clone(), beams, points })
    }
}

/// The returns of `beams` with a finite range, in the sensor frame at their firing time, with
/// the class and instance of the surface each came from and that surface point's velocity
/// relative to the sensor (at the true range of the surface, before noise and wrapping).
fn points(pattern: &Pattern, beams: &[GpuLidarOut], truth: &Truth) -> Vec<Point> {
    use rayon::prelude::*;
    let per_beam = |(b, o): (&super::layout::GpuLidarBeam, &GpuLidarOut)| {
        let (mut out, mut at) = ([None, None], None);
        for ret in (0..o.count as usize).filter(|&r| o.range[r].is_finite()) {
            let p = if ret == 0 { o.p0 } else { o.p1 };
            // The sensor's pose and twist at the beam's firing time, once per beam.
            let at = &*at.get_or_insert_with(|| truth.sensor(b.time as f64));
            let (label, instance) = truth.label(o.prim[ret]);
            let dir = twin::beam_direction(b).as_dvec3();
            let q = dir * o.surface[ret] as f64;
            let v = truth.velocity(at, q, instance);
            out[ret] = Some(Point {
                x: p[0],
                y: p[1],
                z: p[2],
                intensity: p[3],
                ring: b.ring as u16,
                time: b.time,
                ret: ret as u8,
                label,
                instance,
                velocity: v.as_vec3().to_array(),
                radial_velocity: truth::radial(v, dir) as f32,
            });
        }
        out
    };
    let per: Vec<[Option<Point>; 2]> =
        pattern.beams.par_iter().zip(beams.par_iter()).with_min_len(1024).map(per_beam).collect();
    per.into_iter().flatten().flatten().collect()
}

impl Scan {
    /// Range (or intensity, `what` = 1) image of return `ret`: rings × columns, highest ring
    /// on top; NaN where no beam fired.
    pub fn image(&self, ret: usize, intensity: bool) -> ImageF32 {
        let (w, h) = (self.pattern.columns, self.pattern.rings);
        let mut data = vec![f32::NAN; (w * h) as usize];
        for (b, o) in self.pattern.beams.iter().zip(&self.beams) {
            let row = h - 1 - b.ring;
            let p = if ret == 0 { o.p0 } else { o.p1 };
            let v = if intensity {
                if (ret as u32) < o.count {
                    p[3]
                } else {
                    0.0
                }
            } else {
                o.range[ret]
            };
            data[(row * w + b.column) as usize] = v;
        }
        ImageF32 { width: w, height: h, channels: 1, data }
    }
}

/// False-colour range preview from `min` to the frame's farthest finite range. Layout: a
/// white margin on the left naming the rings ("ring N−1 (highest)" at the top, "ring 0" at the
/// bottom, those between where a line of text fits), the range image with each ring repeated
/// so that it is no flatter than 8:1 (highest ring on top, as in the range image), and below
/// both a colour bar in metres with the no-return colours ([`png::with_colour_bar`]).
fn preview(range: &ImageF32, min: f32) -> ImageRgb8 {
    let max = range.data.iter().copied().filter(|v| v.is_finite()).fold(min, f32::max);
    let max = if max > min { max } else { min + 1.0 };
    let data = png::stretch_rows(png::depth_preview(range, min, max));
    let rings = range.height.max(1);
    let px_per_ring = data.height / rings;
    let name = |ring: u32| match ring {
        r if r + 1 == rings && rings > 1 => format!("ring {r} (highest)"),
        r => format!("ring {r}"),
    };
    let margin = Canvas::text_width(&name(rings - 1), 1) + 8;
    let mut c = Canvas::new(margin + data.width, data.height, [255; 3], [0.0; 2], 1.0);
    c.blit(&data, margin as i64, 0);
    // Rows (from the top) that get a name: every `every`-th, and the bottom one.
    let every = (GLYPH_PX + 2).div_ceil(px_per_ring.max(1));
    let bottom = rings - 1;
    let rows = (0..rings).filter(|&row| row == bottom || (row % every == 0 && bottom - row >= every));
    for row in rows {
        let y = (row * px_per_ring + px_per_ring / 2) as i64 - GLYPH_PX as i64 / 2;
        c.text(4, y.max(0), &name(bottom - row), [0; 3], 1);
    }
    png::with_colour_bar(&c.into_image(), min, max, "range, m")
}

/// 16-bit intensity preview scaled so the frame's brightest return is white.
fn intensity_png(img: &ImageF32) -> ImageU16 {
    let max = img.data.iter().copied().filter(|v| v.is_finite()).fold(0.0f32, f32::max);
    png::to_u16_scaled(img, if max > 0.0 { 65535.0 / max } else { 0.0 })
}

impl Sensor for Lidar {
    fn capture(&mut self, ctx: &FrameCtx) -> Result<Capture> {
        let mut scan = self.scan(ctx)?;
        let _span = crate::profile::span("lidar: images and previews");
        let range = scan.image(0, false);
        let intensity = scan.image(0, true);
        let points: std::sync::Arc<[Point]> = std::mem::take(&mut scan.points).into();
        let mut topics = Vec::new();
        if ctx.bag {
            topics.push(Topic::Points { topic: "points", frame: "", points: points.clone() });
            if let PatternSpec::Planar { fov_deg, step_deg } = self.cfg.pattern {
                let scan = self.laser_scan(fov_deg, step_deg, &range, &intensity);
                topics.push(Topic::Scan { topic: "scan", frame: "", scan });
            }
        }
        let preview = ctx.previews.then(|| preview(&range, self.cfg.min_range_m as f32));
        let cloud = |format| Product::Cloud { format, points: points.clone() };
        let mut out: Vec<Product> =
            preview.map(|image| Product::PngRgb { kind: "range".into(), image }).into_iter().collect();
        out.extend([
            Product::Png16 { kind: "intensity".into(), image: intensity_png(&intensity) },
            Product::Exr { kind: "range".into(), image: range },
            Product::Exr { kind: "intensity".into(), image: intensity },
            cloud(CloudFormat::Ply),
            cloud(CloudFormat::Pcd),
            cloud(CloudFormat::Kitti),
        ]);
        if ctx.ground_truth {
            out.push(cloud(CloudFormat::SemanticKitti));
        }
        if self.cfg.returns == Returns::Dual && self.cfg.ranging == Ranging::Pulsed {
            out.push(Product::Exr { kind: "range2".into(), image: scan.image(1, false) });
            out.push(Product::Exr { kind: "intensity2".into(), image: scan.image(1, true) });
        }
        // Each beam's first return along its direction from the sensor's origin.
        let beams = scan.pattern.beams.iter().zip(&scan.beams).map(|(b, o)| {
            let (az, el) = (b.azimuth as f64, b.elevation as f64);
            let range = o.range[0] as f64;
            BeamReading {
                origin: DVec3::ZERO,
                axis: DVec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()),
                range_m: if range.is_finite() && o.count > 0 { range } else { f64::INFINITY },
            }
        });
        let readings = ctx.give.then(|| Readings {
            half_angle_rad: 0.0,
            max_range_m: self.cfg.max_range_m,
            resolution_m: 0.0,
            beams: beams.collect(),
        });
        Ok(Capture { products: out, topics, readings, estimate: None })
    }
}

impl Lidar {
    /// A planar scanner's first returns as a `LaserScan`: beams counter-clockwise from −fov/2.
    /// REP 117 has no "no return" value of its own: it reads +inf, nothing within range.
    fn laser_scan(&self, fov_deg: f64, step_deg: f64, range: &ImageF32, intensity: &ImageF32) -> PlanarScan {
        PlanarScan {
            angle_min_rad: (-fov_deg / 2.0).to_radians(),
            angle_step_rad: step_deg.to_radians(),
            time_step_s: step_deg / 360.0 / self.cfg.rate_hz,
            scan_time_s: 1.0 / self.cfg.rate_hz,
            min_range_m: self.cfg.min_range_m,
            max_range_m: self.cfg.max_range_m,
            ranges: range.data.iter().map(|&r| if r.is_nan() { f32::INFINITY } else { r }).collect(),
            intensities: intensity.data.clone(),
        }
    }
}

impl std::fmt::Debug for Lidar {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Lidar").field("cfg", &self.cfg).finish_non_exhaustive()
    }
}

impl SensorConfig for LidarConfig {
    fn kind(&self) -> &'static str {
        "lidar"
    }

    fn gives(&self) -> Gives {
        Gives::Rays
    }

    fn keys(&self) -> serde_json::Map<String, serde_json::Value> {
        let (pattern, fov_deg, step_deg, elevations_deg, firing_offsets_s) = match &self.pattern {
            PatternSpec::Planar { fov_deg, step_deg } => ("planar".into(), Some(*fov_deg), Some(*step_deg), None, None),
            PatternSpec::Rotating { elevations_deg, offsets_s, step_deg } => {
                ("rotating".into(), None, Some(*step_deg), Some(elevations_deg.clone()), Some(offsets_s.clone()))
            }
            // The file's absolute path: it reads back from any scene folder.
            PatternSpec::Custom { path, .. } => {
                let path = std::path::absolute(path).unwrap_or_else(|_| path.clone());
                (path.to_string_lossy().into_owned(), None, None, None, None)
            }
        };
        LidarKeys {
            preset: self.preset.clone(),
            pattern: Some(pattern),
            fov_deg,
            step_deg,
            rate_hz: Some(self.rate_hz),
            elevations_deg,
            firing_offsets_s,
            min_range_m: Some(self.min_range_m),
            max_range_m: Some(self.max_range_m),
            range_resolution_m: Some(self.range_resolution_m),
            range_noise_m: Some(self.range_noise_m),
            ranging: Some(self.ranging),
            returns: Some(self.returns),
            min_separation_m: Some(self.min_separation_m),
            modulation_hz: Some(self.modulation_hz),
            modulation2_hz: self.modulation2_hz,
            phase_noise_rad: Some(self.phase_noise_rad),
            divergence_mrad: Some(self.divergence_mrad),
            subrays: Some(self.subrays),
            layers: Some(self.layers),
            detection_threshold: Some(self.threshold()),
            extinction_per_m: Some(self.extinction_per_m),
        }
        .to_json()
    }

    fn derived(&self) -> serde_json::Value {
        let p = self.build_pattern();
        serde_json::json!({
            "beams": p.beams.len(), "rings": p.rings, "columns": p.columns,
            "ring_elevations_deg": p.ring_elevations_deg, "scan_duration_s": p.duration_s,
            "ambiguity_range_m": (self.ranging == Ranging::Phase).then(|| crate::sensor::shared::physics::SPEED_OF_LIGHT / (2.0 * self.modulation_hz)),
            "frame": "sensor body (x forward, y left, z up) at each point's firing time",
        })
    }

    fn outputs(&self) -> Vec<String> {
        let mut v: Vec<String> =
            ["range.exr", "range.png", "intensity.exr", "intensity.png", ".ply", ".pcd", ".bin", ".label"]
                .iter()
                .map(|s| s.to_string())
                .collect();
        if self.returns == Returns::Dual && self.ranging == Ranging::Pulsed {
            v.push("range2.exr".into());
            v.push("intensity2.exr".into());
        }
        v
    }

    fn files(&self) -> Vec<std::path::PathBuf> {
        match &self.pattern {
            PatternSpec::Custom { path, .. } => vec![path.clone()],
            _ => Vec::new(),
        }
    }

    fn build(&self, engine: Engine) -> Result<Box<dyn Sensor>> {
        Ok(Box::new(Lidar::new(engine, self.clone())?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The preview names the rings top = highest: 16 rings of 1800 columns repeat 14 times
    /// (1800 / (8·16) = 14), so the band of row 0 (ring 15) holds "ring 15 (highest)" in the
    /// margin and the band of row 15 "ring 0"; the data sit 1:1 right of the margin, the
    /// highest ring's ranges in the top band, and a colour bar strip is below.
    #[test]
    fn preview_names_rings_top_highest() {
        let (w, h) = (1800u32, 16u32);
        let data = (0..w * h).map(|i| 1.0 + (i / w) as f32).collect();
        let range = ImageF32 { width: w, height: h, channels: 1, data };
        let p = preview(&range, 0.5);
        let margin = Canvas::text_width("ring 15 (highest)", 1) + 8;
        assert_eq!(p.width, margin + w);
        assert!(p.height > 16 * 14 + 30, "{}", p.height);
        let px = |x: u32, y: u32| {
            let i = 3 * (y * p.width + x) as usize;
            [p.data[i], p.data[i + 1], p.data[i + 2]]
        };
        let colours = png::depth_preview(&range, 0.5, 16.0);
        assert_eq!(px(margin, 0), colours.data[..3], "row 0 of the range image on top");
        assert_eq!(px(margin + 5, 14 * 15 + 3), colours.data[3 * (15 * w as usize)..][..3]);
        let band = |row: u32, label: &str| {
            let mut want = Canvas::new(margin, 14, [255; 3], [0.0; 2], 1.0);
            want.text(4, 3, label, [0; 3], 1);
            let want = want.into_image();
            (0..14).all(|y| (0..margin).all(|x| px(x, row * 14 + y) == want.data[3 * (y * margin + x) as usize..][..3]))
        };
        assert!(band(0, "ring 15 (highest)"), "top band names the highest ring");
        assert!(band(15, "ring 0"), "bottom band names ring 0");
        assert!(band(5, "ring 10"));
        assert!(!band(0, "ring 0"));
    }
}
