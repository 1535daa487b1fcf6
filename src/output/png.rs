//! PNG files (16-bit grey data, 8-bit RGB previews) and the colour helpers that make previews.
//!
//! Conventions: depth previews use Google's turbo colormap with near = red and far = blue;
//! NaN (no return) is black, +Inf (beyond range) dark grey, −Inf white. 16-bit PNGs store
//! `round(value × scale)` with 0 reserved for invalid (e.g. depth in millimetres).

use std::io::Cursor;
use std::path::Path;

use image::{DynamicImage, ImageFormat};

use super::atomic;
use super::plot::{self, Canvas, Mark, GLYPH_PX};
use crate::error::{Error, Result};
use crate::product::image::{ImageF32, ImageRgb8, ImageU16};

/// Colour of NaN pixels in previews.
pub const NAN_RGB: [u8; 3] = [0, 0, 0];
/// Colour of +Inf pixels in previews.
pub const POS_INF_RGB: [u8; 3] = [40, 40, 40];
/// Colour of −Inf pixels in previews.
pub const NEG_INF_RGB: [u8; 3] = [255, 255, 255];

/// Error for a data length that does not match the image size.
fn size_error(path: &Path, len: usize, width: u32, height: u32, per_pixel: usize) -> Error {
    let expected = width as usize * height as usize * per_pixel;
    Error::format(path, format!("image data has {len} values, expected {width}×{height}×{per_pixel} = {expected}"))
}

pub use image::codecs::png::CompressionType;

/// Every PNG compression this writer offers (for the size/time table of `rangesim bench`).
pub const LEVELS: [CompressionType; 3] = [CompressionType::Fast, CompressionType::Default, CompressionType::Best];

/// Encodes raw samples (`color` 16-bit grey or 8-bit RGB) as PNG with `compression`.
fn encode_png(
    path: &Path,
    raw: &[u8],
    width: u32,
    height: u32,
    color: image::ExtendedColorType,
    compression: CompressionType,
) -> Result<Vec<u8>> {
    use image::ImageEncoder;
    let mut bytes = Vec::new();
    let enc = image::codecs::png::PngEncoder::new_with_quality(
        Cursor::new(&mut bytes),
        compression,
        image::codecs::png::FilterType::Adaptive,
    );
    enc.write_image(raw, width, height, color).map_err(|e| Error::format(path, format!("PNG encoding failed: {e}")))?;
    Ok(bytes)
}

/// Encodes a 16-bit greyscale PNG with `compression`.
pub fn encode_u16(path: &Path, image: &ImageU16, compression: CompressionType) -> Result<Vec<u8>> {
    if image.data.len() != image.width as usize * image.height as usize {
        return Err(size_error(path, image.data.len(), image.width, image.height, 1));
    }
    // PNG stores 16-bit samples big-endian; the encoder takes them in native order.
    let raw: &[u8] = bytemuck::cast_slice(&image.data);
    encode_png(path, raw, image.width, image.height, image::ExtendedColorType::L16, compression)
}

/// Encodes an 8-bit RGB PNG with `compression`.
pub fn encode_rgb8(path: &Path, image: &ImageRgb8, compression: CompressionType) -> Result<Vec<u8>> {
    if image.data.len() != image.width as usize * image.height as usize * 3 {
        return Err(size_error(path, image.data.len(), image.width, image.height, 3));
    }
    encode_png(path, &image.data, image.width, image.height, image::ExtendedColorType::Rgb8, compression)
}

/// Writes a 16-bit greyscale PNG atomically (default compression).
pub fn write_u16(path: &Path, image: &ImageU16) -> Result<()> {
    atomic::write(path, &encode_u16(path, image, CompressionType::Default)?)
}

/// Writes an 8-bit RGB PNG atomically (default compression).
pub fn write_rgb8(path: &Path, image: &ImageRgb8) -> Result<()> {
    atomic::write(path, &encode_rgb8(path, image, CompressionType::Default)?)
}

/// Reads a 16-bit greyscale PNG (as written by [`write_u16`]).
pub fn read_u16(path: &Path) -> Result<ImageU16> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let img = image::load_from_memory_with_format(&bytes, ImageFormat::Png)
        .map_err(|e| Error::format(path, format!("not a readable PNG file: {e}")))?;
    match img {
        DynamicImage::ImageLuma16(buf) => {
            Ok(ImageU16 { width: buf.width(), height: buf.height(), data: buf.into_raw() })
        }
        other => Err(Error::format(path, format!("expected a 16-bit greyscale PNG, found {:?}", other.color()))),
    }
}

