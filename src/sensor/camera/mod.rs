//! Pinhole camera: depth (z along the optical axis), range (Euclidean), intensity, normals and
//! material/object labels. Rays are made and hits turned into pixels by two passes
//! (`src/sensor/camera/camera.wgsl` and its twin `sensor::camera::twin`, pipelines `rangesim.camera.rays`
//! and `rangesim.camera.image`).
//!
//! Images use the optical frame (REP 103 `_optical`: z forward, x right, y down); pixel centres
//! are at +0.5. Invalid values follow REP 118: NaN = no return, +inf = beyond `max_range_m`,
//! −inf = nearer than `min_range_m`.
//!
//! | key | unit | default | allowed | meaning |
//! |---|---|---|---|---|
//! | `width` | px | 640 | 1 to 16384 | image width; width × height ≤ 33 554 432 |
//! | `height` | px | 480 | 1 to 16384 | image height |
//! | `hfov_deg` | ° | 90 | > 0 and < 180 | horizontal field of view (not with `fx`) |
//! | `fx` | px | from `hfov_deg` | 0.001 to 1e7 | horizontal focal length (not with `hfov_deg`) |
//! | `fy` | px | `fx` | 0.001 to 1e7 | vertical focal length |
//! | `cx` | px | width / 2 | -1e7 to 1e7 | principal point, x (pixel centres at +0.5) |
//! | `cy` | px | height / 2 | -1e7 to 1e7 | principal point, y |
//! | `k1` | – | 0 | -10 to 10 | radial distortion k1 (Brown–Conrady, OpenCV convention) |
//! | `k2` | – | 0 | -10 to 10 | radial distortion k2 |
//! | `p1` | – | 0 | -10 to 10 | tangential distortion p1 |
//! | `p2` | – | 0 | -10 to 10 | tangential distortion p2 |
//! | `min_range_m` | m | 0 | 0 to 1000000 | nearer hits read −inf |
//! | `max_range_m` | m | 100 | > 0 | farther hits read +inf; > `min_range_m` |
//! | `rolling_shutter_s` | s | 0 (a global shutter) | 0 to 1 | a rolling shutter's readout time: row r is exposed r·T/height after the frame's time, from the camera's pose then, and sees moving objects where they are then |
//!
//! Intensity is albedo·|cos θ|·(1 m / r)²: a white, untextured Lambertian wall facing the
//! camera at 1 m is 1. The albedo is ρ·tex (`src/sensor/shared/texture.wgsl`): the material's
//! mean reflectivity ρ times its texture, normalised to a mean of 1: the glTF base-colour
//! texture's linear luminance sampled bilinearly at the hit's UV (the sampler's wrap modes
//! honoured), or value noise (`[material."X"] texture = "noise"`); tex = 1 when untextured.
//! Files per frame: `depth.exr`, `depth_mm.png` (16-bit millimetres, 0 = invalid),
//! `range.exr`, `intensity.exr`, `intensity.png` (16-bit, 0..1 → 0..65535), `normal.exr`
//! (optical frame), `material.png` (16-bit, material index + 1, 0 = no hit), `depth.png`
//! (false-colour preview, red near, blue far, with a colour bar in metres below), and the
//! ground truth ([`Camera::truth`]): `semantic.png` (16-bit class id of each hit's surface,
//! [`crate::scene::class`]; 0 = unlabeled or no hit), `instance.png` (16-bit instance id: 1 +
//! the scene entry's index, 0 = no hit), their previews `semantic_color.png` (the classes'
//! colours) and `instance_color.png` (a hue per instance), `velocity.exr` (3 channels: the
//! velocity of each pixel's surface point relative to the camera, optical frame, m/s) and
//! `flow.exr` (2 channels: the optical flow to the next frame, px, from the known motion:
//! where the pixel's world point images one frame period later, minus the pixel centre). Both
//! are NaN where the pixel sees nothing within range, the flow also where the point passes
//! behind the camera. `label_2.txt` holds a KITTI `label_2` line per `[[object]]` in view
//! ([`crate::sensor::shared::truth::Truth::kitti_labels`]; empty without objects).
//!
//! A rolling shutter (`rolling_shutter_s` = T > 0) exposes row r at t + r·T/height: its rays
//! leave from the camera's pose then (the rig's trajectory at that time, with the mount) and
//! meet moving objects where they are then, so a pan slants the verticals and a passing car
//! leans, as on a CMOS sensor read out line by line. The truth follows each row's time: its
//! velocity is at the row's exposure, and its flow is where the pixel's point images one frame
//! period after it (the KITTI labels stay at the frame's time).

