//! Light striper: a laser projector above a camera casts sheets of light; the camera image of
//! each stripe gives, column by column, where the sheet meets the scene (triangulation), and the
//! verdict says where the profile is `flat`, lifted by an `obstacle`, dropped into a `hole`, or
//! missing (`gap`: a hole deeper than the camera sees into, or a dark surface). The lecture's
//! projector draws "a colored line (or stripe), grid, or pattern of dots"; here:
//!
//! - `pattern = "line"`: one sheet, pitched `stripe_pitch_deg` below the body x axis;
//! - `"lines"`: `stripes` parallel sheets `stripe_spacing_deg` apart, centred on that pitch;
//!   stripe 0 is the least pitched (the farthest, highest in the image);
//! - `"grid"`: those and `columns` crossing sheets `column_spacing_deg` apart, each holding the
//!   central stripe's normal (the projector's up) and turned about it; column 0 is at the
//!   image's left. A crossing sheet holds the baseline's direction nearly (the projector is
//!   straight above the camera), so its own points are triangulated only where the camera ray
//!   meets it at 1° or more; the grid's 3-D points are its crossings with the stripes, found in
//!   the image and triangulated with the stripe (`crossings.csv`).
//!
//! **Finding a stripe.** Every sheet keeps its index through the image: a sheet can only appear
//! in its band, the pixels of an image column (a row, for a crossing sheet) where its plane lies
//! at a depth along the camera's axis within `depth_m`. Bands of neighbouring sheets must not
//! overlap, or a peak could belong to either: such a pattern is refused, with the overlap named.
//! In its band the stripe is the highest score; its background is the mean score 5 and 6 pixels
//! to either side; it is found when it stands `threshold` above that, and its sub-pixel position
//! is the centroid of the score over the background on the pixels within 2 of the peak, down to
//! where the score rises again (so a second peak close by, the other side of an edge, does not
//! pull it).
//!
//! **Colour.** Without `color` the camera is monochrome and the score is the brightness. With a
//! laser `color = [r, g, b]` (a 650 nm line: `[1, 0, 0]`) the camera is RGB and the stripe is
//! found by its colour, as a real striper finds it: the score is the pixel's colour excess along
//! the laser's colour, w·c / (c_r + c_g + c_b + ε), with w = l − λ(1 − l), λ = Σl / Σ(1 − l),
//! scaled so that the pure laser colour scores 1; a grey surface under white light scores 0 and
//! ε = 9 × `read_noise` keeps dark pixels from scoring by their noise. The scene's colours
//! (`[material."X"] color`, the glTF base colour, MTL `Kd`) under the white `ambient` light make
//! the background: a red line on a red wall stands out far less than on a white one (on a wall
//! of albedo (0.8, 0.1, 0.1) it scores 0.7 before the stripe adds anything, and the stripe can
//! add at most 0.3), so it is found less often, and a grey laser is refused (it has no colour
//! to be found by).
//!
//! **The image.** Per pixel, the albedo (ρ·tex monochrome, the colour × tex in RGB) times the
//! ambient light (through the panes the camera looks through) plus each sheet's light: `gain` ×
//! cos θ / d² × a Gaussian across the sheet of σ the laser's divergence (`sheet_mrad` × d)
//! combined with the pixel's footprint, × the laser's colour, × T² of the panes on both paths;
//! plus read noise. The camera path and the path to the projector continue through transmissive
//! surfaces for up to `layers` surfaces ([`ProjectorCasts`]). All per-pixel, per-line and
//! per-crossing work runs in WGSL (`light_striper.wgsl`, `rangesim.light_striper.*`) with its
//! Rust twin (`twin.rs`); the verdict ([`verdict`]) runs on the profile.
//!
//! | key | unit | default | allowed | meaning |
//! |---|---|---|---|---|
//! | `width` | px | 320 | 16 to 4096 | camera image width |
//! | `height` | px | 240 | 16 to 4096 | camera image height |
//! | `hfov_deg` | ° | 60 | > 0 and < 180 | camera's horizontal field of view (not with `fx`) |
//! | `fx` | px | from `hfov_deg` | 0.001 to 1000000 | camera's focal length, fx = fy (not with `hfov_deg`) |
//! | `baseline_m` | m | 0.1 | > 0 and ≤ 2 | the projector's height above the camera (body +z) |
//! | `pattern` | – | `line` | `line`, `lines`, `grid` | one sheet, parallel sheets, or parallel and crossing sheets |
//! | `stripe_pitch_deg` | ° | 30 | -89 to 89 | the (central) stripe's tilt below the body x axis |
//! | `stripes` | – | 1 (`line`), 3 | 1 to 16 | parallel sheets; more than one not with `line` |
//! | `stripe_spacing_deg` | ° | 10 | > 0 and ≤ 45 | angle between neighbouring stripes; not with `line` |
//! | `columns` | – | 3 | 1 to 16 | the grid's crossing sheets; only with `grid` |
//! | `column_spacing_deg` | ° | 10 | > 0 and ≤ 45 | angle between neighbouring crossing sheets; only with `grid` |
//! | `color` | – | none: a monochrome camera | 3 numbers, each 0 to 1 | the laser's colour `[r, g, b]` as the RGB camera sees it, not grey |
//! | `depth_m` | m | `[0.05, 100]` (`line`), `[0.5, 2]` | 2 numbers, each 0.01 to 1000 | working depth along the camera's axis (near < far), where stripes are looked for |
//! | `sheet_mrad` | mrad | 1 | 0 to 100 | σ of the light sheet across its plane |
//! | `gain` | – | 1 | 0 to 1000000 | stripe brightness on a white surface facing it at 1 m |
//! | `ambient` | – | 0.01 | 0 to 1000 | white ambient light: a white surface shows this much |
//! | `read_noise` | – | 0.003 | 0 to 10 | σ of the Gaussian read noise of each pixel and channel |
//! | `threshold` | – | 0.05 | 0 to 1000000 | least contrast of a stripe over its background (brightness, or colour score) |
//! | `min_height_m` | m | 0.03 | > 0 and ≤ 10 | the verdict's least obstacle height above the floor |
//! | `min_depth_m` | m | 0.03 | > 0 and ≤ 10 | the verdict's least hole depth below the floor |
//! | `min_run_px` | px | 3 | 1 to 1000 | runs of fewer columns join their neighbours |
//! | `floor_inlier_m` | m | 0.01 | > 0 and ≤ 1 | RANSAC inlier distance of the floor plane |
//! | `layers` | – | 3 | 1 to 3 | surfaces per path, glass included (a slab pane is two); 1: stops at the first |
//!
//! Files per frame: `image.png` (16-bit grey; an RGB camera's: 8-bit sRGB, with the linear
//! colour in `image.exr`), `profile.csv` (per stripe
//! and column, then per crossing sheet and row: the sub-pixel image position, x y z in the
//! sensor body frame, range, contrast, height above the fitted floor, segment and class; empty
//! fields where nothing was found), `segments.csv` and `floor.csv` (the verdict),
//! `crossings.csv` (grids) and `profile.png` (each stripe's height above the floor, coloured by
//! segment). The bag has the profile as a PointCloud2 with `stripe`, `segment` and `class`
//! fields.