/// Google's turbo colormap, polynomial approximation (Mikhailov's colormap, Ruofei Du's fit);
/// `x` is clamped to [0, 1] (NaN → 0). Returns RGB in [0, 1]: 0 is near-black violet, the low
/// end blue, the middle green-yellow and 1 dark red.
pub fn turbo(x: f32) -> [f32; 3] {
    // Coefficients of 1, x, x², x³, x⁴, x⁵ per channel, as published.
    const R: [f64; 6] = [0.13572138, 4.61539260, -42.66032258, 132.13108234, -152.94239396, 59.28637943];
    const G: [f64; 6] = [0.09140261, 2.19418839, 4.84296658, -14.18503333, 4.27729857, 2.82956604];
    const B: [f64; 6] = [0.10667330, 12.64194608, -60.58204836, 110.36276771, -89.90310912, 27.34824973];
    let x = if x.is_nan() { 0.0 } else { f64::from(x.clamp(0.0, 1.0)) };
    // Horner's scheme from the x⁵ coefficient down.
    let poly = |k: [f64; 6]| k.iter().rev().fold(0.0, |acc, c| acc * x + c).clamp(0.0, 1.0) as f32;
    [poly(R), poly(G), poly(B)]
}

/// Converts a [0, 1] colour to bytes.
fn to_rgb8(c: [f32; 3]) -> [u8; 3] {
    c.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
}

/// False-colour preview of a float image's first channel: `t = (v − min)/(max − min)` is
/// clamped to [0, 1] and shown as `turbo(1 − 0.9·t)`, so values near `min` are red and near
/// `max` blue (turbo's darkest tenth is skipped so far pixels stay distinct from no-return black). NaN is black, +Inf dark grey (40,40,40), −Inf white. If `max ≤ min` every finite
/// value maps to `t = 0`.
pub fn depth_preview(image: &ImageF32, min: f32, max: f32) -> ImageRgb8 {
    let stride = image.channels.max(1) as usize;
    let span = max - min;
    let data = image
        .data
        .chunks(stride)
        .flat_map(|px| {
            let v = px[0];
            if v.is_nan() {
                NAN_RGB
            } else if v == f32::INFINITY {
                POS_INF_RGB
            } else if v == f32::NEG_INFINITY {
                NEG_INF_RGB
            } else {
                let t = if span > 0.0 && span.is_finite() { (v - min) / span } else { 0.0 };
                to_rgb8(turbo(1.0 - 0.9 * t.clamp(0.0, 1.0)))
            }
        })
        .collect();
    ImageRgb8 { width: image.width, height: image.height, data }
}

/// Repeats each row so that a wide, flat image (rings × azimuth, transducers × time bins) is
/// no flatter than 8:1 when people look at it.
pub fn stretch_rows(image: ImageRgb8) -> ImageRgb8 {
    let k = (image.width / (8 * image.height.max(1))).max(1) as usize;
    let row = 3 * image.width as usize;
    let mut data = Vec::with_capacity(image.data.len() * k);
    for r in image.data.chunks(row) {
        for _ in 0..k {
            data.extend_from_slice(r);
        }
    }
    ImageRgb8 { width: image.width, height: image.height * k as u32, data }
}

/// What each non-finite preview colour stands for (REP 118), as the colour bar's legend says it.
pub const NON_FINITE_LEGEND: [([u8; 3], &str); 3] =
    [(NAN_RGB, "no return"), (POS_INF_RGB, "beyond max"), (NEG_INF_RGB, "too near")];

/// Where the colour bar strip of a `width`-px-wide picture puts things: text scale, the bar's
/// first column and column count, and its top row and height below the strip's top.
struct BarLayout {
    scale: u32,
    x0: u32,
    columns: u32,
    top: u32,
    rows: u32,
}

impl BarLayout {
    fn new(width: u32) -> BarLayout {
        let scale = if width >= 560 { 2 } else { 1 };
        BarLayout { scale, x0: 6 * scale, columns: width - 12 * scale, top: 4 * scale, rows: 6 * scale }
    }
}

