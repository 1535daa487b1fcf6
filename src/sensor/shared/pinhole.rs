//! The pinhole keys the depth cameras share (structured light, time of flight, stereo): a focal
//! length given as `fx` or as `hfov_deg`, then `fy`, `cx` and `cy`, each optional over the
//! preset's values.

use crate::error::Result;
use crate::keys::Ctx;

/// Focal length (px) of a `width`-px image with horizontal field of view `hfov_deg`.
pub fn focal(width: u32, hfov_deg: f64) -> f64 {
    width as f64 / 2.0 / (hfov_deg.to_radians() / 2.0).tan()
}

/// The optional pinhole keys of a `[[sensor]]` table.
#[derive(Debug, Clone, Copy, Default)]
pub struct PinholeKeys {
    /// `fx`, px.
    pub fx: Option<f64>,
    /// `hfov_deg` (not with `fx`).
    pub hfov_deg: Option<f64>,
    /// `fy`, px.
    pub fy: Option<f64>,
    /// `cx`, px.
    pub cx: Option<f64>,
    /// `cy`, px.
    pub cy: Option<f64>,
}

impl PinholeKeys {
    /// Applies the keys given to `[fx, fy, cx, cy]` of a `width`-px image: `fx` or `hfov_deg`
    /// sets both focal lengths, then `fy`, `cx`, `cy` override theirs. Errors name the key and
    /// what it allows.
    pub fn apply(&self, ctx: &Ctx, width: u32, k: [&mut f64; 4]) -> Result<()> {
        let [fx, fy, cx, cy] = k;
        match (self.fx, self.hfov_deg) {
            (Some(_), Some(_)) => return Err(ctx.err("fx", "give `fx` or `hfov_deg`, not both")),
            (Some(f), None) => {
                ctx.range("fx", f, 1e-3, 1e6)?;
                (*fx, *fy) = (f, f);
            }
            (None, Some(h)) => {
                if !(h > 0.0 && h < 180.0) {
                    return Err(ctx.err("hfov_deg", format!("{h} is out of range: allowed 0 < hfov_deg < 180")));
                }
                *fx = focal(width, h);
                *fy = *fx;
            }
            (None, None) => {}
        }
        ctx.set(fy, self.fy, "fy", 1e-3, 1e6)?;
        ctx.set(cx, self.cx, "cx", -1e5, 1e5)?;
        ctx.set(cy, self.cy, "cy", -1e5, 1e5)
    }
}