pub mod layout;
pub mod twin;

use crate::cast::When;
use crate::engine::Binding;
use crate::engine::{BindLayout, Buffer, Engine, Pass};
use crate::error::Result;
use crate::keys::table::{between, greater, int, key_table, num};
use crate::keys::Ctx;
use crate::layout::{GpuHit, GpuRay};
use crate::output::png;
use crate::pose::Pose;
use crate::product::topic::{optical, Pixels};
use crate::product::Intrinsics;
use crate::product::{ImageF32, ImageRgb8, ImageU16, Product, Topic};
use crate::rays::{Layout, Query};
use crate::scene::class;
use crate::sensor::camera::layout::{GpuCameraParams, GpuCameraPixel, GpuCameraRow};
use crate::sensor::plugin::{Capture, FrameCtx, Sensor, SensorConfig};
use crate::sensor::shared::truth::Truth;

/// Most pixels of one camera image.
pub const MAX_PIXELS: u64 = 1 << 25;

key_table! {
    /// The camera's keys (`kind = "camera"`).
    pub struct CameraKeys("camera") {
        width: u32, "px", "640", int(1, 16384), "image width; width × height ≤ 33 554 432";
        height: u32, "px", "480", int(1, 16384), "image height";
        hfov_deg: f64, "°", "90", between(0.0, 180.0), "horizontal field of view (not with `fx`)";
        fx: f64, "px", "from `hfov_deg`", num(1e-3, 1e7), "horizontal focal length (not with `hfov_deg`)";
        fy: f64, "px", "`fx`", num(1e-3, 1e7), "vertical focal length";
        cx: f64, "px", "width / 2", num(-1e7, 1e7), "principal point, x (pixel centres at +0.5)";
        cy: f64, "px", "height / 2", num(-1e7, 1e7), "principal point, y";
        k1: f64, "–", "0", num(-10.0, 10.0), "radial distortion k1 (Brown–Conrady, OpenCV convention)";
        k2: f64, "–", "0", num(-10.0, 10.0), "radial distortion k2";
        p1: f64, "–", "0", num(-10.0, 10.0), "tangential distortion p1";
        p2: f64, "–", "0", num(-10.0, 10.0), "tangential distortion p2";
        min_range_m: f64, "m", "0", num(0.0, 1e6), "nearer hits read −inf";
        max_range_m: f64, "m", "100", greater(0.0), "farther hits read +inf; > `min_range_m`";
        rolling_shutter_s: f64, "s", "0 (a global shutter)", num(0.0, 1.0), "a rolling shutter's readout time: row r is exposed r·T/height after the frame's time, from the camera's pose then, and sees moving objects where they are then";
    }
}

/// Validated pinhole camera parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraConfig {
    /// The pinhole model with its Brown–Conrady distortion.
    pub intrinsics: Intrinsics,
    /// Minimum range, m.
    pub min_range_m: f64,
    /// Maximum range, m.
    pub max_range_m: f64,
    /// Readout time of a rolling shutter, s (0: a global shutter).
    pub rolling_shutter_s: f64,
}

