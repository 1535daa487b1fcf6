//! The pinhole keys the depth cameras share (structured light, time of flight, stereo): a focal
//! length given as `fx` or as `hfov_deg`, then `fy`, `cx` and `cy`, each optional over the
//! preset's values.

use crate::error::Result;
use crate::keys::table::{between, key_table, num};
use crate::keys::Ctx;
pub use crate::product::intrinsics::focal;
use crate::product::Intrinsics;

key_table! {
    /// The optional pinhole keys of a `[[sensor]]` table (embedded by the depth cameras).
    pub struct PinholeKeys("pinhole") {
        fx: f64, "px", "the preset's, scaled with `width`", num(1e-3, 1e6),
            "horizontal focal length, `fy` too unless given (not with `hfov_deg`)";
        hfov_deg: f64, "°", "the preset's", between(0.0, 180.0),
            "horizontal field of view: sets `fx` and `fy` from `width` (not with `fx`)";
        fy: f64, "px", "`fx`", num(1e-3, 1e6), "vertical focal length";
        cx: f64, "px", "width / 2", num(-1e5, 1e5), "principal point, x (pixel centres at +0.5)";
        cy: f64, "px", "height / 2", num(-1e5, 1e5), "principal point, y";
    }
}

impl PinholeKeys {
    /// The keys that give `k`'s focal lengths and principal point.
    pub fn of(k: &Intrinsics) -> PinholeKeys {
        PinholeKeys { fx: Some(k.fx), hfov_deg: None, fy: Some(k.fy), cx: Some(k.cx), cy: Some(k.cy) }
    }

    /// Applies the keys given to `k`: `fx` or `hfov_deg` sets both focal lengths, then `fy`,
    /// `cx`, `cy` override theirs. Fails when both `fx` and `hfov_deg` are given (the ranges
    /// were checked when the keys were read).
    pub fn apply(&self, ctx: &Ctx, k: &mut Intrinsics) -> Result<()> {
        match (self.fx, self.hfov_deg) {
            (Some(_), Some(_)) => return Err(ctx.err("fx", "give `fx` or `hfov_deg`, not both")),
            (Some(f), None) => (k.fx, k.fy) = (f, f),
            (None, Some(h)) => {
                k.fx = focal(k.width, h);
                k.fy = k.fx;
            }
            (None, None) => {}
        }
        k.fy = self.fy.unwrap_or(k.fy);
        k.cx = self.cx.unwrap_or(k.cx);
        k.cy = self.cy.unwrap_or(k.cy);
        Ok(())
    }
}

/// Most readings a depth image hands the sensors built on it (an occupancy grid): its pixels
/// are taken every `stride` px in both directions, the least stride that keeps them below this.
pub const MAX_DEPTH_READINGS: u32 = 20_000;

/// A depth image's pixels (depth along the optical axis, m; NaN or 0: none) as readings along
/// their rays from the optical centre, in the sensor frame (the optical frame's axes as
/// [`crate::product::topic::optical`]), every `stride` px so that at most
/// [`MAX_DEPTH_READINGS`] are given; the ray of pixel (u, v) through its centre,
/// ((u + ½ − cx)/fx, (v + ½ − cy)/fy, 1) (the images are undistorted).
pub fn depth_readings(
    depth: &crate::product::ImageF32,
    k: &Intrinsics,
    max_range_m: f64,
) -> crate::sensor::plugin::Readings {
    let (w, h) = (depth.width, depth.height);
    let stride = ((w as f64 * h as f64 / MAX_DEPTH_READINGS as f64).sqrt().ceil() as u32).max(1);
    let optical = crate::product::topic::optical();
    let mut beams = Vec::new();
    for v in (stride / 2..h).step_by(stride as usize) {
        for u in (stride / 2..w).step_by(stride as usize) {
            let z = depth.data[(v * w + u) as usize] as f64;
            let ray = glam::DVec3::new((u as f64 + 0.5 - k.cx) / k.fx, (v as f64 + 0.5 - k.cy) / k.fy, 1.0);
            let range_m = if z.is_finite() && z > 0.0 { z * ray.length() } else { f64::INFINITY };
            beams.push(crate::sensor::plugin::BeamReading {
                origin: glam::DVec3::ZERO,
                axis: optical.rotation * ray.normalize(),
                range_m,
            });
        }
    }
    crate::sensor::plugin::Readings { half_angle_rad: 0.0, max_range_m, resolution_m: 0.0, beams }
}

#[cfg(test)]
mod depth_tests {
    use super::*;

    /// A 4 × 2 image 2 m deep everywhere (fx = fy = 2, principal point (2, 1)): stride 1, eight
    /// beams; pixel (3, 0) looks along ((3.5 − 2)/2, (0.5 − 1)/2, 1) = (0.75, −0.25, 1) in the
    /// optical frame, i.e. forward 1, left −0.75, up 0.25 in the sensor frame, its range
    /// 2 · |(0.75, −0.25, 1)| = 2 · 1.2748 = 2.5495 m; a NaN pixel reads +inf.
    #[test]
    fn depth_pixels_become_readings_along_their_rays() {
        let mut data = vec![2.0f32; 8];
        data[0] = f32::NAN;
        let depth = crate::product::ImageF32 { width: 4, height: 2, channels: 1, data };
        let k = Intrinsics { width: 4, height: 2, fx: 2.0, fy: 2.0, cx: 2.0, cy: 1.0, distortion: [0.0; 4] };
        let r = depth_readings(&depth, &k, 5.0);
        assert_eq!(r.beams.len(), 8);
        assert!(r.beams[0].range_m.is_infinite());
        let b = r.beams[3];
        assert!((b.range_m - 2.0 * (0.75f64 * 0.75 + 0.0625 + 1.0).sqrt()).abs() < 1e-9);
        let n = (0.75f64 * 0.75 + 0.0625 + 1.0).sqrt();
        assert!((b.axis - glam::DVec3::new(1.0, -0.75, 0.25) / n).length() < 1e-9, "{:?}", b.axis);
    }
}
