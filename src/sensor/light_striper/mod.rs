//! Light striper: a laser line projector above a camera casts a plane of light; the camera image
//! of the stripe gives, column by column, where the plane meets the scene (triangulation). A
//! flat floor gives a straight continuous profile, an obstacle lifts it, a hole (negative
//! obstacle) drops it or breaks it. The camera path and the path to the projector continue
//! through transmissive surfaces for up to `layers` surfaces ([`ProjectorCasts`]): the stripe on
//! a wall behind a pane is seen, attenuated by T² (T the pane's `transmission`); the pane's own
//! diffuse reflection of the sheet is not added. All per-pixel and per-column work runs in WGSL
//! (`src/sensor/light_striper/light_striper.wgsl`, `rangesim.light_striper.*`).
//!
//! | key | unit | default | allowed | meaning |
//! |---|---|---|---|---|
//! | `width` | px | 320 | 16 to 4096 | camera image width |
//! | `height` | px | 240 | 16 to 4096 | camera image height |
//! | `hfov_deg` | ° | 60 | > 0 and < 180 | camera's horizontal field of view (not with `fx`) |
//! | `fx` | px | from `hfov_deg` | 0.001 to 1000000 | camera's focal length, fx = fy (not with `hfov_deg`) |
//! | `baseline_m` | m | 0.1 | > 0 and ≤ 2 | the projector's height above the camera (body +z) |
//! | `stripe_pitch_deg` | ° | 30 | -89 to 89 | the light plane's tilt below the body x axis |
//! | `sheet_mrad` | mrad | 1 | 0 to 100 | σ of the light sheet across its plane |
//! | `gain` | – | 1 | 0 to 1000000 | stripe brightness on a white surface facing it at 1 m |
//! | `ambient` | – | 0.01 | 0 to 1000 | ambient light added to every pixel |
//! | `read_noise` | – | 0.003 | 0 to 10 | σ of the Gaussian read noise of each pixel |
//! | `threshold` | – | 0.05 | 0 to 1000000 | least stripe peak brightness |
//! | `layers` | – | 3 | 1 to 3 | surfaces per path, glass included (a slab pane is two); 1: stops at the first |
//!
//! Files per frame: `image.png` (16-bit camera image), `profile.csv` (column, sub-pixel row,
//! x y z in the sensor body frame, range from the camera; empty fields where the column has no
//! stripe) and `profile.png` (height against lateral position).

pub mod layout;
pub mod twin;

use glam::DVec3;

use crate::engine::Binding;
use crate::engine::{BindLayout, Buffer, Engine, Pass};
use crate::error::Result;
use crate::keys::table::{above, between, int, key_table, num};
use crate::keys::Ctx;
use crate::output::plot::{self, Canvas};
use crate::output::png;
use crate::pose::Pose;
use crate::product::table::{Column, Table};
use crate::product::{ImageF32, Intrinsics, Product, Topic};
use crate::sensor::light_striper::layout::{GpuStripePoint, GpuStriperParams};
use crate::sensor::plugin::{Capture, FrameCtx, Sensor, SensorConfig};
use crate::sensor::shared::projector::{ProjectorCasts, MAX_LAYERS};

