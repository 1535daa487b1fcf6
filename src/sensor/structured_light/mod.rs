//! Structured-light depth camera (Kinect v1 style): a pseudo-random dot projector beside an
//! IR camera. Per pixel the camera ray is cast, then a visibility ray toward the projector:
//! points the projector cannot see stay dark (the shadow band beside every object). Both paths
//! continue through transmissive surfaces (near-infrared passes clear glass) for up to `layers`
//! surfaces ([`ProjectorCasts`]): a wall behind a pane is seen and matched, its IR signal
//! attenuated by T² (T the pane's `transmission`, once each way). The pane's own weak diffuse
//! reflection of the pattern is not added. The IR signal is gain × pattern × albedo × cos/d²,
//! the albedo ρ·tex being the material's reflectivity times its texture (mean 1, as the
//! camera's). Depth comes from block matching the IR image against the reference image (the pattern on a plane at a
//! known distance) along the horizontal epipolar line, refined to sub-pixel and quantised to
//! 1/8 px, so the depth step grows as z²/(f·b)/8 (2.9 mm at 1 m, 11.5 mm at 2 m for the Kinect).
//! All per-pixel passes run in WGSL (`src/sensor/structured_light/structured_light.wgsl`,
//! `rangesim.structured_light.*`); the casts go through the shared stage, the matching through
//! [`BlockMatcher`].
//!
//! | key | unit | default | allowed | meaning |
//! |---|---|---|---|---|
//! | `preset` | – | `kinect_v1` | `kinect_v1` | the device whose values the other keys default to |
//! | `width` | px | 640 (kinect_v1) | 16 to 4096 | image width; a size other than the preset's scales its intrinsics |
//! | `height` | px | 480 (kinect_v1) | 16 to 4096 | image height |
//! | `baseline_m` | m | 0.075 (kinect_v1) | > 0 and ≤ 1 | camera to projector, the projector along image right (optical +x) |
//! | `reference_distance_m` | m | 2 (kinect_v1) | 0.01 to 1000 | distance of the plane whose pattern image the IR image is matched against |
//! | `min_depth_m` | m | 0.7 (kinect_v1) | 0.01 to 1000 | nearer depths read −inf |
//! | `max_depth_m` | m | 6 (kinect_v1) | 0.01 to 1000 | farther depths read +inf; > `min_depth_m` |
//! | `dot_density` | – | 0.1 (kinect_v1) | 0.0001 to 1 | dots per projector pixel |
//! | `dot_size_px` | px | 1.2 (kinect_v1) | 0.3 to 10 | dot full width at half maximum |
//! | `gain` | – | 2 (kinect_v1) | 0 to 1000000 | IR of a white wall at 1 m under a full dot |
//! | `ambient` | – | 0.02 (kinect_v1) | 0 to 1000 | ambient IR |
//! | `read_noise` | – | 0.005 (kinect_v1) | 0 to 10 | read-noise σ |
//! | `shot_k` | – | 0.001 (kinect_v1) | 0 to 10 | shot noise: σ² = `shot_k`·signal |
//! | `layers` | – | 3 (kinect_v1) | 1 to 3 | surfaces per path, glass included (a slab pane is two); 1: stops at the first |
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
//! The `kinect_v1` intrinsics: fx = fy = 580 px (57° × 43°), the principal point at the image
//! centre; another `width` or `height` scales them.
//!
//! Files per frame: `ir.png` (16-bit, IR 0..1), `depth.exr` (metres, REP 118: NaN no match,
//! +inf beyond, −inf nearer than the reported range), `depth_mm.png` (16-bit millimetres,
//! 0 = invalid, as the device reports) and `valid.png` (65535 valid, 0 invalid).

pub mod layout;
pub mod twin;