impl CameraConfig {
    /// A distortion-free camera of `width` × `height` with horizontal field of view `hfov_deg`.
    pub fn from_hfov(width: u32, height: u32, hfov_deg: f64) -> CameraConfig {
        CameraConfig {
            intrinsics: Intrinsics::from_hfov(width, height, hfov_deg),
            min_range_m: 0.0,
            max_range_m: 100.0,
            rolling_shutter_s: 0.0,
        }
    }

    /// Parses and validates the camera keys of a `[[sensor]]` table.
    pub fn parse(table: toml::Table, ctx: &Ctx) -> Result<CameraConfig> {
        let k = CameraKeys::read(table, ctx)?;
        let width = k.width.unwrap_or(640);
        let height = k.height.unwrap_or(480);
        if width as u64 * height as u64 > MAX_PIXELS {
            return Err(ctx.err("width", format!("{width}×{height} is more than {MAX_PIXELS} pixels")));
        }
        let mut c = match (k.hfov_deg, k.fx) {
            (Some(_), Some(_)) => return Err(ctx.err("fx", "give `hfov_deg` or `fx`, not both")),
            (None, Some(fx)) => {
                let mut c = CameraConfig::from_hfov(width, height, 90.0);
                (c.intrinsics.fx, c.intrinsics.fy) = (fx, fx);
                c
            }
            (h, None) => CameraConfig::from_hfov(width, height, h.unwrap_or(90.0)),
        };
        let p = &mut c.intrinsics;
        p.fy = k.fy.unwrap_or(p.fy);
        p.cx = k.cx.unwrap_or(p.cx);
        p.cy = k.cy.unwrap_or(p.cy);
        for (d, v) in p.distortion.iter_mut().zip([k.k1, k.k2, k.p1, k.p2]) {
            *d = v.unwrap_or(*d);
        }
        c.min_range_m = k.min_range_m.unwrap_or(0.0);
        c.max_range_m = k.max_range_m.unwrap_or(100.0);
        c.rolling_shutter_s = k.rolling_shutter_s.unwrap_or(0.0);
        if c.max_range_m <= c.min_range_m {
            return Err(ctx.err(
                "max_range_m",
                format!("{} must be finite and > min_range_m ({})", c.max_range_m, c.min_range_m),
            ));
        }
        Ok(c)
    }

    fn params(&self, pose: &Pose, first_row: u32, rows: u32) -> GpuCameraParams {
        let [axis_x, axis_y, axis_z] = pose.optical_axes();
        let o = pose.translation;
        let d = self.intrinsics.distortion;
        GpuCameraParams {
            axis_x,
            axis_y,
            axis_z,
            origin: [o.x as f32, o.y as f32, o.z as f32, 0.0],
            intrinsics: self.intrinsics.gpu(),
            distortion: [d[0] as f32, d[1] as f32, d[2] as f32, d[3] as f32],
            width: self.intrinsics.width,
            height: self.intrinsics.height,
            min_range: self.min_range_m as f32,
            max_range: self.max_range_m as f32,
            band: [first_row, rows, (self.rolling_shutter_s > 0.0) as u32, 0],
        }
    }

    /// Seconds between two rows' exposures.
    fn line_s(&self) -> f64 {
        self.rolling_shutter_s / self.intrinsics.height as f64
    }

    /// Under a rolling shutter, the camera's pose when each image row is exposed (the rig's
    /// pose then, with the mount); empty for a global shutter.
    fn row_poses(&self, ctx: &FrameCtx) -> Vec<GpuCameraRow> {
        if self.rolling_shutter_s <= 0.0 {
            return Vec::new();
        }
        (0..self.intrinsics.height)
            .map(|r| {
                let pose = ctx.trajectory.pose_at(ctx.time_s + r as f64 * self.line_s()).compose(&ctx.mount);
                let [axis_x, axis_y, axis_z] = pose.optical_axes();
                let o = pose.translation;
                GpuCameraRow { axis_x, axis_y, axis_z, origin: [o.x as f32, o.y as f32, o.z as f32, 0.0] }
            })
            .collect()
    }
}

