//! The stereo pair's parameters: presets, scene-file keys (declared in [`StereoKeys`], shown in
//! the module doc of [`crate::sensor::stereo`]) and their checks.

use crate::error::Result;
use crate::keys::table::{above, int, key_table, num, Allowed};
use crate::keys::Ctx;
use crate::product::Intrinsics;
use crate::sensor::shared::block_match::{check_search, BlockMatchConfig, BlockMatchKeys};
use crate::sensor::shared::pinhole::PinholeKeys;

key_table! {
    /// The stereo pair's keys (`kind = "stereo"`).
    pub struct StereoKeys("stereo") {
        preset: String, "–", "`generic`", Allowed::Choice(&["generic", "realsense_d435"]),
            "the device whose values the other keys default to";
        width: u32, "px", "1280 (generic), 848 (realsense_d435)", int(16, 4096),
            "image width; a size other than the preset's scales its intrinsics";
        height: u32, "px", "720 (generic), 480 (realsense_d435)", int(16, 4096), "image height";
        baseline_m: f64, "m", "0.12 (generic), 0.05 (realsense_d435)", above(0.0, 10.0),
            "left to right camera, the right one along image right (optical +x)";
        min_depth_m: f64, "m", "0.5 (generic), 0.2 (realsense_d435)", num(0.01, 1e4), "nearer depths read −inf";
        max_depth_m: f64, "m", "20 (generic), 10 (realsense_d435)", num(0.01, 1e4),
            "farther depths read +inf; > `min_depth_m`";
        texture_min: f64, "–", "0.004 (generic, realsense_d435)", num(0.0, 1e3),
            "least standard deviation of the left window (image units); weaker texture is invalid";
        lr_max_px: f64, "px", "1 (generic, realsense_d435)", num(0.0, 1e3),
            "largest disagreement of the left-to-right and right-to-left disparities";
        ambient: f64, "–", "0.5 (generic), 0.1 (realsense_d435)", num(0.0, 1e3),
            "image value of a white Lambertian surface in the ambient light";
        read_noise: f64, "–", "0.002 (generic, realsense_d435)", num(0.0, 10.0), "read-noise σ (image units)";
        shot_k: f64, "–", "0.0002 (generic, realsense_d435)", num(0.0, 10.0), "shot noise: σ² = `shot_k`·value";
        projector: bool, "–", "false (generic), true (realsense_d435)", Allowed::Bool,
            "the dot projector on (active stereo) or off";
        projector_offset_m: f64, "m", "0.06 (generic), 0.025 (realsense_d435)", num(-10.0, 10.0),
            "the projector's place from the left camera along image right";
        dot_density: f64, "–", "0.1 (generic), 0.15 (realsense_d435)", num(1e-4, 1.0), "dots per projector pixel";
        dot_size_px: f64, "px", "1.5 (generic, realsense_d435)", num(0.3, 10.0),
            "dot full width at half maximum, projector px";
        gain: f64, "–", "1 (generic), 2 (realsense_d435)", num(0.0, 1e6),
            "image value of a white wall facing the projector at 1 m under a full dot";
        layers: u32, "–", "3 (generic, realsense_d435)", int(1, 3),
            "surfaces per camera and projector path, glass included (a slab pane is two); 1: stops at the first";
        ..pinhole: PinholeKeys;
        ..block_match: BlockMatchKeys;
    }
}