use crate::engine::Binding;
use crate::engine::{BindLayout, Buffer, Engine, Pass};
use crate::error::Result;
use crate::keys::table::{above, int, key_table, num, Allowed};
use crate::keys::Ctx;
use crate::output::png;
use crate::product::topic::{depth_camera, optical};
use crate::product::Intrinsics;
use crate::product::{ImageF32, ImageU16, Product};
use crate::sensor::plugin::{Capture, FrameCtx, Gives, Sensor, SensorConfig};
use crate::sensor::shared::block_match::{check_search, BlockMatchConfig, BlockMatchKeys, BlockMatcher};
use crate::sensor::shared::pinhole::{depth_readings, PinholeKeys};
use crate::sensor::shared::projector::{dot_pattern, ProjectorCasts, MAX_LAYERS};
use crate::sensor::structured_light::layout::GpuSlParams;

key_table! {
    /// The structured-light camera's keys (`kind = "structured_light"`).
    pub struct StructuredLightKeys("structured_light") {
        preset: String, "–", "`kinect_v1`", Allowed::Choice(&["kinect_v1"]),
            "the device whose values the other keys default to";
        width: u32, "px", "640 (kinect_v1)", int(16, 4096),
            "image width; a size other than the preset's scales its intrinsics";
        height: u32, "px", "480 (kinect_v1)", int(16, 4096), "image height";
        baseline_m: f64, "m", "0.075 (kinect_v1)", above(0.0, 1.0),
            "camera to projector, the projector along image right (optical +x)";
        reference_distance_m: f64, "m", "2 (kinect_v1)", num(0.01, 1e3),
            "distance of the plane whose pattern image the IR image is matched against";
        min_depth_m: f64, "m", "0.7 (kinect_v1)", num(0.01, 1e3), "nearer depths read −inf";
        max_depth_m: f64, "m", "6 (kinect_v1)", num(0.01, 1e3), "farther depths read +inf; > `min_depth_m`";
        dot_density: f64, "–", "0.1 (kinect_v1)", num(1e-4, 1.0), "dots per projector pixel";
        dot_size_px: f64, "px", "1.2 (kinect_v1)", num(0.3, 10.0), "dot full width at half maximum";
        gain: f64, "–", "2 (kinect_v1)", num(0.0, 1e6), "IR of a white wall at 1 m under a full dot";
        ambient: f64, "–", "0.02 (kinect_v1)", num(0.0, 1e3), "ambient IR";
        read_noise: f64, "–", "0.005 (kinect_v1)", num(0.0, 10.0), "read-noise σ";
        shot_k: f64, "–", "0.001 (kinect_v1)", num(0.0, 10.0), "shot noise: σ² = `shot_k`·signal";
        layers: u32, "–", "3 (kinect_v1)", int(1, MAX_LAYERS as i64),
            "surfaces per path, glass included (a slab pane is two); 1: stops at the first";
        ..pinhole: PinholeKeys;
        ..block_match: BlockMatchKeys;
    }
}

/// Validated structured-light parameters (see the module doc).
#[derive(Debug, Clone, PartialEq)]
#[allow(missing_docs)]
pub struct StructuredLightConfig {
    /// The IR camera's pinhole model (no distortion).
    pub intrinsics: Intrinsics,
    pub baseline_m: f64,
    pub reference_distance_m: f64,
    pub min_depth_m: f64,
    pub max_depth_m: f64,
    pub window: u32,
    pub subpixel: u32,
    pub disparity_min_px: i32,
    pub disparity_max_px: i32,
    pub dot_density: f64,
    pub dot_size_px: f64,
    pub gain: f64,
    pub ambient: f64,
    pub read_noise: f64,
    pub shot_k: f64,
    pub ncc_min: f64,
    pub ncc_margin: f64,
    pub layers: u32,
}

