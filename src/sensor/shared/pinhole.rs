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