key_table! {
    /// The light striper's keys (`kind = "light_striper"`).
    pub struct LightStriperKeys("light_striper") {
        width: u32, "px", "320", int(16, 4096), "camera image width";
        height: u32, "px", "240", int(16, 4096), "camera image height";
        hfov_deg: f64, "°", "60", between(0.0, 180.0), "camera's horizontal field of view (not with `fx`)";
        fx: f64, "px", "from `hfov_deg`", num(1e-3, 1e6), "camera's focal length, fx = fy (not with `hfov_deg`)";
        baseline_m: f64, "m", "0.1", above(0.0, 2.0), "the projector's height above the camera (body +z)";
        stripe_pitch_deg: f64, "°", "30", num(-89.0, 89.0), "the light plane's tilt below the body x axis";
        sheet_mrad: f64, "mrad", "1", num(0.0, 100.0), "σ of the light sheet across its plane";
        gain: f64, "–", "1", num(0.0, 1e6), "stripe brightness on a white surface facing it at 1 m";
        ambient: f64, "–", "0.01", num(0.0, 1e3), "ambient light added to every pixel";
        read_noise: f64, "–", "0.003", num(0.0, 10.0), "σ of the Gaussian read noise of each pixel";
        threshold: f64, "–", "0.05", num(0.0, 1e6), "least stripe peak brightness";
        layers: u32, "–", "3", int(1, MAX_LAYERS as i64),
            "surfaces per path, glass included (a slab pane is two); 1: stops at the first";
    }
}

/// Validated light-striper parameters (see the module doc).
#[derive(Debug, Clone, PartialEq)]
#[allow(missing_docs)]
pub struct LightStriperConfig {
    /// The camera's pinhole model: square pixels, the principal point at the image centre.
    pub intrinsics: Intrinsics,
    pub baseline_m: f64,
    pub stripe_pitch_deg: f64,
    pub sheet_mrad: f64,
    pub gain: f64,
    pub ambient: f64,
    pub read_noise: f64,
    pub threshold: f64,
    pub layers: u32,
}

impl Default for LightStriperConfig {
    fn default() -> Self {
        LightStriperConfig {
            intrinsics: Intrinsics::from_hfov(320, 240, 60.0),
            baseline_m: 0.1,
            stripe_pitch_deg: 30.0,
            sheet_mrad: 1.0,
            gain: 1.0,
            ambient: 0.01,
            read_noise: 0.003,
            threshold: 0.05,
            layers: 3,
        }
    }
}

impl LightStriperConfig {
    /// Parses and validates the keys of a `[[sensor]]` table.
    pub fn parse(table: toml::Table, ctx: &Ctx) -> Result<LightStriperConfig> {
        let k = LightStriperKeys::read(table, ctx)?;
        let mut c = LightStriperConfig::default();
        let (width, height) = (k.width.unwrap_or(320), k.height.unwrap_or(240));
        c.intrinsics = match (k.fx, k.hfov_deg) {
            (Some(_), Some(_)) => return Err(ctx.err("fx", "give `fx` or `hfov_deg`, not both")),
            (Some(fx), None) => Intrinsics::centred(width, height, fx),
            (None, h) => Intrinsics::from_hfov(width, height, h.unwrap_or(60.0)),
        };
        c.baseline_m = k.baseline_m.unwrap_or(c.baseline_m);
        c.stripe_pitch_deg = k.stripe_pitch_deg.unwrap_or(c.stripe_pitch_deg);
        c.sheet_mrad = k.sheet_mrad.unwrap_or(c.sheet_mrad);
        c.gain = k.gain.unwrap_or(c.gain);
        c.ambient = k.ambient.unwrap_or(c.ambient);
        c.read_noise = k.read_noise.unwrap_or(c.read_noise);
        c.threshold = k.threshold.unwrap_or(c.threshold);
        c.layers = k.layers.unwrap_or(c.layers);
        Ok(c)
    }

    /// Unit normal of the light plane in the body frame: the plane holds the body y axis and the
    /// direction pitched `stripe_pitch_deg` below x.
    pub fn plane_normal_body(&self) -> DVec3 {
        let a = self.stripe_pitch_deg.to_radians();
        DVec3::new(a.sin(), 0.0, a.cos())
    }
}

