//! A small canvas for plots people look at (sonar polar plots, the striper's profile, colour
//! bars): lines, discs, arcs and 8×8 bitmap text (font8x8, so no system font is needed) on RGB.

use crate::product::image::ImageRgb8;

/// An RGB canvas with a world window (x right, y up) mapped onto its pixels.
pub struct Canvas {
    width: u32,
    height: u32,
    data: Vec<u8>,
    /// The world point at pixel `anchor`.
    centre: [f64; 2],
    /// Pixel (column, row) of `centre`.
    anchor: [f64; 2],
    /// World metres per pixel along x and along y.
    metres_per_px: [f64; 2],
}

/// Glyph cell of the bitmap font at scale 1, px.
pub const GLYPH_PX: u32 = 8;

impl Canvas {
    /// A `width` × `height` canvas filled with `bg`, centred on world `centre` at
    /// `metres_per_px`.
    pub fn new(width: u32, height: u32, bg: [u8; 3], centre: [f64; 2], metres_per_px: f64) -> Canvas {
        let data = bg.repeat((width * height) as usize);
        let anchor = [width as f64 / 2.0, height as f64 / 2.0];
        Canvas { width, height, data, centre, anchor, metres_per_px: [metres_per_px; 2] }
    }

    /// A `width` × `height` canvas filled with `bg` whose pixel box `px` (left, top, right,
    /// bottom edges) shows the world box `lo`..`hi`; x and y scales may differ.
    pub fn fit(width: u32, height: u32, bg: [u8; 3], px: [f64; 4], lo: [f64; 2], hi: [f64; 2]) -> Canvas {
        let mut c = Canvas::new(width, height, bg, [0.0; 2], 1.0);
        let span = |a: f64, b: f64| if b > a { b - a } else { 1.0 };
        c.metres_per_px = [span(lo[0], hi[0]) / (px[2] - px[0]), span(lo[1], hi[1]) / (px[3] - px[1])];
        c.centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
        c.anchor = [(px[0] + px[2]) / 2.0, (px[1] + px[3]) / 2.0];
        c
    }

    /// Width, px.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height, px.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// World (x, y) → pixel (column, row).
    pub fn to_px(&self, p: [f64; 2]) -> [f64; 2] {
        [
            self.anchor[0] + (p[0] - self.centre[0]) / self.metres_per_px[0],
            self.anchor[1] - (p[1] - self.centre[1]) / self.metres_per_px[1],
        ]
    }

