//! Stereo camera pair, passive or active (`kind = "stereo"`): two rectified cameras a baseline
//! apart along image right, each casting its own rays (continuing through glass), with an
//! optional IR dot projector between them (the structured-light projector). Each camera's
//! image is matched against the other's by the shared block matcher
//! ([`crate::sensor::shared::block_match`]: normalised cross-correlation along the row, parabolic
//! sub-pixel fit), and a left-right consistency check keeps the matches both agree on.
//! Passes in `src/sensor/stereo/stereo.wgsl` (`rangesim.stereo.*`, twins in `sensor::stereo::twin`).
//!
//! | key | unit | default | allowed | meaning |
//! |---|---|---|---|---|
//! | `preset` | – | `generic` | `generic`, `realsense_d435` | the device whose values the other keys default to |
//! | `width` | px | 1280 (generic), 848 (realsense_d435) | 16 to 4096 | image width; a size other than the preset's scales its intrinsics |
//! | `height` | px | 720 (generic), 480 (realsense_d435) | 16 to 4096 | image height |
//! | `baseline_m` | m | 0.12 (generic), 0.05 (realsense_d435) | > 0 and ≤ 10 | left to right camera, the right one along image right (optical +x) |
//! | `min_depth_m` | m | 0.5 (generic), 0.2 (realsense_d435) | 0.01 to 10000 | nearer depths read −inf |
//! | `max_depth_m` | m | 20 (generic), 10 (realsense_d435) | 0.01 to 10000 | farther depths read +inf; > `min_depth_m` |
//! | `texture_min` | – | 0.004 (generic, realsense_d435) | 0 to 1000 | least standard deviation of the left window (image units); weaker texture is invalid |
//! | `lr_max_px` | px | 1 (generic, realsense_d435) | 0 to 1000 | largest disagreement of the left-to-right and right-to-left disparities |
//! | `ambient` | – | 0.5 (generic), 0.1 (realsense_d435) | 0 to 1000 | image value of a white Lambertian surface in the ambient light |
//! | `read_noise` | – | 0.002 (generic, realsense_d435) | 0 to 10 | read-noise σ (image units) |
//! | `shot_k` | – | 0.0002 (generic, realsense_d435) | 0 to 10 | shot noise: σ² = `shot_k`·value |
//! | `projector` | – | false (generic), true (realsense_d435) | `true`, `false` | the dot projector on (active stereo) or off |
//! | `projector_offset_m` | m | 0.06 (generic), 0.025 (realsense_d435) | -10 to 10 | the projector's place from the left camera along image right |
//! | `dot_density` | – | 0.1 (generic), 0.15 (realsense_d435) | 0.0001 to 1 | dots per projector pixel |
//! | `dot_size_px` | px | 1.5 (generic, realsense_d435) | 0.3 to 10 | dot full width at half maximum, projector px |
//! | `gain` | – | 1 (generic), 2 (realsense_d435) | 0 to 1000000 | image value of a white wall facing the projector at 1 m under a full dot |
//! | `layers` | – | 3 (generic, realsense_d435) | 1 to 3 | surfaces per camera and projector path, glass included (a slab pane is two); 1: stops at the first |
//! | `fx` | px | the preset's, scaled with `width` | 0.001 to 1000000 | horizontal focal length, `fy` too unless given (not with `hfov_deg`) |
//! | `hfov_deg` | ° | the preset's | > 0 and < 180 | horizontal field of view: sets `fx` and `fy` from `width` (not with `fx`) |
//! | `fy` | px | `fx` | 0.001 to 1000000 | vertical focal length |
//! | `cx` | px | width / 2 | -100000 to 100000 | principal point, x (pixel centres at +0.5) |
//! | `cy` | px | height / 2 | -100000 to 100000 | principal point, y |
//! | `window` | px | 9 (kinect_v1, generic), 7 (realsense_d435) | 3 to 31 | matching window side; odd |
//! | `subpixel` | – | 8 (kinect_v1), 16 (generic, realsense_d435) | 1 to 64 | disparity steps per pixel the sub-pixel fit is quantised to (8: 1/8 px) |
//! | `disparity_min_px` | px | that of `max_depth_m`, rounded down, − 2 (stereo: at least 0) | -2147483648 to 2147483647 | smallest disparity searched (signed); < `disparity_max_px` (stereo: ≥ 0) |
//! | `disparity_max_px` | px | that of `min_depth_m`, rounded up, + 2 | -2147483648 to 2147483647 | largest disparity searched; at most 255 above `disparity_min_px` (stereo: + `window` < `width`) |
//! | `ncc_min` | – | 0.7 (kinect_v1), 0.6 (generic, realsense_d435) | -1 to 1 | least normalised cross-correlation of a valid match |
//! | `ncc_margin` | – | 0.05 (kinect_v1), 0.02 (generic, realsense_d435) | 0 to 2 | least lead of the best correlation over the best at least 2 px away |
//!
//! The presets' intrinsics: `generic` 70° horizontal field of view (fx = fy = 914.2 px),
//! `realsense_d435` 87° (446.8 px), the principal point at the image centre; another `width`
//! or `height` scales them (the field of view kept).
//!
//! Physics, per pixel of each camera: the ray's first opaque surface p (passing up to
//! `layers` − 1 transmissive ones, each multiplying the light by its transmission T) has albedo
//! ρ(p) (the material's reflectivity times its base-colour or procedural texture,
//! [`crate::scene::Material`]). In ambient light a Lambertian surface's radiance does not depend
//! on the view or the distance, so the image value is `ambient`·ρ·T_camera; the projector adds
//! `gain`·pattern·ρ·cos θ_p/d_p²·T_camera·T_projector where the projector sees p (T² through
//! one pane: out and back). The pane's own reflection is left out. Shot noise
//! (σ² = `shot_k`·value) and read noise are added, and the value saturates at 1 (16-bit full
//! scale). Plain materials have no texture, so a passive pair cannot match a plain wall: give
//! it `[material."X"] texture = "noise"`, or switch the projector on.
//!
//! Matching: the left image's pixel x matches the right image's x − d for d in the search range,
//! and the right's x matches the left's x + d; a pixel is valid when its correlation is at least
//! `ncc_min`, leads the runner-up by `ncc_margin`, its window's standard deviation is at least
//! `texture_min`, the best disparity is inside the range, and the right image's match at x − d
//! points back within `lr_max_px`. The disparity is refined by a parabola through the three
//! correlations about the best and quantised to 1/`subpixel` px; depth z = f·b/d, so a
//! disparity error σ_d gives σ_z = z²/(f·b)·σ_d.
//!
//! Noise draws are keyed on (seed, frame, sensor index, camera·pixels + pixel). Files per
//! frame: `left.png`, `right.png` (16-bit, 0..1 → 0..65535), `disparity.exr` (px, NaN where
//! nothing matched; a match outside the reported range keeps its disparity), `depth.exr` (z of
//! the left camera, m, REP 118: NaN invalid, +inf beyond and −inf nearer than the reported
//! range), `depth_mm.png` (16-bit millimetres, 0 invalid), `depth.png` (false-colour preview
//! with a colour bar) and `valid.png` (65535 valid, 0 invalid). With a bag:
//! `/<name>/left/image_raw` and `/<name>/right/image_raw` (mono16), their `camera_info` (the
//! right's projection carries Tx = −fx·b), `/<name>/depth/image_raw` (16UC1 mm) with its
//! `camera_info`, and `/<name>/points` (the valid pixels in the left optical frame).