impl SensorConfig for LightStriperConfig {
    fn kind(&self) -> &'static str {
        "light_striper"
    }

    fn keys(&self) -> serde_json::Map<String, serde_json::Value> {
        LightStriperKeys {
            width: Some(self.intrinsics.width),
            height: Some(self.intrinsics.height),
            hfov_deg: None,
            fx: Some(self.intrinsics.fx),
            baseline_m: Some(self.baseline_m),
            stripe_pitch_deg: Some(self.stripe_pitch_deg),
            sheet_mrad: Some(self.sheet_mrad),
            gain: Some(self.gain),
            ambient: Some(self.ambient),
            read_noise: Some(self.read_noise),
            threshold: Some(self.threshold),
            layers: Some(self.layers),
        }
        .to_json()
    }

    fn derived(&self) -> serde_json::Value {
        let k = &self.intrinsics;
        serde_json::json!({
            "fy": k.fy, "cx": k.cx, "cy": k.cy,
            "projector": "above the camera (body +z)",
        })
    }

    fn outputs(&self) -> Vec<String> {
        ["image.png", "profile.csv", "profile.png"].iter().map(|s| s.to_string()).collect()
    }

    fn build(&self, engine: Engine) -> Result<Box<dyn Sensor>> {
        Ok(Box::new(LightStriper::new(engine, self.clone())?))
    }
}

/// A light striper with its passes and buffers.
pub struct LightStriper {
    cfg: LightStriperConfig,
    layout: BindLayout,
    passes: [Pass; 3],
    params: Buffer,
    casts: ProjectorCasts,
    image: Buffer,
    profile: Buffer,
}

/// One frame: the camera image and the stripe of every column.
#[derive(Debug, Clone)]
pub struct StripeFrame {
    /// Camera image.
    pub image: Vec<f32>,
    /// Per column: body-frame point and range (NaN: no stripe), row and peak.
    pub profile: Vec<GpuStripePoint>,
}

impl LightStriper {
    /// Builds the passes and buffers.
    pub fn new(engine: Engine, cfg: LightStriperConfig) -> Result<LightStriper> {
        let n = cfg.intrinsics.width as u64 * cfg.intrinsics.height as u64;
        use Binding::*;
        let layout =
            engine.layout("rangesim.light_striper", &[Uniform, ReadWrite, Read, Read, Read, ReadWrite, ReadWrite]);
        let module = engine.shader(&layout::SHADER);
        let p = |label: &'static str, entry: &str, cpu| engine.pass(label, &module, entry, &layout, cpu);
        Ok(LightStriper {
            passes: [
                p("rangesim.light_striper.rays", "make_rays", twin::make_rays),
                p("rangesim.light_striper.image", "shade", twin::shade),
                p("rangesim.light_striper.extract", "extract", twin::extract),
            ],
            layout,
            params: engine.uniform("rangesim.light_striper.params", std::mem::size_of::<GpuStriperParams>() as u64),
            casts: ProjectorCasts::new(
                engine,
                "rangesim.light_striper",
                cfg.intrinsics.width,
                cfg.intrinsics.height,
                cfg.layers,
            )?,
            image: engine.storage("rangesim.light_striper.image", n * 4),
            profile: engine.storage("rangesim.light_striper.profile", cfg.intrinsics.width as u64 * 32),
            cfg,
        })
    }

    fn params(&self, ctx: &FrameCtx) -> GpuStriperParams {
        let c = &self.cfg;
        let v = |d: DVec3| {
            let w = ctx.pose.rotation * d;
            [w.x as f32, w.y as f32, w.z as f32, 0.0]
        };
        let p3 = |p: DVec3| [p.x as f32, p.y as f32, p.z as f32, 0.0];
        let projector = ctx.pose.transform_point(DVec3::new(0.0, 0.0, c.baseline_m));
        let n = ctx.pose.rotation * c.plane_normal_body();
        GpuStriperParams {
            axis_x: v(DVec3::NEG_Y),
            axis_y: v(DVec3::NEG_Z),
            axis_z: v(DVec3::X),
            origin: p3(ctx.pose.translation),
            projector: p3(projector),
            plane: [n.x as f32, n.y as f32, n.z as f32, n.dot(projector) as f32],
            body_x: v(DVec3::X),
            body_y: v(DVec3::Y),
            body_z: v(DVec3::Z),
            intrinsics: c.intrinsics.gpu(),
            width: c.intrinsics.width,
            height: c.intrinsics.height,
            seed: (ctx.seed ^ (ctx.seed >> 32)) as u32,
            frame: ctx.frame,
            sheet_sigma: (c.sheet_mrad * 1e-3) as f32,
            gain: c.gain as f32,
            ambient: c.ambient as f32,
            read_noise: c.read_noise as f32,
            threshold: c.threshold as f32,
            sensor: ctx.sensor_index,
            _pad: [0; 2],
        }
    }