pub mod layout;
pub mod plot;
pub mod twin;
pub mod verdict;

use glam::DVec3;

use crate::engine::Binding;
use crate::engine::{BindLayout, Buffer, Engine, Pass};
use crate::error::Result;
use crate::keys::table::{above, between, int, key_table, num, numbers, Allowed, KeyValue};
use crate::keys::Ctx;
use crate::output::png;
use crate::pose::Pose;
use crate::product::table::{Column, Table};
use crate::product::{ImageF32, ImageRgb8, Intrinsics, Product, Topic};
use crate::sensor::light_striper::layout::{GpuStripePoint, GpuStriperParams};
use crate::sensor::light_striper::verdict::{Verdict, VerdictParams};
use crate::sensor::plugin::{Capture, FrameCtx, Sensor, SensorConfig};
use crate::sensor::shared::projector::{ProjectorCasts, MAX_LAYERS};

/// Most stripes, and most crossing sheets, of a pattern.
pub const MAX_SHEETS: u32 = 16;

/// The least angle between a camera ray and the sheet it is triangulated with, degrees.
pub const MIN_TRIANGULATION_DEG: f64 = 1.0;

key_table! {
    /// The light striper's keys (`kind = "light_striper"`).
    pub struct LightStriperKeys("light_striper") {
        width: u32, "px", "320", int(16, 4096), "camera image width";
        height: u32, "px", "240", int(16, 4096), "camera image height";
        hfov_deg: f64, "°", "60", between(0.0, 180.0), "camera's horizontal field of view (not with `fx`)";
        fx: f64, "px", "from `hfov_deg`", num(1e-3, 1e6), "camera's focal length, fx = fy (not with `hfov_deg`)";
        baseline_m: f64, "m", "0.1", above(0.0, 2.0), "the projector's height above the camera (body +z)";
        pattern: Pattern, "–", "`line`", Allowed::Choice(&["line", "lines", "grid"]), "one sheet, parallel sheets, or parallel and crossing sheets";
        stripe_pitch_deg: f64, "°", "30", num(-89.0, 89.0), "the (central) stripe's tilt below the body x axis";
        stripes: u32, "–", "1 (`line`), 3", int(1, MAX_SHEETS as i64), "parallel sheets; more than one not with `line`";
        stripe_spacing_deg: f64, "°", "10", above(0.0, 45.0), "angle between neighbouring stripes; not with `line`";
        columns: u32, "–", "3", int(1, MAX_SHEETS as i64), "the grid's crossing sheets; only with `grid`";
        column_spacing_deg: f64, "°", "10", above(0.0, 45.0), "angle between neighbouring crossing sheets; only with `grid`";
        color: [f64; 3], "–", "none: a monochrome camera", numbers(0.0, 1.0, 3, 3), "the laser's colour `[r, g, b]` as the RGB camera sees it, not grey";
        depth_m: [f64; 2], "m", "`[0.05, 100]` (`line`), `[0.5, 2]`", numbers(0.01, 1000.0, 2, 2), "working depth along the camera's axis (near < far), where stripes are looked for";
        sheet_mrad: f64, "mrad", "1", num(0.0, 100.0), "σ of the light sheet across its plane";
        gain: f64, "–", "1", num(0.0, 1e6), "stripe brightness on a white surface facing it at 1 m";
        ambient: f64, "–", "0.01", num(0.0, 1e3), "white ambient light: a white surface shows this much";
        read_noise: f64, "–", "0.003", num(0.0, 10.0), "σ of the Gaussian read noise of each pixel and channel";
        threshold: f64, "–", "0.05", num(0.0, 1e6), "least contrast of a stripe over its background (brightness, or colour score)";
        min_height_m: f64, "m", "0.03", above(0.0, 10.0), "the verdict's least obstacle height above the floor";
        min_depth_m: f64, "m", "0.03", above(0.0, 10.0), "the verdict's least hole depth below the floor";
        min_run_px: u32, "px", "3", int(1, 1000), "runs of fewer columns join their neighbours";
        floor_inlier_m: f64, "m", "0.01", above(0.0, 1.0), "RANSAC inlier distance of the floor plane";
        layers: u32, "–", "3", int(1, MAX_LAYERS as i64),
            "surfaces per path, glass included (a slab pane is two); 1: stops at the first";
    }
}