pub mod layout;
pub mod twin;

mod config;

use crate::sensor::shared::block_match::BlockMatchKeys;
use crate::sensor::shared::pinhole::{depth_readings, PinholeKeys};
pub use config::{StereoConfig, StereoKeys};

use glam::DVec3;

use crate::engine::Binding;
use crate::engine::{BindLayout, Buffer, Engine, Pass};
use crate::error::Result;
use crate::output::png;
use crate::pose::Pose;
use crate::product::topic::{optical, Pixels};
use crate::product::{ImageF32, ImageU16, Product, Topic};
use crate::sensor::plugin::{Capture, FrameCtx, Gives, Sensor, SensorConfig};
use crate::sensor::shared::block_match::{BlockMatcher, MatchFrame};
use crate::sensor::shared::projector::{dot_pattern, ProjectorCasts};
use crate::sensor::stereo::layout::GpuStereoParams;

const OUTPUTS: [&str; 7] =
    ["left.png", "right.png", "disparity.exr", "depth.exr", "depth_mm.png", "depth.png", "valid.png"];

impl SensorConfig for StereoConfig {
    fn kind(&self) -> &'static str {
        "stereo"
    }

    fn gives(&self) -> Gives {
        Gives::Rays
    }

    fn keys(&self) -> serde_json::Map<String, serde_json::Value> {
        let disparity = [self.disparity_min_px, self.disparity_max_px];
        StereoKeys {
            preset: Some(self.preset.clone()),
            width: Some(self.intrinsics.width),
            height: Some(self.intrinsics.height),
            baseline_m: Some(self.baseline_m),
            min_depth_m: Some(self.min_depth_m),
            max_depth_m: Some(self.max_depth_m),
            texture_min: Some(self.texture_min),
            lr_max_px: Some(self.lr_max_px),
            ambient: Some(self.ambient),
            read_noise: Some(self.read_noise),
            shot_k: Some(self.shot_k),
            projector: Some(self.projector),
            projector_offset_m: Some(self.projector_offset_m),
            dot_density: Some(self.dot_density),
            dot_size_px: Some(self.dot_size_px),
            gain: Some(self.gain),
            layers: Some(self.layers),
            pinhole: PinholeKeys::of(&self.intrinsics),
            block_match: BlockMatchKeys::of(self.window, self.subpixel, disparity, [self.ncc_min, self.ncc_margin]),
        }
        .to_json()
    }

    fn derived(&self) -> serde_json::Value {
        serde_json::json!({
            "right_camera": "along optical +x (image right)",
            "depth_step_at_1m_m": 1.0 / (self.fb() * self.subpixel as f64),
            "frame": "left camera, optical (z forward, x right, y down)",
        })
    }

    fn outputs(&self) -> Vec<String> {
        OUTPUTS.iter().chain(&crate::sensor::camera::TRUTH_OUTPUTS).map(|s| s.to_string()).collect()
    }

    fn frames(&self, name: &str) -> Vec<(String, Pose)> {
        let right = Pose { translation: DVec3::new(0.0, -self.baseline_m, 0.0), ..optical() };
        vec![(format!("{name}_left_optical"), optical()), (format!("{name}_right_optical"), right)]
    }

    fn build(&self, engine: Engine) -> Result<Box<dyn Sensor>> {
        Ok(Box::new(Stereo::new(engine, self.clone())?))
    }
}

