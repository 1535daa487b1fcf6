//! Block matching of an image against a reference image along the horizontal epipolar line,
//! shared by the structured-light camera (its IR image against the pattern on the reference
//! plane) and stereo pairs (one camera's image against the other's). Pixel x of the image
//! matches reference column x − d for every disparity d of the search range (signed): the
//! normalised cross-correlation (NCC) of the two windows, from window sums of image × reference
//! per disparity (computed for chunks of rows that fit [`CROSS_BYTES`]); the best disparity,
//! valid when its NCC reaches `ncc_min`, leads the best at least 2 px away by `ncc_margin`,
//! lies inside the range (not on its ends) and the image window's standard deviation reaches
//! `texture_min`; a parabolic sub-pixel fit quantised to 1/`subpixel` px; depth from
//! 1/z = d/fb + `inv_ref_z` (REP 118 outside `min_depth`..`max_depth`).
//!
//! Passes in `src/sensor/shared/block_match/block_match.wgsl` (`rangesim.block_match.norms`, `.correlate`, `.match`;
//! twin `src/sensor/shared/block_match/twin.rs`).

pub mod layout;
pub mod twin;

use crate::engine::Binding;
use crate::engine::{BindLayout, Buffer, Engine, Pass};
use crate::error::{Error, Result};
use crate::keys::table::{int, key_table, num};
use crate::keys::Ctx;
use crate::sensor::shared::block_match::layout::GpuMatchParams;

/// Most bytes of window sums held at once: matching runs in chunks of rows that fit.
pub const CROSS_BYTES: u64 = 64 << 20;

/// Disparities one search may hold (`MAX_DISPARITIES` in the shader).
pub const MAX_DISPARITIES: i32 = 256;

/// What a matcher matches, and how.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlockMatchConfig {
    /// Image width, px (the image and the reference share it).
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Window side, px: odd, 3..31.
    pub window: u32,
    /// Disparity steps per pixel: the quantisation of the parabolic fit (8: 1/8 px), 1..64.
    pub subpixel: u32,
    /// Smallest disparity searched, px (signed; image x matches reference column x − d).
    pub disp_min: i32,
    /// Largest disparity searched, px; at most 255 above `disp_min`.
    pub disp_max: i32,
    /// Least NCC of a valid match.
    pub ncc_min: f32,
    /// Least lead of the best NCC over the best at least 2 px away.
    pub ncc_margin: f32,
    /// Least standard deviation of the image's window (in image units); below it the pixel
    /// is invalid (too little texture). 0: no check (the Kinect's value).
    pub texture_min: f32,
    /// f·b, px·m: 1/z = d/fb + inv_ref_z. A right-to-left stereo match (d ≤ 0) passes −f·b.
    pub fb: f32,
    /// 1 / the reference distance, 1/m (Kinect), or 0 (stereo: z = f·b/d).
    pub inv_ref_z: f32,
    /// Nearest reported depth, m (nearer: −inf).
    pub min_depth: f32,
    /// Farthest reported depth, m (farther: +inf).
    pub max_depth: f32,
}

key_table! {
    /// The block-matching keys of a `[[sensor]]` table (embedded by the structured-light camera
    /// and the stereo pair). The search range's rules that depend on the kind (a stereo pair's
    /// `disparity_min_px` ≥ 0, its `disparity_max_px` + `window` < `width`) are its parser's.
    pub struct BlockMatchKeys("block_match") {
        window: u32, "px", "9 (kinect_v1, generic), 7 (realsense_d435)", int(3, 31),
            "matching window side; odd";
        subpixel: u32, "–", "8 (kinect_v1), 16 (generic, realsense_d435)", int(1, 64),
            "disparity steps per pixel the sub-pixel fit is quantised to (8: 1/8 px)";
        disparity_min_px: i32, "px", "that of `max_depth_m`, rounded down, − 2 (stereo: at least 0)",
            int(i32::MIN as i64, i32::MAX as i64),
            "smallest disparity searched (signed); < `disparity_max_px` (stereo: ≥ 0)";
        disparity_max_px: i32, "px", "that of `min_depth_m`, rounded up, + 2",
            int(i32::MIN as i64, i32::MAX as i64),
            "largest disparity searched; at most 255 above `disparity_min_px` (stereo: + `window` < `width`)";
        ncc_min: f64, "–", "0.7 (kinect_v1), 0.6 (generic, realsense_d435)", num(-1.0, 1.0),
            "least normalised cross-correlation of a valid match";
        ncc_margin: f64, "–", "0.05 (kinect_v1), 0.02 (generic, realsense_d435)", num(0.0, 2.0),
            "least lead of the best correlation over the best at least 2 px away";
    }
}