/// Validated stereo parameters (see the module doc of [`crate::sensor::stereo`]).
#[derive(Debug, Clone, PartialEq)]
pub struct StereoConfig {
    /// The preset the values started from.
    pub preset: String,
    /// Both cameras' pinhole model (rectified: the same intrinsics, no distortion).
    pub intrinsics: Intrinsics,
    /// Distance from the left camera to the right one along image right (optical +x), m.
    pub baseline_m: f64,
    /// Reported depth range, m.
    pub min_depth_m: f64,
    /// Farthest reported depth, m.
    pub max_depth_m: f64,
    /// Matching window, px (odd).
    pub window: u32,
    /// Disparity steps per pixel the sub-pixel fit is quantised to.
    pub subpixel: u32,
    /// Disparities searched, px (left pixel x matches right pixel x − d).
    pub disparity_min_px: i32,
    /// Largest disparity searched, px.
    pub disparity_max_px: i32,
    /// Least normalised cross-correlation of a match.
    pub ncc_min: f64,
    /// Least lead of the best correlation over the runner-up (two or more pixels away).
    pub ncc_margin: f64,
    /// Least standard deviation of the left window (image units): weaker texture is invalid.
    pub texture_min: f64,
    /// Largest disagreement of the left-to-right and right-to-left disparities, px.
    pub lr_max_px: f64,
    /// Image value of a white Lambertian surface in the ambient light.
    pub ambient: f64,
    /// Read-noise σ, image units.
    pub read_noise: f64,
    /// Shot noise: σ² = shot_k · signal.
    pub shot_k: f64,
    /// Whether the dot projector is on (active stereo).
    pub projector: bool,
    /// The projector's place from the left camera along image right, m.
    pub projector_offset_m: f64,
    /// Dots per projector pixel.
    pub dot_density: f64,
    /// Dot full width at half maximum, projector px.
    pub dot_size_px: f64,
    /// Image value of a white wall facing the projector at 1 m under a full dot.
    pub gain: f64,
    /// Surfaces per camera ray and per projector ray (continuation through glass).
    pub layers: u32,
}

impl StereoConfig {
    /// A passive pair: 1280 × 720, 70° horizontal field of view (fx 914 px), 12 cm baseline,
    /// 0.5–20 m.
    pub fn generic() -> StereoConfig {
        let mut c = StereoConfig {
            preset: "generic".into(),
            intrinsics: Intrinsics::from_hfov(1280, 720, 70.0),
            baseline_m: 0.12,
            min_depth_m: 0.5,
            max_depth_m: 20.0,
            window: 9,
            subpixel: 16,
            disparity_min_px: 0,
            disparity_max_px: 0,
            ncc_min: 0.6,
            ncc_margin: 0.02,
            texture_min: 0.004,
            lr_max_px: 1.0,
            ambient: 0.5,
            read_noise: 0.002,
            shot_k: 0.0002,
            projector: false,
            projector_offset_m: 0.06,
            dot_density: 0.1,
            dot_size_px: 1.5,
            gain: 1.0,
            layers: 3,
        };
        c.set_disparity_range();
        c
    }

    /// Intel RealSense D435: 848 × 480, 87° horizontal (fx 446.8 px, square pixels: 56.5°
    /// vertical against the datasheet's 58°), 50 mm baseline, the IR dot projector on, 0.2–10 m.
    pub fn realsense_d435() -> StereoConfig {
        let mut c = StereoConfig {
            preset: "realsense_d435".into(),
            intrinsics: Intrinsics::from_hfov(848, 480, 87.0),
            baseline_m: 0.05,
            min_depth_m: 0.2,
            max_depth_m: 10.0,
            window: 7,
            ambient: 0.1,
            projector: true,
            projector_offset_m: 0.025,
            dot_density: 0.15,
            dot_size_px: 1.5,
            gain: 2.0,
            ..Self::generic()
        };
        c.set_disparity_range();
        c
    }

    /// The preset called `name`.
    pub fn preset(name: &str) -> Option<StereoConfig> {
        match name {
            "generic" => Some(Self::generic()),
            "realsense_d435" => Some(Self::realsense_d435()),
            _ => None,
        }
    }

    /// The same pair at a reduced resolution (intrinsics scaled), e.g. for tests.
    pub fn scaled(&self, width: u32, height: u32) -> StereoConfig {
        let mut c = StereoConfig { intrinsics: self.intrinsics.scaled(width, height), ..self.clone() };
        c.set_disparity_range();
        c
    }

    /// f·b, px·m.
    pub fn fb(&self) -> f64 {
        self.intrinsics.fx * self.baseline_m
    }

    /// Disparity (px) of a surface at depth z: f·b / z.
    pub fn disparity(&self, z: f64) -> f64 {
        self.fb() / z
    }

    /// Depth noise (m) at depth z for disparity noise σ_d (px): σ_z = z²/(f·b)·σ_d.
    pub fn sigma_depth(&self, z: f64, sigma_d: f64) -> f64 {
        z * z / self.fb() * sigma_d
    }

    /// Recomputes the search range after the geometry (f, b, depth range) changed.
    pub fn rescan_disparity_range(&mut self) {
        self.set_disparity_range();
    }

    /// Search range from the reported depth range, two pixels wider on each side (never below 0).
    fn set_disparity_range(&mut self) {
        self.disparity_min_px = (self.disparity(self.max_depth_m).floor() as i32 - 2).max(0);
        self.disparity_max_px = self.disparity(self.min_depth_m).ceil() as i32 + 2;
    }