/// `preview` (a [`depth_preview`], maybe with labels around it) with a colour bar strip
/// appended below it. Layout: the preview's pixels stay 1:1 at the top left; below them, on
/// white, the turbo bar from `min` (left, red) to `max` (right, blue) with its ticks labelled in
/// metres, then a row with `caption` (e.g. "depth, m") and a swatch for each non-finite
/// colour ([`NON_FINITE_LEGEND`]). The strip is at least 200 px wide (a narrower preview gets
/// white to its right); text is 8 px, 16 px for previews 560 px wide or more.
pub fn with_colour_bar(preview: &ImageRgb8, min: f32, max: f32, caption: &str) -> ImageRgb8 {
    let width = preview.width.max(200);
    let bar = BarLayout::new(width);
    let (s, glyph) = (bar.scale, GLYPH_PX * bar.scale);
    let labels_top = bar.top + bar.rows + 4 * s;
    let legend_top = labels_top + glyph + 4 * s;
    // The legend row: the caption, then a swatch and its words per colour.
    let mut legend = vec![(None, caption)];
    legend.extend(NON_FINITE_LEGEND.map(|(colour, what)| (Some(Mark::Swatch(colour)), what)));
    let (places, legend_rows) = plot::legend_layout(&legend, bar.x0, width, s);
    let strip = legend_top + legend_rows;
    let mut c = Canvas::new(width, preview.height + strip, [255; 3], [0.0; 2], 1.0);
    c.blit(preview, 0, 0);
    let top = preview.height as i64;
    // The bar is a depth_preview of the values at its column centres, so it shares its colours.
    let span = max - min;
    let values = (0..bar.columns).map(|i| min + span * (i as f32 + 0.5) / bar.columns as f32).collect();
    let row = depth_preview(&ImageF32 { width: bar.columns, height: 1, channels: 1, data: values }, min, max);
    for r in 0..bar.rows {
        c.blit(&row, bar.x0 as i64, top + (bar.top + r) as i64);
    }
    let (ticks, step) = plot::ticks(min as f64, max as f64, (bar.columns / (4 * glyph)).max(2) as usize);
    for v in ticks {
        let t = if span > 0.0 { (v - min as f64) / span as f64 } else { 0.0 };
        let x = bar.x0 as i64 + (t * bar.columns as f64).round().min(bar.columns as f64 - 1.0) as i64;
        c.fill(x, top + (bar.top + bar.rows) as i64, s, 3 * s, [0; 3]);
        let label = plot::tick_label(v, step);
        let w = Canvas::text_width(&label, s) as i64;
        let lx = (x - w / 2).clamp(0, (width as i64 - w).max(0));
        c.text(lx, top + labels_top as i64, &label, [0; 3], s);
    }
    c.legend(&legend, &places, top + legend_top as i64, s);
    c.into_image()
}

/// The largest finite value of `v`, or `fallback` when there is none above 0: the far end of
/// a preview's scale.
pub fn finite_max(v: &[f32], fallback: f32) -> f32 {
    let m = v.iter().copied().filter(|x| x.is_finite()).fold(0.0f32, f32::max);
    if m > 0.0 {
        m
    } else {
        fallback
    }
}

/// [`depth_preview`] with its colour bar below ([`with_colour_bar`]): the data pixels 1:1 at
/// the top left, the bar from `min` to `max` in metres and the non-finite colours under them.
pub fn depth_preview_with_bar(image: &ImageF32, min: f32, max: f32, caption: &str) -> ImageRgb8 {
    with_colour_bar(&depth_preview(image, min, max), min, max, caption)
}