const OUTPUTS: [&str; 8] = [
    "depth.exr",
    "depth_mm.png",
    "range.exr",
    "intensity.exr",
    "intensity.png",
    "normal.exr",
    "material.png",
    "depth.png",
];

/// The ground-truth files of [`Camera::truth`], which the depth cameras write too.
pub const TRUTH_OUTPUTS: [&str; 7] = [
    "semantic.png",
    "semantic_color.png",
    "instance.png",
    "instance_color.png",
    "velocity.exr",
    "flow.exr",
    "label_2.txt",
];

impl SensorConfig for CameraConfig {
    fn kind(&self) -> &'static str {
        "camera"
    }

    fn keys(&self) -> serde_json::Map<String, serde_json::Value> {
        let k = &self.intrinsics;
        let [k1, k2, p1, p2] = k.distortion.map(Some);
        let (width, height, fx, fy, cx, cy) = (k.width, k.height, k.fx, k.fy, k.cx, k.cy);
        CameraKeys {
            width: Some(width),
            height: Some(height),
            hfov_deg: None,
            fx: Some(fx),
            fy: Some(fy),
            cx: Some(cx),
            cy: Some(cy),
            k1,
            k2,
            p1,
            p2,
            min_range_m: Some(self.min_range_m),
            max_range_m: Some(self.max_range_m),
            rolling_shutter_s: Some(self.rolling_shutter_s),
        }
        .to_json()
    }

    fn derived(&self) -> serde_json::Value {
        serde_json::json!({ "distortion_model": "brown_conrady", "frame": "optical (z forward, x right, y down)" })
    }

    fn outputs(&self) -> Vec<String> {
        OUTPUTS.iter().chain(&TRUTH_OUTPUTS).map(|s| s.to_string()).collect()
    }

    fn frames(&self, name: &str) -> Vec<(String, Pose)> {
        vec![(format!("{name}_optical"), optical())]
    }

    fn build(&self, engine: Engine) -> Result<Box<dyn Sensor>> {
        Ok(Box::new(Camera::new(engine, self.clone())))
    }
}

/// A camera with its passes and band buffers (allocated once, reused every frame).
pub struct Camera {
    cfg: CameraConfig,
    layout: BindLayout,
    rays_pass: Pass,
    image_pass: Pass,
    params: Buffer,
    rays: Buffer,
    hits: Buffer,
    pixels: Buffer,
    /// Under a rolling shutter: each image row's pose, and each band ray's time after its
    /// band's first row.
    rows: Buffer,
    times: Buffer,
    band_rows: u32,
}

/// The full-resolution planes of one frame.
#[derive(Debug, Clone, Default)]
pub struct CameraFrame {
    /// Depth (z), m.
    pub depth: Vec<f32>,
    /// Range, m.
    pub range: Vec<f32>,
    /// Intensity.
    pub intensity: Vec<f32>,
    /// Normals, 3 per pixel (optical frame).
    pub normal: Vec<f32>,
    /// Material index + 1.
    pub material: Vec<u16>,
    /// Object index + 1.
    pub object: Vec<u16>,
}