    /// The matcher of image `a` against image `b`: left to right with `right_to_left` false
    /// (d in min..max), right to left with it true (d in −max..−min).
    pub fn block_match(&self, right_to_left: bool) -> BlockMatchConfig {
        let (lo, hi) = (self.disparity_min_px, self.disparity_max_px);
        let (disp_min, disp_max) = if right_to_left { (-hi, -lo) } else { (lo, hi) };
        BlockMatchConfig {
            width: self.intrinsics.width,
            height: self.intrinsics.height,
            window: self.window,
            subpixel: self.subpixel,
            disp_min,
            disp_max,
            ncc_min: self.ncc_min as f32,
            ncc_margin: self.ncc_margin as f32,
            texture_min: self.texture_min as f32,
            fb: if right_to_left { -self.fb() } else { self.fb() } as f32,
            inv_ref_z: 0.0,
            min_depth: self.min_depth_m as f32,
            max_depth: self.max_depth_m as f32,
        }
    }

    /// Parses and validates the keys of a `[[sensor]]` table.
    pub fn parse(table: toml::Table, ctx: &Ctx) -> Result<StereoConfig> {
        let k = StereoKeys::read(table, ctx)?;
        let mut c = match k.preset.as_deref() {
            None => Self::generic(),
            Some(p) => Self::preset(p).ok_or_else(|| ctx.err("preset", format!("unknown preset {p:?}")))?,
        };
        let (w, h) = (k.width.unwrap_or(c.intrinsics.width), k.height.unwrap_or(c.intrinsics.height));
        if (w, h) != (c.intrinsics.width, c.intrinsics.height) {
            let base = Self::preset(&c.preset).expect("a known preset");
            c = base.scaled(w, h);
        }
        k.pinhole.apply(ctx, &mut c.intrinsics)?;
        c.baseline_m = k.baseline_m.unwrap_or(c.baseline_m);
        c.min_depth_m = k.min_depth_m.unwrap_or(c.min_depth_m);
        c.max_depth_m = k.max_depth_m.unwrap_or(c.max_depth_m);
        if c.max_depth_m <= c.min_depth_m {
            return Err(ctx.err("max_depth_m", format!("{} must be > min_depth_m ({})", c.max_depth_m, c.min_depth_m)));
        }
        let m = &k.block_match;
        m.apply(ctx, &mut c.window, &mut c.subpixel, [&mut c.ncc_min, &mut c.ncc_margin])?;
        c.texture_min = k.texture_min.unwrap_or(c.texture_min);
        c.lr_max_px = k.lr_max_px.unwrap_or(c.lr_max_px);
        c.ambient = k.ambient.unwrap_or(c.ambient);
        c.read_noise = k.read_noise.unwrap_or(c.read_noise);
        c.shot_k = k.shot_k.unwrap_or(c.shot_k);
        c.projector = k.projector.unwrap_or(c.projector);
        c.projector_offset_m = k.projector_offset_m.unwrap_or(c.projector_offset_m);
        c.dot_density = k.dot_density.unwrap_or(c.dot_density);
        c.dot_size_px = k.dot_size_px.unwrap_or(c.dot_size_px);
        c.gain = k.gain.unwrap_or(c.gain);
        c.layers = k.layers.unwrap_or(c.layers);
        c.set_disparity_range();
        c.disparity_min_px = m.disparity_min_px.unwrap_or(c.disparity_min_px);
        c.disparity_max_px = m.disparity_max_px.unwrap_or(c.disparity_max_px);
        if c.disparity_min_px < 0 {
            return Err(ctx.err(
                "disparity_min_px",
                format!(
                    "{} is below 0: a rectified pair sees every surface at a positive disparity",
                    c.disparity_min_px
                ),
            ));
        }
        check_search(ctx, c.disparity_min_px, c.disparity_max_px, ": raise min_depth_m or disparity_min_px")?;
        if c.disparity_max_px as i64 + c.window as i64 >= c.intrinsics.width as i64 {
            return Err(ctx.err(
                "disparity_max_px",
                format!(
                    "{} px plus the window is not narrower than the image ({} px)",
                    c.disparity_max_px, c.intrinsics.width
                ),
            ));
        }
        Ok(c)
    }
}