/// What the projector draws (`pattern`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Pattern {
    /// One sheet.
    Line,
    /// Parallel sheets.
    Lines,
    /// Parallel and crossing sheets.
    Grid,
}

impl KeyValue for Pattern {}

impl Pattern {
    fn name(self) -> &'static str {
        match self {
            Pattern::Line => "line",
            Pattern::Lines => "lines",
            Pattern::Grid => "grid",
        }
    }
}

/// Validated light-striper parameters (see the module doc).
#[derive(Debug, Clone, PartialEq)]
#[allow(missing_docs)]
pub struct LightStriperConfig {
    /// The camera's pinhole model: square pixels, the principal point at the image centre.
    pub intrinsics: Intrinsics,
    pub baseline_m: f64,
    pub pattern: Pattern,
    pub stripe_pitch_deg: f64,
    pub stripes: u32,
    pub stripe_spacing_deg: f64,
    /// Crossing sheets (0 unless a grid).
    pub columns: u32,
    pub column_spacing_deg: f64,
    /// The laser's colour; none: a monochrome camera.
    pub color: Option<[f64; 3]>,
    pub depth_m: [f64; 2],
    pub sheet_mrad: f64,
    pub gain: f64,
    pub ambient: f64,
    pub read_noise: f64,
    pub threshold: f64,
    pub verdict: VerdictParams,
    pub layers: u32,
}