/// A stereo pair with its passes and buffers (allocated once per run).
pub struct Stereo {
    truth: crate::sensor::camera::TruthView,
    cfg: StereoConfig,
    layout: BindLayout,
    passes: [Pass; 3],
    params: Buffer,
    /// The left and the right camera's casts.
    casts: [ProjectorCasts; 2],
    pattern: Buffer,
    images: [Buffer; 2],
    /// Left against right, right against left.
    matchers: [BlockMatcher; 2],
    result: Buffer,
    pattern_seed: Option<u64>,
}

/// One frame of the pair.
#[derive(Debug, Clone)]
pub struct StereoFrame {
    /// The left image, 0..1.
    pub left: Vec<f32>,
    /// The right image, 0..1.
    pub right: Vec<f32>,
    /// Left depth, m (REP 118).
    pub depth: Vec<f32>,
    /// Left disparity, px (NaN where nothing matched).
    pub disparity: Vec<f32>,
    /// Best correlation per left pixel.
    pub score: Vec<f32>,
    /// Valid left pixels.
    pub valid: Vec<bool>,
}

impl Stereo {
    /// Builds the passes and buffers.
    pub fn new(engine: Engine, cfg: StereoConfig) -> Result<Stereo> {
        let n = cfg.intrinsics.width as u64 * cfg.intrinsics.height as u64;
        use Binding::*;
        let layout = engine.layout(
            "rangesim.stereo",
            &[Uniform, ReadWrite, Read, Read, Read, Read, ReadWrite, Read, Read, ReadWrite, Read, Read, Read],
        );
        let module = engine.shader(&layout::SHADER);
        let p = |label: &'static str, entry: &str, cpu| engine.pass(label, &module, entry, &layout, cpu);
        let casts = |side: &str| {
            ProjectorCasts::new(
                engine,
                &format!("rangesim.stereo.{side}"),
                cfg.intrinsics.width,
                cfg.intrinsics.height,
                cfg.layers,
            )
        };
        Ok(Stereo {
            truth: crate::sensor::camera::TruthView::new(engine, cfg.intrinsics),
            passes: [
                p("rangesim.stereo.rays", "make_rays", twin::make_rays),
                p("rangesim.stereo.image", "shade", twin::shade),
                p("rangesim.stereo.lr_check", "lr_check", twin::lr_check),
            ],
            layout,
            params: engine.uniform("rangesim.stereo.params", std::mem::size_of::<GpuStereoParams>() as u64),
            casts: [casts("left")?, casts("right")?],
            pattern: engine.storage("rangesim.stereo.pattern", n * 4),
            images: [engine.storage("rangesim.stereo.left", n * 4), engine.storage("rangesim.stereo.right", n * 4)],
            matchers: [
                BlockMatcher::new(engine, cfg.block_match(false))?,
                BlockMatcher::new(engine, cfg.block_match(true))?,
            ],
            result: engine.storage("rangesim.stereo.result", n * 16),
            pattern_seed: None,
            cfg,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &StereoConfig {
        &self.cfg
    }

    fn params(&self, ctx: &FrameCtx, camera: u32) -> GpuStereoParams {
        let c = &self.cfg;
        let [axis_x, axis_y, axis_z] = ctx.pose.optical_axes();
        let along = |x: f64| {
            let p = ctx.pose.transform_point(DVec3::new(0.0, -x, 0.0));
            [p.x as f32, p.y as f32, p.z as f32, 0.0]
        };
        GpuStereoParams {
            axis_x,
            axis_y,
            axis_z,
            origin: along(camera as f64 * c.baseline_m),
            projector: along(c.projector_offset_m),
            intrinsics: c.intrinsics.gpu(),
            width: c.intrinsics.width,
            height: c.intrinsics.height,
            camera,
            projector_on: c.projector as u32,
            seed: (ctx.seed ^ (ctx.seed >> 32)) as u32,
            frame: ctx.frame,
            sensor: ctx.sensor_index,
            _pad0: 0,
            ambient: c.ambient as f32,
            gain: c.gain as f32,
            read_noise: c.read_noise as f32,
            shot_k: c.shot_k as f32,
            lr_max: c.lr_max_px as f32,
            _pad: [0.0; 3],
        }
    }

    /// Matches at most `rows` image rows per chunk, e.g. to exercise chunking on small images.
    pub fn set_chunk_rows(&mut self, rows: u32) {
        self.matchers.iter_mut().for_each(|m| m.set_chunk_rows(rows));
    }

    /// Renders both images, matches them both ways and checks them against each other.
    pub fn render(&mut self, ctx: &FrameCtx) -> Result<StereoFrame> {
        let engine = ctx.engine;
        let c = &self.cfg;
        let n = c.intrinsics.width * c.intrinsics.height;
        if c.projector && self.pattern_seed != Some(ctx.seed) {
            let seed = (ctx.seed ^ (ctx.seed >> 32)) as u32;
            let pattern = dot_pattern(
                c.intrinsics.width,
                c.intrinsics.height,
                c.dot_density,
                c.dot_size_px,
                seed,
                ctx.sensor_index,
            );
            engine.write(&self.pattern, 0, bytemuck::cast_slice(&pattern));
            self.pattern_seed = Some(ctx.seed);
        }
        let [rays, shade, lr_check] = &self.passes;
        let projector = c.projector.then(|| {
            let p = ctx.pose.transform_point(DVec3::new(0.0, -c.projector_offset_m, 0.0));
            glam::Vec3::new(p.x as f32, p.y as f32, p.z as f32)
        });
        let groups: Vec<_> = (0..2)
            .map(|k| {
                self.casts[k].bind(
                    ctx,
                    "rangesim.stereo",
                    &self.layout,
                    &self.params,
                    &[
                        &self.pattern,
                        &self.images[k],
                        self.matchers[0].output(),
                        self.matchers[1].output(),
                        &self.result,
                        &ctx.scene.textures,
                        &ctx.scene.texels,
                        &ctx.scene.prim_uv,
                    ],
                )
            })
            .collect();
        for (k, bind) in groups.iter().enumerate() {
            engine.write(&self.params, 0, bytemuck::bytes_of(&self.params(ctx, k as u32)));
            self.casts[k].run(ctx, bind, rays, projector)?;
            engine.dispatch(shade, bind, n)?;
        }
        let [left_right, right_left] = &self.matchers;
        left_right.set_reference(engine, &self.images[1])?;
        left_right.run(engine, &self.images[0])?;
        right_left.set_reference(engine, &self.images[0])?;
        right_left.run(engine, &self.images[1])?;
        // The check reads only what both cameras' parameters share (size, lr_max).
        engine.dispatch(lr_check, &groups[0], n)?;
        let left: Vec<f32> = engine.read_vec(&self.images[0], n as usize)?;
        let right: Vec<f32> = engine.read_vec(&self.images[1], n as usize)?;
        let px: Vec<[f32; 4]> = engine.read_vec(&self.result, n as usize)?;
        let MatchFrame { depth, disparity, score, valid } = MatchFrame::from_pixels(&px);
        Ok(StereoFrame { left, right, depth, disparity, score, valid })
    }
}

impl Sensor for Stereo {
    fn capture(&mut self, ctx: &FrameCtx) -> Result<Capture> {
        let f = self.render(ctx)?;
        let (width, height) = (self.cfg.intrinsics.width, self.cfg.intrinsics.height);
        let img = |data| ImageF32 { width, height, channels: 1, data };
        let depth = img(f.depth);
        let depth_mm = png::to_u16_scaled(&depth, 1000.0);
        let (near, far) = (self.cfg.min_depth_m as f32, self.cfg.max_depth_m as f32);
        // Finite depths are at least `near` (nearer ones are −inf).
        let far = png::finite_max(&depth.data, near).min(far).max(near + 0.1);
        let preview = ctx.previews.then(|| png::depth_preview_with_bar(&depth, near, far, "depth, m"));
        let left = png::to_u16_scaled(&img(f.left), 65535.0);
        let right = png::to_u16_scaled(&img(f.right), 65535.0);
        let valid = ImageU16 { width, height, data: f.valid.iter().map(|&v| if v { 65535 } else { 0 }).collect() };
        let mut topics = Vec::new();
        if ctx.bag {
            let (k, l, r) = (self.cfg.intrinsics, "_left_optical", "_right_optical");
            let image = |topic, frame, image: &ImageU16, encoding| Topic::Image {
                topic,
                frame,
                pixels: Pixels::U16(image.clone(), encoding),
            };
            let info = |topic, frame, tx_px_m| Topic::CameraInfo { topic, frame, intrinsics: k, tx_px_m };
            topics = vec![
                image("left/image_raw", l, &left, "mono16"),
                info("left/camera_info", l, 0.0),
                image("right/image_raw", r, &right, "mono16"),
                info("right/camera_info", r, -self.cfg.intrinsics.fx * self.cfg.baseline_m),
                image("depth/image_raw", l, &depth_mm, "16UC1"),
                info("depth/camera_info", l, 0.0),
                Topic::DepthCloud { topic: "points", frame: l, depth: depth.clone(), intrinsics: k },
            ];
        }
        let readings = ctx.give.then(|| depth_readings(&depth, &self.cfg.intrinsics, self.cfg.max_depth_m));
        let mut products = vec![
            Product::Png16 { kind: "left".into(), image: left },
            Product::Png16 { kind: "right".into(), image: right },
            Product::Exr { kind: "disparity".into(), image: img(f.disparity) },
            Product::Png16 { kind: "depth_mm".into(), image: depth_mm },
            Product::Png16 { kind: "valid".into(), image: valid },
            Product::Exr { kind: "depth".into(), image: depth },
        ];
        products.extend(preview.map(|image| Product::PngRgb { kind: "depth".into(), image }));
        products.extend(self.truth.capture(ctx)?);
        Ok(Capture { products, topics, readings, estimate: None })
    }
}

/// The scene file's `kind = "stereo"`.
pub const KIND: crate::sensor::plugin::Kind = crate::sensor::plugin::Kind {
    name: "stereo",
    parse: |table, ctx| Ok(Box::new(StereoConfig::parse(table, ctx)?)),
    keys: &StereoKeys::TABLE,
    shaders: &[
        &layout::SHADER,
        &crate::sensor::shared::projector::layout::SHADER,
        &crate::sensor::shared::block_match::layout::SHADER,
    ],
};