    /// Renders the camera image and extracts the stripe.
    pub fn render(&self, ctx: &FrameCtx) -> Result<StripeFrame> {
        let engine = ctx.engine;
        let n = self.cfg.intrinsics.width * self.cfg.intrinsics.height;
        let params = self.params(ctx);
        engine.write(&self.params, 0, bytemuck::bytes_of(&params));
        let bind =
            self.casts.bind(ctx, "rangesim.light_striper", &self.layout, &self.params, &[&self.image, &self.profile]);
        let [rays, shade, extract] = &self.passes;
        self.casts.run(ctx, &bind, rays, Some(glam::Vec3::from_slice(&params.projector[..3])))?;
        engine.dispatch(shade, &bind, n)?;
        engine.dispatch(extract, &bind, self.cfg.intrinsics.width)?;
        let image = bytemuck::pod_collect_to_vec(&engine.read_back(&self.image, 0, n as u64 * 4)?);
        let profile =
            bytemuck::pod_collect_to_vec(&engine.read_back(&self.profile, 0, self.cfg.intrinsics.width as u64 * 32)?);
        Ok(StripeFrame { image, profile })
    }
}

/// `profile.csv`: one row per image column, empty where the column saw no stripe.
fn profile_table(profile: &[GpuStripePoint]) -> Table {
    let seen = |p: &GpuStripePoint, v: f32| if p.point[3].is_finite() { v as f64 } else { f64::NAN };
    let column = |name, decimals, f: fn(&GpuStripePoint) -> f32| {
        Column::fixed(name, decimals, profile.iter().map(|p| seen(p, f(p))))
    };
    Table::csv(vec![
        Column::int("column", 0..profile.len() as i64),
        column("row", 3, |p| p.row[0]),
        column("x_m", 4, |p| p.point[0]),
        column("y_m", 4, |p| p.point[1]),
        column("z_m", 4, |p| p.point[2]),
        column("range_m", 4, |p| p.point[3]),
    ])
}

/// Size of the profile plot and its plot box (left, top, right, bottom edges), px.
const PROFILE_PX: [u32; 2] = [900, 450];
const PROFILE_BOX: [f64; 4] = [110.0, 40.0, 800.0, 380.0];
/// Colours of the profile plot: floor level, grid, joined profile, points.
const FLOOR: [u8; 3] = [0, 150, 60];
const GRID: [u8; 3] = [225, 225, 225];
const JOIN: [u8; 3] = [0, 90, 200];
const POINT: [u8; 3] = [200, 0, 0];

/// A profile point as a plot point: lateral position (body −y, so the picture's right is the
/// camera image's right) and world height z, m; none where the column has no stripe.
fn plot_point(p: &GpuStripePoint, pose: &Pose) -> Option<[f64; 2]> {
    let world = pose.transform_point(DVec3::new(p.point[0] as f64, p.point[1] as f64, p.point[2] as f64));
    p.point[3].is_finite().then_some([-(p.point[1] as f64), world.z])
}

/// Floor level of the profile plot: the rig's base at the frame time, where a ground robot
/// stands.
fn floor_z(ctx: &FrameCtx) -> f64 {
    ctx.trajectory.pose_at(ctx.time_s).translation.z
}