impl Default for LightStriperConfig {
    fn default() -> Self {
        LightStriperConfig {
            intrinsics: Intrinsics::from_hfov(320, 240, 60.0),
            baseline_m: 0.1,
            pattern: Pattern::Line,
            stripe_pitch_deg: 30.0,
            stripes: 1,
            stripe_spacing_deg: 10.0,
            columns: 0,
            column_spacing_deg: 10.0,
            color: None,
            depth_m: [0.05, 100.0],
            sheet_mrad: 1.0,
            gain: 1.0,
            ambient: 0.01,
            read_noise: 0.003,
            threshold: 0.05,
            verdict: VerdictParams::default(),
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
        c.pattern = k.pattern.unwrap_or(Pattern::Line);
        let pattern = c.pattern.name();
        match c.pattern {
            Pattern::Line => {
                if k.stripes.is_some_and(|n| n != 1) {
                    return Err(ctx.err("stripes", "`pattern = \"line\"` has one stripe; use `pattern = \"lines\"`"));
                }
                if k.stripe_spacing_deg.is_some() {
                    return Err(ctx.err("stripe_spacing_deg", "only with `pattern = \"lines\"` or `\"grid\"`"));
                }
            }
            Pattern::Lines | Pattern::Grid => {
                c.stripes = k.stripes.unwrap_or(3);
                c.depth_m = [0.5, 2.0];
            }
        }
        if c.pattern == Pattern::Grid {
            c.columns = k.columns.unwrap_or(3);
        } else {
            for (key, given) in
                [("columns", k.columns.is_some()), ("column_spacing_deg", k.column_spacing_deg.is_some())]
            {
                if given {
                    return Err(ctx.err(key, format!("only with `pattern = \"grid\"`, not `{pattern}`")));
                }
            }
        }
        c.stripe_pitch_deg = k.stripe_pitch_deg.unwrap_or(c.stripe_pitch_deg);
        c.stripe_spacing_deg = k.stripe_spacing_deg.unwrap_or(c.stripe_spacing_deg);
        c.column_spacing_deg = k.column_spacing_deg.unwrap_or(c.column_spacing_deg);
        if let Some(l) = k.color {
            if l[0] == l[1] && l[1] == l[2] {
                return Err(ctx.err(
                    "color",
                    "a grey laser has no colour to be found by; give a coloured one (650 nm red: [1, 0, 0]) or leave \
                     `color` out for a monochrome camera",
                ));
            }
            c.color = Some(l);
        }
        if let Some(d) = k.depth_m {
            if d[0] >= d[1] {
                return Err(ctx.err("depth_m", format!("near ({}) must be less than far ({})", d[0], d[1])));
            }
            c.depth_m = d;
        }
        c.sheet_mrad = k.sheet_mrad.unwrap_or(c.sheet_mrad);
        c.gain = k.gain.unwrap_or(c.gain);
        c.ambient = k.ambient.unwrap_or(c.ambient);
        c.read_noise = k.read_noise.unwrap_or(c.read_noise);
        c.threshold = k.threshold.unwrap_or(c.threshold);
        let v = &mut c.verdict;
        v.min_height_m = k.min_height_m.unwrap_or(v.min_height_m);
        v.min_depth_m = k.min_depth_m.unwrap_or(v.min_depth_m);
        v.min_run = k.min_run_px.map_or(v.min_run, |n| n as usize);
        v.floor_inlier_m = k.floor_inlier_m.unwrap_or(v.floor_inlier_m);
        c.layers = k.layers.unwrap_or(c.layers);
        c.check_sheets().map_err(|(key, message)| ctx.err(key, message))?;
        Ok(c)
    }

    /// Each stripe's tilt below the body x axis, degrees, stripe 0 the least.
    pub fn stripe_pitches_deg(&self) -> Vec<f64> {
        let mid = (self.stripes as f64 - 1.0) / 2.0;
        (0..self.stripes).map(|k| self.stripe_pitch_deg + (k as f64 - mid) * self.stripe_spacing_deg).collect()
    }

    /// Each crossing sheet's turn about the projector's up, degrees, column 0 (the image's
    /// left, body +y) the most.
    pub fn column_yaws_deg(&self) -> Vec<f64> {
        let mid = (self.columns as f64 - 1.0) / 2.0;
        (0..self.columns).map(|j| (mid - j as f64) * self.column_spacing_deg).collect()
    }

    /// Unit normal of the (central) stripe's plane in the body frame: the plane holds the body
    /// y axis and the direction pitched `stripe_pitch_deg` below x.
    pub fn plane_normal_body(&self) -> DVec3 {
        let a = self.stripe_pitch_deg.to_radians();
        DVec3::new(a.sin(), 0.0, a.cos())
    }

    /// Every sheet's unit normal in the body frame: the stripes', then the crossing sheets'.
    /// All planes pass through the projector, (0, 0, `baseline_m`).
    pub fn sheet_normals_body(&self) -> Vec<DVec3> {
        let stripes = self.stripe_pitches_deg().into_iter().map(|p| {
            let a = p.to_radians();
            DVec3::new(a.sin(), 0.0, a.cos())
        });
        let c = self.stripe_pitch_deg.to_radians();
        let forward = DVec3::new(c.cos(), 0.0, -c.sin());
        let columns = self.column_yaws_deg().into_iter().map(move |y| {
            let t = y.to_radians();
            DVec3::Y * t.cos() - forward * t.sin()
        });
        stripes.chain(columns).collect()
    }

    /// Refuses sheets that fold over each other: a stripe pitched beyond ±89°, a crossing sheet
    /// turned beyond ±80°, or two sheets whose bands (see the module doc) share a pixel of an
    /// image line. The error is (key, what is wrong and what would do).
    pub fn check_sheets(&self) -> std::result::Result<(), (&'static str, String)> {
        let pitches = self.stripe_pitches_deg();
        if let Some(p) = pitches.iter().find(|p| p.abs() > 89.0) {
            return Err((
                "stripe_spacing_deg",
                format!(
                    "{} stripes {}° apart about {}° put a stripe at {p}°, beyond ±89°: it folds over the others",
                    self.stripes, self.stripe_spacing_deg, self.stripe_pitch_deg
                ),
            ));
        }
        if let Some(y) = self.column_yaws_deg().iter().find(|y| y.abs() > 80.0) {
            return Err((
                "column_spacing_deg",
                format!("{} crossing sheets {}° apart reach {y}°, beyond ±80°", self.columns, self.column_spacing_deg),
            ));
        }
        let lsp = self.params_at(&Pose::default(), 0, 0, 0);
        let planes = self.planes_at(&Pose::default());
        let groups = [
            (0..self.stripes as usize, false, "stripe_spacing_deg"),
            (self.stripes as usize..planes.len(), true, "column_spacing_deg"),
        ];
        for (range, across, key) in groups {
            let lines = if across { lsp.height } else { lsp.width };
            for a in range.clone() {
                for b in a + 1..range.end {
                    for line in 0..lines {
                        let (p, q) =
                            (twin::band(&lsp, planes[a], line, across), twin::band(&lsp, planes[b], line, across));
                        if p.0 <= p.1 && q.0 <= q.1 && p.0 <= q.1 && q.0 <= p.1 {
                            let (what, i, j) = if across {
                                ("crossing sheets", a - self.stripes as usize, b - self.stripes as usize)
                            } else {
                                ("stripes", a, b)
                            };
                            let (along, at) = if across { ("columns", "row") } else { ("rows", "column") };
                            return Err((
                                key,
                                format!(
                                    "{what} {i} and {j} fold over each other: at depths {}–{} m they can both be in \
                                     {along} {}–{} of image {at} {line}, so a stripe there could be either; space them \
                                     wider, lengthen `baseline_m` or narrow `depth_m`",
                                    self.depth_m[0],
                                    self.depth_m[1],
                                    p.0.max(q.0),
                                    p.1.min(q.1)
                                ),
                            ));
                        }
                    }
                }
            }
        }
        Ok(())
    }

    /// Every sheet's plane in the world for a sensor at `pose`: unit normal, w = n·projector.
    fn planes_at(&self, pose: &Pose) -> Vec<[f32; 4]> {
        let projector = pose.transform_point(DVec3::new(0.0, 0.0, self.baseline_m));
        self.sheet_normals_body()
            .into_iter()
            .map(|n| {
                let n = pose.rotation * n;
                [n.x as f32, n.y as f32, n.z as f32, n.dot(projector) as f32]
            })
            .collect()
    }

    /// The passes' parameters for a sensor at `pose`.
    fn params_at(&self, pose: &Pose, seed: u64, frame: u32, sensor: u32) -> GpuStriperParams {
        let v = |d: DVec3| {
            let w = pose.rotation * d;
            [w.x as f32, w.y as f32, w.z as f32, 0.0]
        };
        let p3 = |p: DVec3| [p.x as f32, p.y as f32, p.z as f32, 0.0];
        let projector = pose.transform_point(DVec3::new(0.0, 0.0, self.baseline_m));
        let (laser, weights) = match self.color {
            Some(l) => {
                let l = DVec3::from(l);
                let lambda = l.element_sum() / (DVec3::ONE - l).element_sum();
                let w = l - lambda * (DVec3::ONE - l);
                let pure = l.dot(w) / l.element_sum();
                let w = w / pure;
                (
                    [l.x as f32, l.y as f32, l.z as f32, 0.0],
                    [w.x as f32, w.y as f32, w.z as f32, (9.0 * self.read_noise + 1e-6) as f32],
                )
            }
            None => ([1.0, 1.0, 1.0, 0.0], [1.0, 0.0, 0.0, 0.0]),
        };
        GpuStriperParams {
            axis_x: v(DVec3::NEG_Y),
            axis_y: v(DVec3::NEG_Z),
            axis_z: v(DVec3::X),
            origin: p3(pose.translation),
            projector: p3(projector),
            body_x: v(DVec3::X),
            body_y: v(DVec3::Y),
            body_z: v(DVec3::Z),
            intrinsics: self.intrinsics.gpu(),
            laser,
            weights,
            depth: [
                self.depth_m[0] as f32,
                self.depth_m[1] as f32,
                MIN_TRIANGULATION_DEG.to_radians().sin() as f32,
                0.0,
            ],
            width: self.intrinsics.width,
            height: self.intrinsics.height,
            seed: (seed ^ (seed >> 32)) as u32,
            frame,
            sheet_sigma: (self.sheet_mrad * 1e-3) as f32,
            gain: self.gain as f32,
            ambient: self.ambient as f32,
            read_noise: self.read_noise as f32,
            threshold: self.threshold as f32,
            sensor,
            stripes: self.stripes,
            columns: self.columns,
            rgb: self.color.is_some() as u32,
            _pad: [0; 3],
        }
    }

    /// Entries of the profile: stripes × width, then crossing sheets × height.
    pub fn profile_len(&self) -> u32 {
        self.stripes * self.intrinsics.width + self.columns * self.intrinsics.height
    }

    /// Profile entry `e`'s sheet (stripes first, then the crossing sheets) and image line (a
    /// stripe's column, a crossing sheet's row).
    pub fn entry(&self, e: usize) -> (usize, usize) {
        let (w, h, stripes) = (self.intrinsics.width as usize, self.intrinsics.height as usize, self.stripes as usize);
        if e < stripes * w {
            (e / w, e % w)
        } else {
            (stripes + (e - stripes * w) / h, (e - stripes * w) % h)
        }
    }
}

impl SensorConfig for LightStriperConfig {
    fn kind(&self) -> &'static str {
        "light_striper"
    }