impl Camera {
    /// Creates the passes; bands of rows keep every binding within the device's limits.
    pub fn new(engine: Engine, cfg: CameraConfig) -> Camera {
        let stride = std::mem::size_of::<GpuRay>().max(std::mem::size_of::<GpuCameraPixel>()) as u64;
        let max_rays = (engine.max_binding_bytes() / stride).min(1 << 22);
        let band_rows = ((max_rays / cfg.intrinsics.width as u64).max(1) as u32).min(cfg.intrinsics.height);
        let n = band_rows as u64 * cfg.intrinsics.width as u64;
        let layout = engine.layout(
            "rangesim.camera",
            &[
                Binding::Uniform,
                Binding::ReadWrite,
                Binding::Read,
                Binding::Read,
                Binding::Read,
                Binding::ReadWrite,
                Binding::Read,
                Binding::Read,
                Binding::Read,
                Binding::Read,
            ],
        );
        let module = engine.shader(&layout::SHADER);
        let rolling = cfg.rolling_shutter_s > 0.0;
        let row_bytes =
            if rolling { cfg.intrinsics.height as u64 } else { 1 } * std::mem::size_of::<GpuCameraRow>() as u64;
        Camera {
            rays_pass: engine.pass("rangesim.camera.rays", &module, "make_rays", &layout, twin::make_rays),
            image_pass: engine.pass("rangesim.camera.image", &module, "make_image", &layout, twin::make_image),
            layout,
            params: engine.uniform("rangesim.camera.params", std::mem::size_of::<GpuCameraParams>() as u64),
            rays: engine.storage("rangesim.camera.rays", n * std::mem::size_of::<GpuRay>() as u64),
            hits: engine.storage("rangesim.camera.hits", n * std::mem::size_of::<GpuHit>() as u64),
            pixels: engine.storage("rangesim.camera.pixels", n * std::mem::size_of::<GpuCameraPixel>() as u64),
            rows: engine.storage("rangesim.camera.rows", row_bytes),
            // A band ray's time after its band's first row, the same every band and frame.
            times: {
                let line = cfg.line_s() as f32;
                let times: Vec<f32> = if rolling {
                    (0..n as u32).map(|i| (i / cfg.intrinsics.width) as f32 * line).collect()
                } else {
                    vec![0.0]
                };
                engine.storage_init("rangesim.camera.times", bytemuck::cast_slice(&times))
            },
            band_rows,
            cfg,
        }
    }

    /// Image rows per band (bands keep each binding within the device's limits).
    pub fn band_rows(&self) -> u32 {
        self.band_rows
    }

    /// Sets the rows per band (at least 1, at most what the device allows), e.g. to exercise
    /// banding on small images.
    pub fn set_band_rows(&mut self, rows: u32) {
        self.band_rows = rows.clamp(1, self.band_rows);
    }

    /// Renders one frame from world pose `pose` into full-resolution planes.
    pub fn render(&self, ctx: &FrameCtx) -> Result<CameraFrame> {
        let engine = ctx.engine;
        let (w, h) = (self.cfg.intrinsics.width, self.cfg.intrinsics.height);
        let mut out = CameraFrame::default();
        let bind = engine.bind(
            "rangesim.camera",
            &self.layout,
            &[
                &self.params,
                &self.rays,
                &self.hits,
                &ctx.scene.materials,
                &ctx.scene.prim_object,
                &self.pixels,
                &ctx.scene.textures,
                &ctx.scene.texels,
                &ctx.scene.prim_uv,
                &self.rows,
            ],
        );
        let row_poses = self.cfg.row_poses(ctx);
        if !row_poses.is_empty() {
            engine.write(&self.rows, 0, bytemuck::cast_slice(&row_poses));
        }
        let mut row = 0;
        while row < h {
            let rows = self.band_rows.min(h - row);
            let n = rows * w;
            let params = self.cfg.params(&ctx.pose, row, rows);
            engine.write(&self.params, 0, bytemuck::bytes_of(&params));
            engine.dispatch(&self.rays_pass, &bind, n)?;
            // Each ray at its row's exposure (all at the frame's under a global shutter): moving
            // objects are cast where they are then.
            let band_s = ctx.time_s + row as f64 * self.cfg.line_s();
            let when = When { base_s: Some(band_s), times: (!row_poses.is_empty()).then_some(&self.times) };
            engine.cast_at(ctx.caster, &self.rays, &self.hits, n, Query::Closest, Layout::image(w), when)?;
            engine.dispatch(&self.image_pass, &bind, n)?;
            let size = n as u64 * std::mem::size_of::<GpuCameraPixel>() as u64;
            engine.read_back_with(&self.pixels, 0, size, |bytes| {
                let _span = crate::profile::span("camera: pixels to planes");
                let px: &[GpuCameraPixel] = bytemuck::cast_slice(bytes);
                out.depth.extend(px.iter().map(|p| p.depth));
                out.range.extend(px.iter().map(|p| p.range));
                out.intensity.extend(px.iter().map(|p| p.intensity));
                out.normal.extend(px.iter().flat_map(|p| p.normal));
                out.material.extend(px.iter().map(|p| p.material.min(u16::MAX as u32) as u16));
                out.object.extend(px.iter().map(|p| p.object.min(u16::MAX as u32) as u16));
            })?;
            row += rows;
        }
        Ok(out)
    }
}