    /// Sets pixel (column `x`, row `y`) to `c`; pixels off the canvas are ignored.
    pub fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as u32) < self.width && (y as u32) < self.height {
            let i = 3 * (y as usize * self.width as usize + x as usize);
            self.data[i..i + 3].copy_from_slice(&c);
        }
    }

    /// Fills the pixel rectangle with top-left (`x`, `y`) and size `w` × `h`.
    pub fn fill(&mut self, x: i64, y: i64, w: u32, h: u32, c: [u8; 3]) {
        for row in y..y + h as i64 {
            for col in x..x + w as i64 {
                self.put(col, row, c);
            }
        }
    }

    /// Copies `image` with its top-left corner at pixel (`x`, `y`).
    pub fn blit(&mut self, image: &ImageRgb8, x: i64, y: i64) {
        for (k, px) in image.data.chunks_exact(3).enumerate() {
            let (col, row) = ((k as u32 % image.width) as i64, (k as u32 / image.width) as i64);
            self.put(x + col, y + row, [px[0], px[1], px[2]]);
        }
    }

    /// Pixel width of `s` drawn at `scale` (one 8-px cell per character).
    pub fn text_width(s: &str, scale: u32) -> u32 {
        s.chars().count() as u32 * GLYPH_PX * scale
    }

    /// Draws `s` with its top-left corner at pixel (`x`, `y`), each font pixel a `scale` ×
    /// `scale` square (crisp at any integer scale). ASCII and Latin-1 (`°`, `±`, `×`…) are drawn;
    /// other characters show as '?'.
    pub fn text(&mut self, x: i64, y: i64, s: &str, c: [u8; 3], scale: u32) {
        let k = scale.max(1) as i64;
        for (i, ch) in s.chars().enumerate() {
            let glyph = match ch as usize {
                a @ 0..=0x7f => font8x8::legacy::BASIC_LEGACY[a],
                l @ 0xa0..=0xff => font8x8::legacy::LATIN_LEGACY[l - 0xa0],
                _ => font8x8::legacy::BASIC_LEGACY['?' as usize],
            };
            let x0 = x + i as i64 * GLYPH_PX as i64 * k;
            for (row, bits) in glyph.iter().enumerate() {
                for col in 0..8 {
                    if bits & (1 << col) != 0 {
                        self.fill(x0 + col * k, y + row as i64 * k, k as u32, k as u32, c);
                    }
                }
            }
        }
    }

    /// Draws legend `entries` at the places [`legend_layout`] gave them, `top` rows down.
    pub fn legend(&mut self, entries: &[Entry], places: &[[u32; 2]], top: i64, scale: u32) {
        let glyph = GLYPH_PX * scale;
        for ((mark, words), at) in entries.iter().zip(places) {
            let (mut x, y) = (at[0] as i64, top + at[1] as i64);
            if let Some(mark) = mark {
                match *mark {
                    Mark::Swatch(c) => {
                        self.fill(x, y, glyph, glyph, [120; 3]);
                        self.fill(x + 1, y + 1, glyph - 2, glyph - 2, c);
                    }
                    Mark::Line(c) => self.fill(x, y + (glyph / 2 - scale) as i64, glyph, 2 * scale, c),
                    Mark::Dot(c) => {
                        let r = glyph as f64 / 4.0;
                        for dy in -(r as i64)..=r as i64 {
                            for dx in -(r as i64)..=r as i64 {
                                if (dx * dx + dy * dy) as f64 <= r * r {
                                    self.put(x + (glyph / 2) as i64 + dx, y + (glyph / 2) as i64 + dy, c);
                                }
                            }
                        }
                    }
                }
                x += (glyph + glyph / 2) as i64;
            }
            self.text(x, y, words, [0; 3], scale);
        }
    }

    /// A line between world points, `thick` pixels wide.
    pub fn line(&mut self, a: [f64; 2], b: [f64; 2], c: [u8; 3], thick: u32) {
        let (pa, pb) = (self.to_px(a), self.to_px(b));
        let n = ((pb[0] - pa[0]).abs().max((pb[1] - pa[1]).abs()).ceil() as usize).clamp(1, 100_000);
        let r = thick as i64 / 2;
        for k in 0..=n {
            let s = k as f64 / n as f64;
            let x = (pa[0] + s * (pb[0] - pa[0])).round() as i64;
            let y = (pa[1] + s * (pb[1] - pa[1])).round() as i64;
            for dy in -r..=r {
                for dx in -r..=r {
                    self.put(x + dx, y + dy, c);
                }
            }
        }
    }

    /// A filled disc of `radius_px` pixels at a world point.
    pub fn disc(&mut self, p: [f64; 2], radius_px: f64, c: [u8; 3]) {
        let q = self.to_px(p);
        let r = radius_px.ceil() as i64;
        for dy in -r..=r {
            for dx in -r..=r {
                if ((dx * dx + dy * dy) as f64) <= radius_px * radius_px {
                    self.put(q[0].round() as i64 + dx, q[1].round() as i64 + dy, c);
                }
            }
        }
    }

    /// An arc of radius `r` (m) around world point `o` from angle `a0` to `a1` (rad, CCW from x).
    pub fn arc(&mut self, o: [f64; 2], r: f64, a0: f64, a1: f64, c: [u8; 3], thick: u32) {
        let steps =
            (((a1 - a0).abs() * r / self.metres_per_px[0].min(self.metres_per_px[1])).ceil() as usize).clamp(2, 4096);
        let pt = |a: f64| [o[0] + r * a.cos(), o[1] + r * a.sin()];
        for k in 0..steps {
            let (s0, s1) = (k as f64 / steps as f64, (k + 1) as f64 / steps as f64);
            self.line(pt(a0 + s0 * (a1 - a0)), pt(a0 + s1 * (a1 - a0)), c, thick);
        }
    }

    /// The finished image.
    pub fn into_image(self) -> ImageRgb8 {
        ImageRgb8 { width: self.width, height: self.height, data: self.data }
    }
}

/// How a legend entry shows its colour.
#[derive(Clone, Copy, Debug)]
pub enum Mark {
    /// A filled square with a grey rim (a colour of an image).
    Swatch([u8; 3]),
    /// A short thick line (a line or arc of a plot).
    Line([u8; 3]),
    /// A disc (a point of a plot).
    Dot([u8; 3]),
}

/// A legend entry: its mark (none for a caption) and its words.
pub type Entry<'a> = (Option<Mark>, &'a str);

/// Top-left corners of legend `entries` laid out left to right from column `x0`, row 0, at
/// text `scale`, wrapped so that none passes column `width` (unless alone on its line), and
/// the rows they take (a line is a glyph and half a glyph high).
pub fn legend_layout(entries: &[Entry], x0: u32, width: u32, scale: u32) -> (Vec<[u32; 2]>, u32) {
    let glyph = GLYPH_PX * scale;
    let line = glyph + glyph / 2;
    let (mut x, mut y) = (x0, 0);
    let mut places = Vec::with_capacity(entries.len());
    for (mark, words) in entries {
        let w = if mark.is_some() { glyph + glyph / 2 } else { 0 } + Canvas::text_width(words, scale);
        if x + w > width && x > x0 {
            (x, y) = (x0, y + line);
        }
        places.push([x, y]);
        x += w + glyph;
    }
    (places, y + line)
}