impl StructuredLightConfig {
    /// Kinect v1: 640 × 480, f ≈ 580 px (57° × 43°), 7.5 cm baseline, 0.7–6 m reported.
    pub fn kinect_v1() -> StructuredLightConfig {
        let mut c = StructuredLightConfig {
            intrinsics: Intrinsics::centred(640, 480, 580.0),
            baseline_m: 0.075,
            reference_distance_m: 2.0,
            min_depth_m: 0.7,
            max_depth_m: 6.0,
            window: 9,
            subpixel: 8,
            disparity_min_px: 0,
            disparity_max_px: 0,
            dot_density: 0.1,
            dot_size_px: 1.2,
            gain: 2.0,
            ambient: 0.02,
            read_noise: 0.005,
            shot_k: 0.001,
            ncc_min: 0.7,
            ncc_margin: 0.05,
            layers: 3,
        };
        c.set_disparity_range();
        c
    }

    /// The same device at a reduced resolution (intrinsics scaled), e.g. for tests.
    pub fn scaled(&self, width: u32, height: u32) -> StructuredLightConfig {
        let mut c = StructuredLightConfig { intrinsics: self.intrinsics.scaled(width, height), ..self.clone() };
        c.set_disparity_range();
        c
    }

    /// f·b, px·m.
    pub fn fb(&self) -> f64 {
        self.intrinsics.fx * self.baseline_m
    }

    /// Disparity (px) of a surface at depth z relative to the reference plane.
    pub fn disparity(&self, z: f64) -> f64 {
        self.fb() * (1.0 / z - 1.0 / self.reference_distance_m)
    }

    /// Disparities searched per pixel (at most 256, checked when parsing).
    pub fn disparities(&self) -> u32 {
        (self.disparity_max_px - self.disparity_min_px + 1).max(1) as u32
    }

    /// The matcher of the IR image against the reference: 1/z = d/(f·b) + 1/z_ref, no texture
    /// threshold (the dots are the texture).
    pub fn block_match(&self) -> BlockMatchConfig {
        BlockMatchConfig {
            width: self.intrinsics.width,
            height: self.intrinsics.height,
            window: self.window,
            subpixel: self.subpixel,
            disp_min: self.disparity_min_px,
            disp_max: self.disparity_max_px,
            ncc_min: self.ncc_min as f32,
            ncc_margin: self.ncc_margin as f32,
            texture_min: 0.0,
            fb: self.fb() as f32,
            inv_ref_z: 1.0 / self.reference_distance_m as f32,
            min_depth: self.min_depth_m as f32,
            max_depth: self.max_depth_m as f32,
        }
    }

    /// Recomputes the search range after the geometry (f, b, reference, depth range) changed.
    pub fn rescan_disparity_range(&mut self) {
        self.set_disparity_range();
    }

    /// Search range from the reported depth range, two pixels wider on each side.
    fn set_disparity_range(&mut self) {
        self.disparity_min_px = self.disparity(self.max_depth_m).floor() as i32 - 2;
        self.disparity_max_px = self.disparity(self.min_depth_m).ceil() as i32 + 2;
    }

