//! A pinhole camera's intrinsics, as every camera-like sensor resolves its keys into them and as
//! a published image carries them, and the optical frame its images are in.

use crate::pose::Pose;

/// Pinhole intrinsics in rangesim's convention (pixel centres at +0.5) and Brown–Conrady
/// k1, k2, p1, p2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Image width, px.
    pub width: u32,
    /// Image rows.
    pub height: u32,
    /// Horizontal focal length, px.
    pub fx: f64,
    /// Vertical focal length, px.
    pub fy: f64,
    /// Principal point, px, pixel centres at +0.5.
    pub cx: f64,
    /// Principal point row.
    pub cy: f64,
    /// k1, k2, p1, p2.
    pub distortion: [f64; 4],
}

/// A camera's optical frame in its body frame (z forward, x right, y down; REP 103).
pub fn optical() -> Pose {
    Pose::from_rpy([0.0; 3], [-std::f64::consts::FRAC_PI_2, 0.0, -std::f64::consts::FRAC_PI_2])
}

impl Intrinsics {
    /// A distortion-free camera of `width` × `height` with focal length `f` (both axes) and
    /// the principal point at the image centre.
    pub fn centred(width: u32, height: u32, f: f64) -> Intrinsics {
        let (cx, cy) = (width as f64 / 2.0, height as f64 / 2.0);
        Intrinsics { width, height, fx: f, fy: f, cx, cy, distortion: [0.0; 4] }
    }

    /// A distortion-free camera of `width` × `height` with horizontal field of view `hfov_deg`.
    pub fn from_hfov(width: u32, height: u32, hfov_deg: f64) -> Intrinsics {
        Intrinsics::centred(width, height, focal(width, hfov_deg))
    }

    /// The same camera at `width` × `height`: focal lengths and principal point scaled with the
    /// width (cy with the height), so the horizontal field of view is kept.
    pub fn scaled(&self, width: u32, height: u32) -> Intrinsics {
        let (sx, sy) = (width as f64 / self.width as f64, height as f64 / self.height as f64);
        Intrinsics { width, height, fx: self.fx * sx, fy: self.fy * sx, cx: self.cx * sx, cy: self.cy * sy, ..*self }
    }

    /// The pixel position (x, y; pixel centres at +0.5) where the optical-frame point `q`
    /// images, through the Brown–Conrady distortion (OpenCV's forward model); `None` behind
    /// the camera.
    pub fn project(&self, q: glam::DVec3) -> Option<[f64; 2]> {
        if q.z <= 0.0 {
            return None;
        }
        let (x, y) = (q.x / q.z, q.y / q.z);
        let [k1, k2, p1, p2] = self.distortion;
        let r2 = x * x + y * y;
        let radial = 1.0 + k1 * r2 + k2 * r2 * r2;
        let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        Some([self.fx * xd + self.cx, self.fy * yd + self.cy])
    }

    /// `[fx, fy, cx, cy]` as the passes' parameter structs hold them.
    pub fn gpu(&self) -> [f32; 4] {
        [self.fx as f32, self.fy as f32, self.cx as f32, self.cy as f32]
    }
}

/// Focal length (px) of a `width`-px image with horizontal field of view `hfov_deg`.
pub fn focal(width: u32, hfov_deg: f64) -> f64 {
    width as f64 / 2.0 / (hfov_deg.to_radians() / 2.0).tan()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn optical_frame_axes() {
        let o = optical();
        let close = |a: glam::DVec3, b: glam::DVec3| (a - b).length() < 1e-12;
        assert!(close(o.rotation * glam::DVec3::Z, glam::DVec3::X), "optical z is forward");
        assert!(close(o.rotation * glam::DVec3::X, -glam::DVec3::Y), "optical x is right");
        assert!(close(o.rotation * glam::DVec3::Y, -glam::DVec3::Z), "optical y is down");
    }
}