impl Camera {
    /// The ground truth of frame `f` (rendered at `ctx`): `semantic.png` (class ids) and
    /// `instance.png` (instance ids) with their colour previews, `velocity.exr` (each pixel's
    /// surface point relative to the camera, optical frame, m/s) and `flow.exr` (where that
    /// point images in the next frame, minus where it images now, px). The depth cameras
    /// publish the same from a camera of their own intrinsics.
    pub fn truth(&self, ctx: &FrameCtx, f: &CameraFrame) -> Vec<Product> {
        let k = &self.cfg.intrinsics;
        let (width, height) = (k.width, k.height);
        // A hit's class follows from its material and object (0 = no hit, else index + 1).
        let class =
            |(&m, &o): (&u16, &u16)| if m == 0 { 0 } else { ctx.scene.labels.class(m as u32 - 1, o as u32 - 1) };
        let semantic: Vec<u16> = f.material.iter().zip(&f.object).map(class).collect();
        // Neighbouring pixels mostly share an id: the last one's colour is kept.
        let colours = |ids: &[u16], colour: &dyn Fn(u16) -> [u8; 3]| {
            let mut last = (0u16, colour(0));
            let mut data = Vec::with_capacity(3 * ids.len());
            for &c in ids {
                if c != last.0 {
                    last = (c, colour(c));
                }
                data.extend_from_slice(&last.1);
            }
            ImageRgb8 { width, height, data }
        };
        let semantic_color = ctx.previews.then(|| colours(&semantic, &|c| ctx.scene.classes.color(c)));
        let instance_color = ctx
            .previews
            .then(|| colours(&f.object, &|i| if i == 0 { [0; 3] } else { class::custom_color(i as usize - 1) }));
        // The point each pixel sees, in the optical frame of its row's exposure: along its
        // ray at the measured range.
        let cam = self.cfg.params(&ctx.pose, 0, height);
        let seen = |i: usize| {
            let r = f.range[i];
            r.is_finite().then(|| {
                let (px, py) = (i as u32 % width, i as u32 / width);
                (twin::optical_direction(&cam, px, py).as_dvec3() * r as f64, f.object[i])
            })
        };
        let truth = Truth::of(ctx);
        let line = self.cfg.line_s();
        let motion = {
            let _span = crate::profile::span("truth: image motion");
            truth.image_motion(k, |y| y as f64 * line, seen)
        };
        let kitti = {
            let _span = crate::profile::span("truth: KITTI labels");
            truth.kitti_labels(k, &ctx.pose, &f.object)
        };
        let image = |data: Vec<u16>| ImageU16 { width, height, data };
        let mut products = vec![
            Product::Png16 { kind: "semantic".into(), image: image(semantic) },
            Product::Png16 { kind: "instance".into(), image: image(f.object.clone()) },
            Product::Exr {
                kind: "velocity".into(),
                image: ImageF32 { width, height, channels: 3, data: motion.velocity },
            },
            Product::Exr { kind: "flow".into(), image: ImageF32 { width, height, channels: 2, data: motion.flow } },
            Product::Table { kind: "label_2".into(), table: kitti },
        ];
        let colour =
            |kind: &str, image: Option<ImageRgb8>| image.map(|image| Product::PngRgb { kind: kind.into(), image });
        products.extend(colour("semantic_color", semantic_color));
        products.extend(colour("instance_color", instance_color));
        products
    }
}