    /// Parses and validates the keys of a `[[sensor]]` table.
    pub fn parse(table: toml::Table, ctx: &Ctx) -> Result<StructuredLightConfig> {
        let k = StructuredLightKeys::read(table, ctx)?;
        let mut c = match k.preset.as_deref() {
            None | Some("kinect_v1") => Self::kinect_v1(),
            Some(p) => return Err(ctx.err("preset", format!("unknown preset {p:?}"))),
        };
        let (w, h) = (k.width.unwrap_or(c.intrinsics.width), k.height.unwrap_or(c.intrinsics.height));
        if (w, h) != (c.intrinsics.width, c.intrinsics.height) {
            c = Self::kinect_v1().scaled(w, h);
        }
        k.pinhole.apply(ctx, &mut c.intrinsics)?;
        c.baseline_m = k.baseline_m.unwrap_or(c.baseline_m);
        c.reference_distance_m = k.reference_distance_m.unwrap_or(c.reference_distance_m);
        c.min_depth_m = k.min_depth_m.unwrap_or(c.min_depth_m);
        c.max_depth_m = k.max_depth_m.unwrap_or(c.max_depth_m);
        if c.max_depth_m <= c.min_depth_m {
            return Err(ctx.err("max_depth_m", format!("{} must be > min_depth_m ({})", c.max_depth_m, c.min_depth_m)));
        }
        let m = &k.block_match;
        m.apply(ctx, &mut c.window, &mut c.subpixel, [&mut c.ncc_min, &mut c.ncc_margin])?;
        c.dot_density = k.dot_density.unwrap_or(c.dot_density);
        c.dot_size_px = k.dot_size_px.unwrap_or(c.dot_size_px);
        c.gain = k.gain.unwrap_or(c.gain);
        c.ambient = k.ambient.unwrap_or(c.ambient);
        c.read_noise = k.read_noise.unwrap_or(c.read_noise);
        c.shot_k = k.shot_k.unwrap_or(c.shot_k);
        c.layers = k.layers.unwrap_or(c.layers);
        c.set_disparity_range();
        c.disparity_min_px = m.disparity_min_px.unwrap_or(c.disparity_min_px);
        c.disparity_max_px = m.disparity_max_px.unwrap_or(c.disparity_max_px);
        check_search(ctx, c.disparity_min_px, c.disparity_max_px, "")?;
        Ok(c)
    }

    /// The projected dot pattern: [`dot_pattern`] at the camera's size.
    pub fn pattern(&self, seed: u32, sensor: u32) -> Vec<f32> {
        dot_pattern(self.intrinsics.width, self.intrinsics.height, self.dot_density, self.dot_size_px, seed, sensor)
    }
}

impl SensorConfig for StructuredLightConfig {
    fn kind(&self) -> &'static str {
        "structured_light"
    }

    fn gives(&self) -> Gives {
        Gives::Rays
    }

    fn keys(&self) -> serde_json::Map<String, serde_json::Value> {
        let disparity = [self.disparity_min_px, self.disparity_max_px];
        StructuredLightKeys {
            preset: Some("kinect_v1".into()),
            width: Some(self.intrinsics.width),
            height: Some(self.intrinsics.height),
            baseline_m: Some(self.baseline_m),
            reference_distance_m: Some(self.reference_distance_m),
            min_depth_m: Some(self.min_depth_m),
            max_depth_m: Some(self.max_depth_m),
            dot_density: Some(self.dot_density),
            dot_size_px: Some(self.dot_size_px),
            gain: Some(self.gain),
            ambient: Some(self.ambient),
            read_noise: Some(self.read_noise),
            shot_k: Some(self.shot_k),
            layers: Some(self.layers),
            pinhole: PinholeKeys::of(&self.intrinsics),
            block_match: BlockMatchKeys::of(self.window, self.subpixel, disparity, [self.ncc_min, self.ncc_margin]),
        }
        .to_json()
    }

    fn derived(&self) -> serde_json::Value {
        serde_json::json!({
            "projector": "along optical +x (image right)",
            "depth_step_at_1m_m": 1.0 / (self.fb() * self.subpixel as f64),
            "frame": "optical (z forward, x right, y down)",
        })
    }

    fn outputs(&self) -> Vec<String> {
        let own = ["ir.png", "depth.exr", "depth_mm.png", "valid.png"];
        own.iter().chain(&crate::sensor::camera::TRUTH_OUTPUTS).map(|s| s.to_string()).collect()
    }

    fn frames(&self, name: &str) -> Vec<(String, crate::pose::Pose)> {
        vec![(format!("{name}_optical"), optical())]
    }

    fn build(&self, engine: Engine) -> Result<Box<dyn Sensor>> {
        Ok(Box::new(StructuredLight::new(engine, self.clone())?))
    }
}