impl BlockMatchKeys {
    /// The keys of a resolved window, sub-pixel steps, search range and NCC limits.
    pub fn of(window: u32, subpixel: u32, disparity_px: [i32; 2], ncc: [f64; 2]) -> BlockMatchKeys {
        BlockMatchKeys {
            window: Some(window),
            subpixel: Some(subpixel),
            disparity_min_px: Some(disparity_px[0]),
            disparity_max_px: Some(disparity_px[1]),
            ncc_min: Some(ncc[0]),
            ncc_margin: Some(ncc[1]),
        }
    }

    /// Applies the keys given to the window, the sub-pixel steps and `[ncc_min, ncc_margin]`;
    /// fails on an even window (the ranges were checked when the keys were read). The
    /// disparity keys are the caller's: they override a range computed from the depth range.
    pub fn apply(&self, ctx: &Ctx, window: &mut u32, subpixel: &mut u32, ncc: [&mut f64; 2]) -> Result<()> {
        if let Some(w) = self.window {
            if w % 2 == 0 {
                return Err(ctx.err("window", format!("{w} is not allowed: an odd size from 3 to 31")));
            }
            *window = w;
        }
        *subpixel = self.subpixel.unwrap_or(*subpixel);
        let [ncc_min, ncc_margin] = ncc;
        *ncc_min = self.ncc_min.unwrap_or(*ncc_min);
        *ncc_margin = self.ncc_margin.unwrap_or(*ncc_margin);
        Ok(())
    }
}

/// Checks a scene file's disparity search `min..=max` (key `disparity_max_px`): not empty and
/// fewer than [`MAX_DISPARITIES`] values; `hint` (e.g. what to change) ends the message.
pub fn check_search(ctx: &Ctx, min: i32, max: i32, hint: &str) -> Result<()> {
    // In i64: the keys allow the whole i32 range, whose width overflows an i32.
    if max as i64 - min as i64 >= MAX_DISPARITIES as i64 {
        let msg = format!("the disparity range {min}..{max} px is wider than {MAX_DISPARITIES} px{hint}");
        return Err(ctx.err("disparity_max_px", msg));
    }
    if min >= max {
        return Err(
            ctx.err("disparity_max_px", format!("the disparity range {min}..{max} px is empty: it needs min < max"))
        );
    }
    Ok(())
}

impl BlockMatchConfig {
    /// Disparities searched per pixel.
    pub fn disparities(&self) -> u32 {
        (self.disp_max - self.disp_min + 1).max(1) as u32
    }

    /// Checks the window, the sub-pixel steps and the search range.
    fn check(&self) -> Result<()> {
        let bad = |m: String| Err(Error::Limit(format!("block matching: {m}")));
        if !(3..=31).contains(&self.window) || self.window.is_multiple_of(2) {
            return bad(format!("window {} is not allowed: an odd size from 3 to 31", self.window));
        }
        if !(1..=64).contains(&self.subpixel) {
            return bad(format!("subpixel {} is out of range: allowed 1 to 64", self.subpixel));
        }
        if self.disp_min >= self.disp_max || self.disp_max as i64 - self.disp_min as i64 >= MAX_DISPARITIES as i64 {
            return bad(format!(
                "the disparity range {}..{} px is not allowed: it needs min < max, at most {} px wide",
                self.disp_min,
                self.disp_max,
                MAX_DISPARITIES - 1
            ));
        }
        Ok(())
    }

    /// The shader's parameters for the chunk of `rows` rows from `row0`.
    fn params(&self, row0: u32, rows: u32) -> GpuMatchParams {
        GpuMatchParams {
            width: self.width,
            height: self.height,
            half_window: self.window / 2,
            row0,
            rows,
            disp_min: self.disp_min,
            disp_max: self.disp_max,
            subpixel: self.subpixel as f32,
            fb: self.fb,
            inv_ref_z: self.inv_ref_z,
            ncc_min: self.ncc_min,
            ncc_margin: self.ncc_margin,
            min_depth: self.min_depth,
            max_depth: self.max_depth,
            texture_min: self.texture_min,
            _pad: 0,
        }
    }
}

/// One match read back, per pixel.
#[derive(Debug, Clone)]
pub struct MatchFrame {
    /// Depth, m (REP 118: NaN unmatched, +inf beyond `max_depth`, −inf nearer than `min_depth`).
    pub depth: Vec<f32>,
    /// Disparity, px, on the 1/subpixel grid (NaN unmatched).
    pub disparity: Vec<f32>,
    /// Best NCC (0 where no search ran).
    pub score: Vec<f32>,
    /// Valid pixels (a finite depth).
    pub valid: Vec<bool>,
}

impl MatchFrame {
    /// A match from its per-pixel `vec4`s (depth, disparity, NCC, valid 1/0), as
    /// [`BlockMatcher::output`] and passes that refine it lay them out.
    pub fn from_pixels(px: &[[f32; 4]]) -> MatchFrame {
        MatchFrame {
            depth: px.iter().map(|p| p[0]).collect(),
            disparity: px.iter().map(|p| p[1]).collect(),
            score: px.iter().map(|p| p[2]).collect(),
            valid: px.iter().map(|p| p[3] > 0.5).collect(),
        }
    }
}