    fn keys(&self) -> serde_json::Map<String, serde_json::Value> {
        let grid = self.pattern == Pattern::Grid;
        let several = self.pattern != Pattern::Line;
        LightStriperKeys {
            width: Some(self.intrinsics.width),
            height: Some(self.intrinsics.height),
            hfov_deg: None,
            fx: Some(self.intrinsics.fx),
            baseline_m: Some(self.baseline_m),
            pattern: Some(self.pattern),
            stripe_pitch_deg: Some(self.stripe_pitch_deg),
            stripes: Some(self.stripes),
            stripe_spacing_deg: several.then_some(self.stripe_spacing_deg),
            columns: grid.then_some(self.columns),
            column_spacing_deg: grid.then_some(self.column_spacing_deg),
            color: self.color,
            depth_m: Some(self.depth_m),
            sheet_mrad: Some(self.sheet_mrad),
            gain: Some(self.gain),
            ambient: Some(self.ambient),
            read_noise: Some(self.read_noise),
            threshold: Some(self.threshold),
            min_height_m: Some(self.verdict.min_height_m),
            min_depth_m: Some(self.verdict.min_depth_m),
            min_run_px: Some(self.verdict.min_run as u32),
            floor_inlier_m: Some(self.verdict.floor_inlier_m),
            layers: Some(self.layers),
        }
        .to_json()
    }