/// Tick values for an axis from `lo` to `hi`: multiples of a 1, 2 or 5 × 10ⁿ step, at most
/// `max_ticks` of them (at least two where `hi > lo`), and that step.
pub fn ticks(lo: f64, hi: f64, max_ticks: usize) -> (Vec<f64>, f64) {
    if !lo.is_finite() || !hi.is_finite() || hi <= lo {
        return (vec![lo], 1.0);
    }
    let rough = (hi - lo) / max_ticks.max(2) as f64;
    let p = 10f64.powf(rough.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * p).find(|&s| s >= rough).unwrap_or(10.0 * p);
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    ((first..=last).map(|k| k as f64 * step).collect(), step)
}

/// A tick label for `v` with as many decimals as `step` needs ("0.05", "2", "-0.10").
pub fn tick_label(v: f64, step: f64) -> String {
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    let v = if v.abs() < step * 1e-6 { 0.0 } else { v };
    format!("{v:.decimals$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// World y up is image row up: a point 1 m above the centre lands 10 px above it at 0.1 m/px.
    #[test]
    fn world_to_pixels() {
        let c = Canvas::new(100, 100, [0; 3], [2.0, 3.0], 0.1);
        assert_eq!(c.to_px([2.0, 3.0]), [50.0, 50.0]);
        assert_eq!(c.to_px([3.0, 4.0]), [60.0, 40.0]);
        let mut c = c;
        c.line([2.0, 3.0], [3.0, 3.0], [255, 0, 0], 1);
        let img = c.into_image();
        let px = |x: usize, y: usize| &img.data[3 * (y * 100 + x)..3 * (y * 100 + x) + 3];
        assert_eq!(px(55, 50), &[255, 0, 0]);
        assert_eq!(px(55, 52), &[0, 0, 0]);
    }

    /// Ticks are round numbers inside the range; labels have the step's decimals.
    #[test]
    fn ticks_and_labels() {
        let (t, step) = ticks(0.35, 4.2, 8);
        assert!((step - 0.5).abs() < 1e-12, "{step}");
        assert_eq!(t.first().copied(), Some(0.5));
        assert_eq!(t.last().copied(), Some(4.0));
        let (t, step) = ticks(-0.12, 0.11, 5);
        assert!((step - 0.05).abs() < 1e-12, "{step}");
        let want = [-0.1, -0.05, 0.0, 0.05, 0.1];
        assert!(t.len() == 5 && t.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-12), "{t:?}");
        assert_eq!(tick_label(-0.1, 0.05), "-0.10");
        assert_eq!(tick_label(2.0, 1.0), "2");
        assert_eq!(tick_label(-1e-17, 0.05), "0.00");
    }

    /// A glyph is drawn pixel-exact: 'I' at scale 2 has its font pixels as 2 × 2 squares, and
    /// nothing lands outside its 16 × 16 cell.
    #[test]
    fn text_is_bitmap_exact() {
        let mut c = Canvas::new(40, 20, [255; 3], [0.0; 2], 1.0);
        c.text(2, 2, "I", [0; 3], 2);
        let img = c.into_image();
        let dark = |x: usize, y: usize| img.data[3 * (y * 40 + x)] == 0;
        let glyph = font8x8::legacy::BASIC_LEGACY['I' as usize];
        for y in 0..20 {
            for x in 0..40 {
                let inside = (2..18).contains(&x) && (2..18).contains(&y);
                let want = inside && glyph[(y - 2) / 2] & (1 << ((x - 2) / 2)) != 0;
                assert_eq!(dark(x, y), want, "pixel ({x}, {y})");
            }
        }
        assert_eq!(Canvas::text_width("ring 0", 1), 48);
    }

    /// `fit` maps the world box's corners onto the pixel box's corners, scales per axis.
    #[test]
    fn fit_maps_box_to_box() {
        let c = Canvas::fit(200, 100, [0; 3], [20.0, 10.0, 180.0, 90.0], [-1.0, 0.0], [1.0, 0.2]);
        assert_eq!(c.to_px([-1.0, 0.2]), [20.0, 10.0]);
        let p = c.to_px([1.0, 0.0]);
        assert!((p[0] - 180.0).abs() < 1e-9 && (p[1] - 90.0).abs() < 1e-9, "{p:?}");
    }
}
