//! A small canvas for plots people look at (sonar polar plots): lines, discs, arcs on RGB.

use crate::output::ImageRgb8;

/// An RGB canvas with a world window (x right, y up) mapped onto its pixels.
pub struct Canvas {
    width: u32,
    height: u32,
    data: Vec<u8>,
    centre: [f64; 2],
    metres_per_px: f64,
}

impl Canvas {
    /// A `width` × `height` canvas filled with `bg`, centred on world `centre` at
    /// `metres_per_px`.
    pub fn new(width: u32, height: u32, bg: [u8; 3], centre: [f64; 2], metres_per_px: f64) -> Canvas {
        let data = bg.iter().copied().cycle().take((width * height * 3) as usize).collect();
        Canvas { width, height, data, centre, metres_per_px }
    }

    /// World (x, y) → pixel (column, row).
    pub fn to_px(&self, p: [f64; 2]) -> [f64; 2] {
        [
            self.width as f64 / 2.0 + (p[0] - self.centre[0]) / self.metres_per_px,
            self.height as f64 / 2.0 - (p[1] - self.centre[1]) / self.metres_per_px,
        ]
    }

    fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as u32) < self.width && (y as u32) < self.height {
            let i = 3 * (y as usize * self.width as usize + x as usize);
            self.data[i..i + 3].copy_from_slice(&c);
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
        let steps = (((a1 - a0).abs() * r / self.metres_per_px).ceil() as usize).clamp(2, 4096);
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
}