    fn derived(&self) -> serde_json::Value {
        let k = &self.intrinsics;
        serde_json::json!({
            "fy": k.fy, "cx": k.cx, "cy": k.cy,
            "projector": "above the camera (body +z)",
            "stripe_pitches_deg": self.stripe_pitches_deg(),
            "column_yaws_deg": self.column_yaws_deg(),
            "camera": if self.color.is_some() { "rgb" } else { "monochrome" },
        })
    }

    fn outputs(&self) -> Vec<String> {
        let mut out = if self.color.is_some() { vec!["image.exr", "image.png"] } else { vec!["image.png"] };
        out.extend(["profile.csv", "segments.csv", "floor.csv"]);
        if self.columns > 0 {
            out.push("crossings.csv");
        }
        out.push("profile.png");
        out.iter().map(|s| s.to_string()).collect()
    }

    fn build(&self, engine: Engine) -> Result<Box<dyn Sensor>> {
        Ok(Box::new(LightStriper::new(engine, self.clone())?))
    }
}

/// A light striper with its passes and buffers.
pub struct LightStriper {
    cfg: LightStriperConfig,
    layout: BindLayout,
    passes: [Pass; 4],
    params: Buffer,
    casts: ProjectorCasts,
    image: Buffer,
    profile: Buffer,
    planes: Buffer,
    crossings: Buffer,
}

/// One frame: the camera image, every stripe's profile and the grid's crossings.
#[derive(Debug, Clone)]
pub struct StripeFrame {
    /// Camera image: red, green, blue (a monochrome camera: its brightness thrice) and the
    /// detection score, per pixel.
    pub image: Vec<[f32; 4]>,
    /// Per stripe and column (`stripe · width + column`), then per crossing sheet and row.
    pub profile: Vec<GpuStripePoint>,
    /// Per stripe and crossing sheet (`stripe · columns + column`).
    pub crossings: Vec<GpuStripePoint>,
}

const POINT_BYTES: u64 = std::mem::size_of::<GpuStripePoint>() as u64;