/// The world box (low and high corners) the profile plot shows: every point and the floor
/// level, with 5 % of the lateral span on each side and 15 % of the height span (at least
/// 2 cm) above and below.
fn profile_view(pts: &[[f64; 2]], floor_z: f64) -> ([f64; 2], [f64; 2]) {
    let init = ([f64::INFINITY, floor_z], [f64::NEG_INFINITY, floor_z]);
    let (lo, hi) =
        pts.iter().fold(init, |(lo, hi), p| ([lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])]));
    let (lo0, hi0) = if lo[0] < hi[0] { (lo[0], hi[0]) } else { (-1.0, 1.0) };
    let (dx, dz) = (0.05 * (hi0 - lo0), (0.15 * (hi[1] - lo[1])).max(0.02));
    ([lo0 - dx, lo[1] - dz], [hi0 + dx, hi[1] + dz])
}

/// The profile plot: world height z against lateral position, in metres, with the floor
/// level (the rig's base, `floor_z`) marked. Layout: 900 × 450 px, the plot box
/// ([`PROFILE_BOX`]) framed by axes with ticks and grid lines (heights to the centimetre when
/// the span is small), the points red, neighbours joined in blue unless the profile jumps
/// (2 cm or more), the floor a green line labelled "floor" in the right margin.
fn profile_plot(profile: &[GpuStripePoint], pose: &Pose, floor_z: f64) -> crate::product::ImageRgb8 {
    let at: Vec<Option<[f64; 2]>> = profile.iter().map(|p| plot_point(p, pose)).collect();
    let pts: Vec<[f64; 2]> = at.iter().flatten().copied().collect();
    let (lo, hi) = profile_view(&pts, floor_z);
    let [l, t, r, b] = PROFILE_BOX;
    let mut c = Canvas::fit(PROFILE_PX[0], PROFILE_PX[1], [255; 3], PROFILE_BOX, lo, hi);
    let (xt, xstep) = plot::ticks(lo[0], hi[0], 10);
    let (zt, zstep) = plot::ticks(lo[1], hi[1], 7);
    for &x in &xt {
        c.line([x, lo[1]], [x, hi[1]], GRID, 1);
    }
    for &z in &zt {
        c.line([lo[0], z], [hi[0], z], GRID, 1);
    }
    let floor_row = c.to_px([lo[0], floor_z])[1].round() as i64;
    c.fill(l as i64, floor_row - 1, (r - l) as u32, 3, FLOOR);
    c.text(r as i64 + 8, floor_row - 8, "floor", FLOOR, 2);
    for pair in at.windows(2) {
        if let [Some(a), Some(b)] = *pair {
            if (a[1] - b[1]).abs() < 0.02 {
                c.line(a, b, JOIN, 2);
            }
        }
    }
    for p in &pts {
        c.disc(*p, 1.5, POINT);
    }
    // Axes, ticks and labels over the white margins.
    let black = [0; 3];
    c.fill(l as i64, b as i64, (r - l) as u32 + 1, 1, black);
    c.fill(l as i64, t as i64, 1, (b - t) as u32, black);
    for &x in &xt {
        let px = c.to_px([x, lo[1]])[0].round() as i64;
        let label = plot::tick_label(x, xstep);
        c.fill(px, b as i64, 1, 6, black);
        c.text(px - Canvas::text_width(&label, 2) as i64 / 2, b as i64 + 10, &label, black, 2);
    }
    for &z in &zt {
        let py = c.to_px([lo[0], z])[1].round() as i64;
        let label = plot::tick_label(z, zstep);
        c.fill(l as i64 - 6, py, 6, 1, black);
        c.text(l as i64 - 10 - Canvas::text_width(&label, 2) as i64, py - 8, &label, black, 2);
    }
    c.text(l as i64, 12, "height z, m", black, 2);
    let x_title = "lateral position, m (right +)";
    c.text((l + r) as i64 / 2 - Canvas::text_width(x_title, 2) as i64 / 2, b as i64 + 40, x_title, black, 2);
    if pts.is_empty() {
        c.text(l as i64 + 20, t as i64 + 20, "no stripe seen", POINT, 2);
    }
    c.into_image()
}