/// A structured-light camera with its passes and buffers.
pub struct StructuredLight {
    truth: crate::sensor::camera::TruthView,
    cfg: StructuredLightConfig,
    layout: BindLayout,
    passes: [Pass; 3],
    params: Buffer,
    casts: ProjectorCasts,
    pattern: Buffer,
    ir: Buffer,
    reference: Buffer,
    matcher: BlockMatcher,
    pattern_seed: Option<u64>,
}

/// One frame: IR image, depth, validity.
#[derive(Debug, Clone)]
pub struct SlFrame {
    /// IR intensity per pixel.
    pub ir: Vec<f32>,
    /// Depth per pixel, m (REP 118).
    pub depth: Vec<f32>,
    /// Disparity per pixel, px (NaN where unmatched).
    pub disparity: Vec<f32>,
    /// Valid pixels.
    pub valid: Vec<bool>,
}

impl StructuredLight {
    /// Builds the passes and buffers.
    pub fn new(engine: Engine, cfg: StructuredLightConfig) -> Result<StructuredLight> {
        let n = cfg.intrinsics.width as u64 * cfg.intrinsics.height as u64;
        use Binding::*;
        let layout = engine.layout(
            "rangesim.structured_light",
            &[Uniform, ReadWrite, Read, Read, Read, Read, ReadWrite, ReadWrite, Read, Read, Read],
        );
        let module = engine.shader(&layout::SHADER);
        let p = |label: &'static str, entry: &str, cpu| engine.pass(label, &module, entry, &layout, cpu);
        Ok(StructuredLight {
            truth: crate::sensor::camera::TruthView::new(engine, cfg.intrinsics),
            passes: [
                p("rangesim.structured_light.rays", "make_rays", twin::make_rays),
                p("rangesim.structured_light.ir", "shade", twin::shade),
                p("rangesim.structured_light.reference", "make_reference", twin::make_reference),
            ],
            layout,
            params: engine.uniform("rangesim.structured_light.params", std::mem::size_of::<GpuSlParams>() as u64),
            casts: ProjectorCasts::new(
                engine,
                "rangesim.structured_light",
                cfg.intrinsics.width,
                cfg.intrinsics.height,
                cfg.layers,
            )?,
            pattern: engine.storage("rangesim.structured_light.pattern", n * 4),
            ir: engine.storage("rangesim.structured_light.ir", n * 4),
            reference: engine.storage("rangesim.structured_light.reference", n * 4),
            matcher: BlockMatcher::new(engine, cfg.block_match())?,
            pattern_seed: None,
            cfg,
        })
    }

    fn params(&self, ctx: &FrameCtx) -> GpuSlParams {
        let c = &self.cfg;
        let [axis_x, axis_y, axis_z] = ctx.pose.optical_axes();
        let o = ctx.pose.translation;
        let p = ctx.pose.transform_point(glam::DVec3::new(0.0, -c.baseline_m, 0.0));
        GpuSlParams {
            axis_x,
            axis_y,
            axis_z,
            origin: [o.x as f32, o.y as f32, o.z as f32, 0.0],
            projector: [p.x as f32, p.y as f32, p.z as f32, 0.0],
            intrinsics: c.intrinsics.gpu(),
            width: c.intrinsics.width,
            height: c.intrinsics.height,
            seed: (ctx.seed ^ (ctx.seed >> 32)) as u32,
            frame: ctx.frame,
            sensor: ctx.sensor_index,
            fb: c.fb() as f32,
            ref_z: c.reference_distance_m as f32,
            gain: c.gain as f32,
            ambient: c.ambient as f32,
            read_noise: c.read_noise as f32,
            shot_k: c.shot_k as f32,
            _pad: 0,
        }
    }

    /// Matches at most `rows` image rows per chunk (at least 1; never more than the buffer
    /// made at creation holds), e.g. to exercise chunking on small images.
    pub fn set_chunk_rows(&mut self, rows: u32) {
        self.matcher.set_chunk_rows(rows);
    }