/// The ground-truth view of a depth camera: a camera of its intrinsics at its optical frame,
/// unlimited in range, whose [`Camera::truth`] files the depth camera writes beside its own
/// (what each pixel sees, whether or not the sensor measured a depth there).
pub struct TruthView(Camera);

impl TruthView {
    /// The view of `intrinsics` on `engine`.
    pub fn new(engine: Engine, intrinsics: Intrinsics) -> TruthView {
        let cfg = CameraConfig { intrinsics, min_range_m: 0.0, max_range_m: f32::MAX as f64, rolling_shutter_s: 0.0 };
        TruthView(Camera::new(engine, cfg))
    }

    /// The truth files of the frame at `ctx` ([`TRUTH_OUTPUTS`]; none with `ground_truth =
    /// false`, and nothing rendered).
    pub fn capture(&self, ctx: &FrameCtx) -> Result<Vec<Product>> {
        if !ctx.ground_truth {
            return Ok(Vec::new());
        }
        let f = self.0.render(ctx)?;
        let _span = crate::profile::span("camera: ground truth");
        Ok(self.0.truth(ctx, &f))
    }
}

impl Sensor for Camera {
    fn capture(&mut self, ctx: &FrameCtx) -> Result<Capture> {
        let f = self.render(ctx)?;
        let truth = match ctx.ground_truth {
            true => {
                let _span = crate::profile::span("camera: ground truth");
                self.truth(ctx, &f)
            }
            false => Vec::new(),
        };
        let _span = crate::profile::span("camera: images and previews");
        let (width, height) = (self.cfg.intrinsics.width, self.cfg.intrinsics.height);
        let plane = |data: Vec<f32>, channels| ImageF32 { width, height, channels, data };
        let labels = |data: Vec<u16>| ImageU16 { width, height, data };
        let depth = plane(f.depth, 1);
        let depth_mm = png::to_u16_scaled(&depth, 1000.0);
        let intensity = plane(f.intensity, 1);
        let preview = ctx.previews.then(|| {
            let far = self.cfg.max_range_m.min(png::finite_max(&depth.data, 1.0) as f64) as f32;
            png::depth_preview_with_bar(&depth, self.cfg.min_range_m as f32, far, "depth, m")
        });
        let topics = match ctx.bag {
            true => vec![
                Topic::Image { topic: "depth/image", frame: "_optical", pixels: Pixels::F32(depth.clone()) },
                Topic::CameraInfo {
                    topic: "depth/camera_info",
                    frame: "_optical",
                    intrinsics: self.cfg.intrinsics,
                    tx_px_m: 0.0,
                },
                Topic::Image { topic: "intensity/image", frame: "_optical", pixels: Pixels::F32(intensity.clone()) },
            ],
            false => Vec::new(),
        };
        let mut products = vec![
            Product::Exr { kind: "depth".into(), image: depth },
            Product::Exr { kind: "range".into(), image: plane(f.range, 1) },
            Product::Png16 { kind: "depth_mm".into(), image: depth_mm },
            Product::Png16 { kind: "intensity".into(), image: png::to_u16_scaled(&intensity, 65535.0) },
            Product::Exr { kind: "intensity".into(), image: intensity },
            Product::Exr { kind: "normal".into(), image: plane(f.normal, 3) },
            Product::Png16 { kind: "material".into(), image: labels(f.material) },
        ];
        products.extend(preview.map(|image| Product::PngRgb { kind: "depth".into(), image }));
        products.extend(truth);
        Ok(Capture { products, topics, ..Capture::default() })
    }
}

/// The scene file's `kind = "camera"`.
pub const KIND: crate::sensor::plugin::Kind = crate::sensor::plugin::Kind {
    name: "camera",
    parse: |table, ctx| Ok(Box::new(CameraConfig::parse(table, ctx)?)),
    keys: &CameraKeys::TABLE,
    shaders: &[&layout::SHADER],
};