impl Sensor for LightStriper {
    fn capture(&mut self, ctx: &FrameCtx) -> Result<Capture> {
        let f = self.render(ctx)?;
        let img = ImageF32 {
            width: self.cfg.intrinsics.width,
            height: self.cfg.intrinsics.height,
            channels: 1,
            data: f.image,
        };
        let mut topics = Vec::new();
        if ctx.bag {
            let points = f.profile.iter().map(|p| [p.point[0], p.point[1], p.point[2]]).collect();
            topics.push(Topic::Xyz { topic: "profile", frame: "", points });
        }
        let products = vec![
            Product::Png16 { kind: "image".into(), image: png::to_u16_scaled(&img, 65535.0) },
            Product::Table { kind: "profile".into(), table: profile_table(&f.profile) },
            Product::PngRgb { kind: "profile".into(), image: profile_plot(&f.profile, &ctx.pose, floor_z(ctx)) },
        ];
        Ok(Capture { products, topics, ..Capture::default() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sensor 0.8 m above the floor (body z = −0.8 is the floor) sees lateral positions
    /// −0.5..0.5 m with a 10 cm step at 0.1..0.2 m, and one column without a stripe. The view
    /// is lateral −0.55..0.55 (5 %) and z −0.02..0.12 (15 % of 0.1 m is under 2 cm), so in the
    /// box of columns 110..800 and rows 40..380 the floor z = 0 is row 40 + 0.12/0.14 · 340 ≈
    /// 331.4, the step z = 0.1 row ≈ 88.6, and lateral 0.15 column 110 + 0.7/1.1 · 690 ≈ 549.1.
    #[test]
    fn floor_line_and_step_sit_at_their_heights() {
        let pose = Pose { translation: DVec3::new(0.0, 0.0, 0.8), rotation: glam::DQuat::IDENTITY };
        let mut profile: Vec<GpuStripePoint> = (0..=100)
            .map(|i| {
                let y = 0.5 - 0.01 * i as f32;
                let z = if (-0.2..=-0.1).contains(&y) { -0.7 } else { -0.8 };
                GpuStripePoint { point: [1.0, y, z, 1.3], row: [0.0; 4] }
            })
            .collect();
        profile.push(GpuStripePoint { point: [f32::NAN; 4], row: [f32::NAN; 4] });
        let img = profile_plot(&profile, &pose, 0.0);
        assert_eq!((img.width, img.height), (PROFILE_PX[0], PROFILE_PX[1]));
        let px = |x: u32, y: u32| {
            let i = 3 * (y * img.width + x) as usize;
            [img.data[i], img.data[i + 1], img.data[i + 2]]
        };
        // Under the step there is no floor data, so the floor line shows there.
        assert_eq!(px(549, 331), FLOOR, "floor line at the row of z = 0");
        assert_ne!(px(549, 326), FLOOR);
        assert_ne!(px(549, 336), FLOOR);
        assert_eq!(px(549, 89), POINT, "step point at the row of z = 0.1");
        assert!((800..900).any(|x| (323..340).any(|y| px(x, y) == FLOOR)), "\"floor\" in the right margin");
    }
}

/// The scene file's `kind = "light_striper"`.
pub const KIND: crate::sensor::plugin::Kind = crate::sensor::plugin::Kind {
    name: "light_striper",
    parse: |table, ctx| Ok(Box::new(LightStriperConfig::parse(table, ctx)?)),
    keys: &LightStriperKeys::TABLE,
    shaders: &[&layout::SHADER, &crate::sensor::shared::projector::layout::SHADER],
};