    /// The reference image the IR image is matched against (made with the last frame's seed).
    pub fn reference_image(&self, engine: Engine) -> Result<Vec<f32>> {
        let n = self.cfg.intrinsics.width as u64 * self.cfg.intrinsics.height as u64;
        engine.read_vec(&self.reference, n as usize)
    }

    /// Renders the IR image and matches it (the pattern and reference are made once per seed).
    pub fn render(&mut self, ctx: &FrameCtx) -> Result<SlFrame> {
        let engine = ctx.engine;
        let n = self.cfg.intrinsics.width * self.cfg.intrinsics.height;
        let params = self.params(ctx);
        engine.write(&self.params, 0, bytemuck::bytes_of(&params));
        let bind = self.casts.bind(
            ctx,
            "rangesim.structured_light",
            &self.layout,
            &self.params,
            &[&self.pattern, &self.ir, &self.reference, &ctx.scene.textures, &ctx.scene.texels, &ctx.scene.prim_uv],
        );
        let [rays, shade, reference] = &self.passes;
        if self.pattern_seed != Some(ctx.seed) {
            let pattern = self.cfg.pattern(params.seed, ctx.sensor_index);
            engine.write(&self.pattern, 0, bytemuck::cast_slice(&pattern));
            engine.dispatch(reference, &bind, n)?;
            self.matcher.set_reference(engine, &self.reference)?;
            self.pattern_seed = Some(ctx.seed);
        }
        let projector = glam::Vec3::from_slice(&params.projector[..3]);
        self.casts.run(ctx, &bind, rays, Some(projector))?;
        engine.dispatch(shade, &bind, n)?;
        self.matcher.run(engine, &self.ir)?;
        let _span = crate::profile::span("structured light: readback");
        let ir: Vec<f32> = engine.read_vec(&self.ir, n as usize)?;
        let m = self.matcher.read(engine)?;
        let (depth, disparity, valid) = (m.depth, m.disparity, m.valid);
        Ok(SlFrame { ir, depth, disparity, valid })
    }
}

impl Sensor for StructuredLight {
    fn capture(&mut self, ctx: &FrameCtx) -> Result<Capture> {
        let f = self.render(ctx)?;
        let images = crate::profile::span("structured light: images and previews");
        let (width, height) = (self.cfg.intrinsics.width, self.cfg.intrinsics.height);
        let img = |data| ImageF32 { width, height, channels: 1, data };
        let depth = img(f.depth);
        let depth_mm = png::to_u16_scaled(&depth, 1000.0);
        let ir = png::to_u16_scaled(&img(f.ir), 65535.0);
        let valid = ImageU16 { width, height, data: f.valid.iter().map(|&v| if v { 65535 } else { 0 }).collect() };
        let topics = match ctx.bag {
            true => depth_camera(&depth_mm, ir.clone(), &depth, self.cfg.intrinsics),
            false => Vec::new(),
        };
        let readings = ctx.give.then(|| depth_readings(&depth, &self.cfg.intrinsics, self.cfg.max_depth_m));
        let mut products = vec![
            Product::Png16 { kind: "ir".into(), image: ir },
            Product::Png16 { kind: "depth_mm".into(), image: depth_mm },
            Product::Png16 { kind: "valid".into(), image: valid },
            Product::Exr { kind: "depth".into(), image: depth },
        ];
        drop(images);
        products.extend(self.truth.capture(ctx)?);
        Ok(Capture { products, topics, readings, estimate: None })
    }
}

/// The scene file's `kind = "structured_light"`.
pub const KIND: crate::sensor::plugin::Kind = crate::sensor::plugin::Kind {
    name: "structured_light",
    parse: |table, ctx| Ok(Box::new(StructuredLightConfig::parse(table, ctx)?)),
    keys: &StructuredLightKeys::TABLE,
    shaders: &[
        &layout::SHADER,
        &crate::sensor::shared::projector::layout::SHADER,
        &crate::sensor::shared::block_match::layout::SHADER,
    ],
};