/// A block matcher with its passes and buffers.
pub struct BlockMatcher {
    cfg: BlockMatchConfig,
    layout: BindLayout,
    passes: [Pass; 3],
    params: Buffer,
    reference: Buffer,
    output: Buffer,
    /// Window sums of image × reference per pixel and disparity, `chunk_rows` rows at a time.
    cross: Buffer,
    chunk_rows: u32,
}

impl BlockMatcher {
    /// Builds the passes and buffers; fails on a config outside the ranges documented on
    /// [`BlockMatchConfig`].
    pub fn new(engine: Engine, cfg: BlockMatchConfig) -> Result<BlockMatcher> {
        cfg.check()?;
        let n = cfg.width as u64 * cfg.height as u64;
        use Binding::*;
        let layout = engine.layout("rangesim.block_match", &[Uniform, Read, ReadWrite, ReadWrite, ReadWrite]);
        let module = engine.shader(&layout::SHADER);
        let row_bytes = cfg.width as u64 * cfg.disparities() as u64 * 4;
        let chunk_rows = (CROSS_BYTES.min(engine.max_binding_bytes()) / row_bytes).clamp(1, cfg.height as u64) as u32;
        let p = |label: &'static str, entry: &str, cpu| engine.pass(label, &module, entry, &layout, cpu);
        Ok(BlockMatcher {
            passes: [
                p("rangesim.block_match.norms", "reference_norms", twin::reference_norms),
                p("rangesim.block_match.correlate", "correlate", twin::correlate),
                p("rangesim.block_match.match", "match_blocks", twin::match_blocks),
            ],
            layout,
            params: engine.uniform("rangesim.block_match.params", std::mem::size_of::<GpuMatchParams>() as u64),
            reference: engine.storage("rangesim.block_match.reference", n * 16),
            output: engine.storage("rangesim.block_match.output", n * 16),
            cross: engine.storage("rangesim.block_match.cross", chunk_rows as u64 * row_bytes),
            chunk_rows,
            cfg,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &BlockMatchConfig {
        &self.cfg
    }

    /// Loads the reference image from an f32 buffer (w·h values, row-major) and computes its
    /// window norms.
    pub fn set_reference(&self, engine: Engine, image: &Buffer) -> Result<()> {
        let n = self.cfg.width * self.cfg.height;
        engine.write(&self.params, 0, bytemuck::bytes_of(&self.cfg.params(0, 0)));
        let bind = engine.bind(
            "rangesim.block_match",
            &self.layout,
            &[&self.params, image, &self.reference, &self.output, &self.cross],
        );
        engine.dispatch(&self.passes[0], &bind, n)
    }

    /// Matches `image` (f32 buffer, w·h values, row-major) against the reference, chunk of rows
    /// by chunk; the results in [`BlockMatcher::output`].
    pub fn run(&self, engine: Engine, image: &Buffer) -> Result<()> {
        let [_, correlate, matching] = &self.passes;
        let bind = engine.bind(
            "rangesim.block_match",
            &self.layout,
            &[&self.params, image, &self.reference, &self.output, &self.cross],
        );
        let (width, height) = (self.cfg.width, self.cfg.height);
        let disparity_blocks = self.cfg.disparities().div_ceil(64);
        let mut row0 = 0;
        while row0 < height {
            let rows = self.chunk_rows.min(height - row0);
            engine.write(&self.params, 0, bytemuck::bytes_of(&self.cfg.params(row0, rows)));
            engine.dispatch(correlate, &bind, rows * disparity_blocks * 64)?;
            engine.dispatch(matching, &bind, rows * width)?;
            row0 += rows;
        }
        Ok(())
    }

    /// Per pixel `vec4<f32>`: depth (m, REP 118: NaN unmatched, +inf beyond `max_depth`, −inf
    /// nearer than `min_depth`), disparity (px, NaN unmatched), best NCC, valid (1/0). A later
    /// pass may bind it (read) to use the match on the device.
    pub fn output(&self) -> &Buffer {
        &self.output
    }

    /// Reads [`BlockMatcher::output`] back (waits for the device).
    pub fn read(&self, engine: Engine) -> Result<MatchFrame> {
        let n = self.cfg.width as u64 * self.cfg.height as u64;
        engine.read_back_with(&self.output, 0, n * 16, |bytes| MatchFrame::from_pixels(bytemuck::cast_slice(bytes)))
    }

    /// Matches at most `rows` image rows per chunk (at least 1; never more than the buffer
    /// made at creation holds), e.g. to exercise chunking on small images.
    pub fn set_chunk_rows(&mut self, rows: u32) {
        let most = (self.cross.size() / (self.cfg.width as u64 * self.cfg.disparities() as u64 * 4)) as u32;
        self.chunk_rows = rows.clamp(1, most.max(1));
    }
}