/// Quantises a float image's first channel to 16 bits: `round(v × scale)` clamped to
/// 0..=65535; non-finite values become 0 (the "invalid" code).
pub fn to_u16_scaled(image: &ImageF32, scale: f32) -> ImageU16 {
    let stride = image.channels.max(1) as usize;
    let data = image
        .data
        .chunks(stride)
        .map(|px| {
            let s = px[0] * scale;
            if s.is_finite() {
                s.round().clamp(0.0, 65535.0) as u16
            } else {
                0
            }
        })
        .collect();
    ImageU16 { width: image.width, height: image.height, data }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png16_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub/depth.png");
        let image = ImageU16 { width: 3, height: 2, data: vec![0, 1, 255, 256, 40_000, 65_535] };
        write_u16(&path, &image).unwrap();
        assert_eq!(read_u16(&path).unwrap(), image);
    }

    #[test]
    fn rgb8_writes_and_size_is_checked() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.png");
        let image = ImageRgb8 { width: 2, height: 1, data: vec![255, 0, 0, 0, 0, 255] };
        write_rgb8(&path, &image).unwrap();
        let back = image::open(&path).unwrap().into_rgb8();
        assert_eq!(back.into_raw(), image.data);
        // An RGB file is not a 16-bit grey file.
        assert!(read_u16(&path).unwrap_err().to_string().contains("16-bit"));
        let bad = ImageU16 { width: 2, height: 2, data: vec![0; 3] };
        let err = write_u16(&dir.path().join("bad.png"), &bad).unwrap_err().to_string();
        assert!(err.contains("bad.png") && err.contains("3 values"), "{err}");
        assert!(!dir.path().join("bad.png").exists());
    }

    #[test]
    fn turbo_endpoints() {
        let lo = to_rgb8(turbo(0.0));
        let hi = to_rgb8(turbo(1.0));
        assert_ne!(lo, hi);
        // 0 is very dark (the polynomial gives about (35, 23, 27)), the low end then turns
        // blue, and 1 is dark red (red dominates blue and green).
        assert!(lo.iter().all(|&c| c < 60), "{lo:?}");
        let blue = to_rgb8(turbo(0.15));
        assert!(blue[2] > blue[0] && blue[2] > 150, "{blue:?}");
        assert!(hi[0] > hi[1] && hi[0] > hi[2], "{hi:?}");
        // The middle is bright green-yellow.
        let mid = to_rgb8(turbo(0.5));
        assert!(mid[1] > 200, "{mid:?}");
        assert_eq!(turbo(f32::NAN), turbo(0.0));
        assert_eq!(turbo(2.0), turbo(1.0));
    }

    #[test]
    fn depth_preview_conventions() {
        let data = vec![1.0, 5.0, f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 3.0];
        let image = ImageF32 { width: 3, height: 2, channels: 1, data };
        let p = depth_preview(&image, 1.0, 5.0);
        assert_eq!(p.data.len(), 18);
        let px = |i: usize| [p.data[3 * i], p.data[3 * i + 1], p.data[3 * i + 2]];
        assert_eq!(px(0), to_rgb8(turbo(1.0)), "near is red");
        assert_eq!(px(1), to_rgb8(turbo(0.1)), "far is blue");
        assert_eq!(px(2), NAN_RGB);
        assert_eq!(px(3), POS_INF_RGB);
        assert_eq!(px(4), NEG_INF_RGB);
        assert_eq!(px(5), to_rgb8(turbo(0.55)));
        // Degenerate range does not panic or divide by zero.
        let flat = depth_preview(&image, 2.0, 2.0);
        assert_eq!(flat.data.len(), 18);
    }

    #[test]
    fn u16_scaling() {
        let data = vec![0.0, 0.5, 1.0, 2.0, -1.0, f32::NAN, f32::INFINITY, 1.2345];
        let image = ImageF32 { width: 8, height: 1, channels: 1, data };
        let q = to_u16_scaled(&image, 65535.0);
        assert_eq!(q.data[..7], [0, 32768, 65535, 65535, 0, 0, 0]);
        let mm = to_u16_scaled(&image, 1000.0);
        assert_eq!(mm.data[7], 1235);
        assert_eq!(mm.data[3], 2000);
    }

    /// The colour bar strip keeps the preview 1:1 at the top left, and its bar shows at the
    /// column of a value the turbo colour that depth_preview gives that value: for 1..5 m on a
    /// 640-px strip (scale 2, columns 12..628), 2 m is at column 12 + 616/4 = 166, 4 m at 474.
    #[test]
    fn colour_bar_has_the_preview_colours() {
        let data = (0..640 * 4).map(|i| 1.0 + (i % 640) as f32 / 160.0).collect();
        let depth = ImageF32 { width: 640, height: 4, channels: 1, data };
        let preview = depth_preview(&depth, 1.0, 5.0);
        let out = with_colour_bar(&preview, 1.0, 5.0, "depth, m");
        assert_eq!(out.width, 640);
        assert!(out.height > 4 + 40 && out.height < 4 + 120, "strip height {}", out.height - 4);
        assert_eq!(out.data[..preview.data.len()], preview.data[..], "data pixels stay 1:1");
        let px = |x: u32, y: u32| {
            let i = 3 * (y * out.width + x) as usize;
            [out.data[i], out.data[i + 1], out.data[i + 2]]
        };
        let bar_row = 4 + 8 + 6; // preview rows + bar top + half the bar's 12 rows
        for (v, x) in [(2.0f32, 166), (4.0, 474), (1.0, 12), (5.0, 627)] {
            let t = (v - 1.0) / 4.0;
            let want = to_rgb8(turbo(1.0 - 0.9 * t));
            let got = px(x, bar_row);
            let close = got.iter().zip(want).all(|(a, b)| a.abs_diff(b) <= 6);
            assert!(close, "{v} m at column {x}: {got:?} vs {want:?}");
        }
        assert_eq!(px(3, bar_row), [255; 3], "white left of the bar");
        // The legend's swatches (16 px, grey rim) hold the non-finite colours: the caption
        // "depth, m" is 128 px, so the first swatch starts at 12 + 128 + 16 = 156, 20 rows below
        // the tick labels (top 4 + 28); the next at 156 + 24 + 144 + 16 = 340 ("no return").
        let legend_row = 4 + 28 + 24 + 8;
        assert_eq!(px(156 + 8, legend_row), NAN_RGB);
        assert_eq!(px(156, legend_row), [120; 3]);
        assert_eq!(px(340 + 8, legend_row), POS_INF_RGB);
    }

    /// A narrow preview (a 16-beam ring) gets a 200-px strip and keeps its pixels.
    #[test]
    fn colour_bar_on_narrow_preview() {
        let depth = ImageF32 { width: 16, height: 1, channels: 1, data: vec![f32::NAN; 16] };
        let out = with_colour_bar(&depth_preview(&depth, 0.0, 0.0), 0.0, 0.0, "m");
        assert_eq!(out.width, 200);
        assert_eq!(out.data[..3], NAN_RGB);
    }
}