impl LightStriper {
    /// Builds the passes and buffers.
    pub fn new(engine: Engine, cfg: LightStriperConfig) -> Result<LightStriper> {
        let n = cfg.intrinsics.width as u64 * cfg.intrinsics.height as u64;
        use Binding::*;
        let layout = engine.layout(
            "rangesim.light_striper",
            &[Uniform, ReadWrite, Read, Read, Read, ReadWrite, ReadWrite, Read, ReadWrite, Read, Read, Read],
        );
        let module = engine.shader(&layout::SHADER);
        let p = |label: &'static str, entry: &str, cpu| engine.pass(label, &module, entry, &layout, cpu);
        let sheets = (cfg.stripes + cfg.columns) as u64;
        Ok(LightStriper {
            passes: [
                p("rangesim.light_striper.rays", "make_rays", twin::make_rays),
                p("rangesim.light_striper.image", "shade", twin::shade),
                p("rangesim.light_striper.extract", "extract", twin::extract),
                p("rangesim.light_striper.cross", "cross", twin::cross),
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
            image: engine.storage("rangesim.light_striper.image", n * 16),
            profile: engine.storage("rangesim.light_striper.profile", cfg.profile_len() as u64 * POINT_BYTES),
            planes: engine.storage("rangesim.light_striper.planes", sheets * 16),
            crossings: engine
                .storage("rangesim.light_striper.crossings", (cfg.stripes * cfg.columns).max(1) as u64 * POINT_BYTES),
            cfg,
        })
    }

    /// Renders the camera image and extracts the stripes and crossings.
    pub fn render(&self, ctx: &FrameCtx) -> Result<StripeFrame> {
        let engine = ctx.engine;
        let c = &self.cfg;
        let n = c.intrinsics.width * c.intrinsics.height;
        let params = c.params_at(&ctx.pose, ctx.seed, ctx.frame, ctx.sensor_index);
        engine.write(&self.params, 0, bytemuck::bytes_of(&params));
        engine.write(&self.planes, 0, bytemuck::cast_slice(&c.planes_at(&ctx.pose)));
        let scene = ctx.scene;
        let bind = self.casts.bind(
            ctx,
            "rangesim.light_striper",
            &self.layout,
            &self.params,
            &[
                &self.image,
                &self.profile,
                &self.planes,
                &self.crossings,
                &scene.textures,
                &scene.texels,
                &scene.prim_uv,
            ],
        );
        let [rays, shade, extract, cross] = &self.passes;
        self.casts.run(ctx, &bind, rays, Some(glam::Vec3::from_slice(&params.projector[..3])))?;
        engine.dispatch(shade, &bind, n)?;
        engine.dispatch(extract, &bind, c.profile_len())?;
        let crossings = c.stripes * c.columns;
        if crossings > 0 {
            engine.dispatch(cross, &bind, crossings)?;
        }
        let image = bytemuck::pod_collect_to_vec(&engine.read_back(&self.image, 0, n as u64 * 16)?);
        let profile =
            bytemuck::pod_collect_to_vec(&engine.read_back(&self.profile, 0, c.profile_len() as u64 * POINT_BYTES)?);
        let crossings = if crossings > 0 {
            bytemuck::pod_collect_to_vec(&engine.read_back(&self.crossings, 0, crossings as u64 * POINT_BYTES)?)
        } else {
            Vec::new()
        };
        Ok(StripeFrame { image, profile, crossings })
    }

    /// Each stripe's body-frame points per column (NaN where none), as the verdict takes them.
    pub fn stripe_points(&self, f: &StripeFrame) -> Vec<Vec<DVec3>> {
        let w = self.cfg.intrinsics.width as usize;
        (0..self.cfg.stripes as usize).map(|k| f.profile[k * w..(k + 1) * w].iter().map(body_point).collect()).collect()
    }

    /// The verdict on a frame taken at `pose` (the sensor's world pose): the floor by RANSAC,
    /// each stripe's segments.
    pub fn judge(&self, f: &StripeFrame, pose: &Pose, seed: u32) -> Result<Verdict> {
        let normals = self.cfg.sheet_normals_body();
        let up = pose.rotation.inverse() * DVec3::Z;
        verdict::judge(&self.stripe_points(f), &normals[..self.cfg.stripes as usize], up, &self.cfg.verdict, seed)
    }
}

/// A profile entry's body-frame point; NaN where none.
fn body_point(p: &GpuStripePoint) -> DVec3 {
    if p.seen() {
        DVec3::new(p.point[0] as f64, p.point[1] as f64, p.point[2] as f64)
    } else {
        DVec3::NAN
    }
}

/// The value `v` of a found entry, NaN otherwise.
fn if_found(p: &GpuStripePoint, v: f32) -> f64 {
    if p.found == 1 {
        v as f64
    } else {
        f64::NAN
    }
}

/// The verdict on profile entry `e`: its height above the floor and its segment; none for a
/// crossing sheet's entry.
fn judged(cfg: &LightStriperConfig, verdict: &Verdict, e: usize) -> Option<(f64, u32)> {
    let (k, c) = cfg.entry(e);
    (k < cfg.stripes as usize).then(|| (verdict.heights[k][c], verdict.segment_of[k][c]))
}

/// `profile.csv`: one row per stripe and column, then per crossing sheet and row.
fn profile_table(cfg: &LightStriperConfig, profile: &[GpuStripePoint], verdict: &Verdict) -> Table {
    let stripes = cfg.stripes as usize;
    let at = |e: usize| cfg.entry(e);
    let judged = |e: usize| judged(cfg, verdict, e);
    let class = (0..profile.len())
        .map(|e| match judged(e) {
            Some((_, s)) if profile[e].seen() => verdict.segments[s as usize].class.name().to_string(),
            _ => String::new(),
        })
        .collect();
    let mut columns = vec![
        Column::int("stripe", (0..profile.len()).map(|e| at(e).0 as i64)),
        Column::text(
            "kind",
            (0..profile.len()).map(|e| if at(e).0 < stripes { "stripe" } else { "cross" }.to_string()).collect(),
        ),
        Column::int("line", (0..profile.len()).map(|e| at(e).1 as i64)),
    ];
    columns.extend(found_columns(profile));
    columns.extend([
        Column::fixed("contrast", 4, profile.iter().map(|p| p.pixel[2] as f64)),
        Column::fixed("height_m", 4, (0..profile.len()).map(|e| judged(e).map_or(f64::NAN, |j| j.0))),
        Column::fixed(
            "segment",
            0,
            (0..profile.len()).map(|e| match judged(e) {
                Some((_, s)) if profile[e].seen() => s as f64,
                _ => f64::NAN,
            }),
        ),
        Column::text("class", class),
    ]);
    Table::csv(columns)
}

/// The columns of a found entry's position: sub-pixel image position, body-frame point and
/// range (empty where not found).
fn found_columns(points: &[GpuStripePoint]) -> Vec<Column> {
    let col = |name, decimals, f: fn(&GpuStripePoint) -> f32| {
        Column::fixed(name, decimals, points.iter().map(move |p| if_found(p, f(p))))
    };
    vec![
        col("u_px", 3, |p| p.pixel[0]),
        col("v_px", 3, |p| p.pixel[1]),
        col("x_m", 4, |p| p.point[0]),
        col("y_m", 4, |p| p.point[1]),
        col("z_m", 4, |p| p.point[2]),
        col("range_m", 4, |p| p.point[3]),
    ]
}

/// `crossings.csv`: one row per stripe and crossing sheet.
fn crossings_table(cfg: &LightStriperConfig, crossings: &[GpuStripePoint], verdict: &Verdict) -> Table {
    let m = cfg.columns.max(1) as usize;
    let height = |p: &GpuStripePoint| match verdict.floor {
        Some(fl) if p.seen() => fl.height(body_point(p)),
        _ => f64::NAN,
    };
    let mut columns = vec![
        Column::int("stripe", (0..crossings.len()).map(|i| (i / m) as i64)),
        Column::int("column", (0..crossings.len()).map(|i| (i % m) as i64)),
    ];
    columns.extend(found_columns(crossings));
    columns.push(Column::fixed("height_m", 4, crossings.iter().map(height)));
    Table::csv(columns)
}

/// The bag's profile: the triangulated points with their stripe, segment and class (65535
/// for a crossing sheet's, which the verdict does not judge).
fn profile_topic(cfg: &LightStriperConfig, profile: &[GpuStripePoint], verdict: &Verdict) -> Topic {
    let seen: Vec<usize> = (0..profile.len()).filter(|&e| profile[e].seen()).collect();
    let segment = |e: usize| judged(cfg, verdict, e).map(|j| j.1);
    Topic::Tagged {
        topic: "profile",
        frame: "",
        points: seen.iter().map(|&e| [profile[e].point[0], profile[e].point[1], profile[e].point[2]]).collect(),
        tags: vec![
            ("stripe", seen.iter().map(|&e| cfg.entry(e).0 as u16).collect()),
            ("segment", seen.iter().map(|&e| segment(e).map_or(u16::MAX, |s| s as u16)).collect()),
            (
                "class",
                seen.iter()
                    .map(|&e| segment(e).map_or(u16::MAX, |s| verdict.segments[s as usize].class.code()))
                    .collect(),
            ),
        ],
    }
}

/// A linear value 0..1 in 8-bit sRGB.
fn srgb8(v: f32) -> u8 {
    let v = v.clamp(0.0, 1.0);
    let s = if v <= 0.003_130_8 { 12.92 * v } else { 1.055 * v.powf(1.0 / 2.4) - 0.055 };
    (s * 255.0).round() as u8
}

/// The camera image as files: 16-bit grey, or the linear colour (float) and, with `previews`,
/// its 8-bit sRGB picture.
fn image_products(cfg: &LightStriperConfig, image: &[[f32; 4]], previews: bool) -> Vec<Product> {
    let (width, height) = (cfg.intrinsics.width, cfg.intrinsics.height);
    if cfg.color.is_some() {
        let linear =
            ImageF32 { width, height, channels: 3, data: image.iter().flat_map(|p| [p[0], p[1], p[2]]).collect() };
        let mut out = vec![Product::Exr { kind: "image".into(), image: linear }];
        if previews {
            let data = image.iter().flat_map(|p| [srgb8(p[0]), srgb8(p[1]), srgb8(p[2])]).collect();
            out.push(Product::PngRgb { kind: "image".into(), image: ImageRgb8 { width, height, data } });
        }
        out
    } else {
        let img = ImageF32 { width, height, channels: 1, data: image.iter().map(|p| p[0]).collect() };
        vec![Product::Png16 { kind: "image".into(), image: png::to_u16_scaled(&img, 65535.0) }]
    }
}

impl Sensor for LightStriper {
    fn capture(&mut self, ctx: &FrameCtx) -> Result<Capture> {
        let f = self.render(ctx)?;
        let verdict = self.judge(&f, &ctx.pose, (ctx.seed ^ ctx.frame as u64) as u32)?;
        let c = &self.cfg;
        let mut topics = Vec::new();
        if ctx.bag {
            topics.push(profile_topic(c, &f.profile, &verdict));
        }
        let mut products = image_products(c, &f.image, ctx.previews);
        products.extend([
            Product::Table { kind: "profile".into(), table: profile_table(c, &f.profile, &verdict) },
            Product::Table { kind: "segments".into(), table: verdict::segments_table(&verdict) },
            Product::Table { kind: "floor".into(), table: verdict::floor_table(&verdict) },
        ]);
        if c.columns > 0 {
            products
                .push(Product::Table { kind: "crossings".into(), table: crossings_table(c, &f.crossings, &verdict) });
        }
        if ctx.previews {
            let plot = plot::profile_plot(&self.stripe_points(&f), &verdict, &c.stripe_pitches_deg());
            products.push(Product::PngRgb { kind: "profile".into(), image: plot });
        }
        Ok(Capture { products, topics, ..Capture::default() })
    }
}

/// The scene file's `kind = "light_striper"`.
pub const KIND: crate::sensor::plugin::Kind = crate::sensor::plugin::Kind {
    name: "light_striper",
    parse: |table, ctx| Ok(Box::new(LightStriperConfig::parse(table, ctx)?)),
    keys: &LightStriperKeys::TABLE,
    shaders: &[&layout::SHADER, &crate::sensor::shared::projector::layout::SHADER],
};
