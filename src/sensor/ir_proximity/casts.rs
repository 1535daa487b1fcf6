//! The IR proximity sensor's casts: emitter rays, whose hits are checked for visibility from
//! each transducer's receiver lens. The four buffers and the two casts between their ray
//! passes (`make_rays`, `make_shadow_rays` with `src/sensor/shared/projector/shadow.wgsl`).

use crate::engine::{BindLayout, Buffer, Engine, Group, Pass};
use crate::error::{Error, Result};
use crate::layout::{GpuHit, GpuRay};
use crate::rays::{Layout, Query};
use crate::sensor::plugin::FrameCtx;

/// Emitter rays and their hits, and visibility rays toward the receivers and theirs.
pub struct ReceiverCasts {
    /// Emitter rays (binding 1).
    pub rays: Buffer,
    /// Their hits (binding 2).
    pub hits: Buffer,
    /// Visibility rays toward the receivers (binding 4).
    pub shadows: Buffer,
    /// Their hits (binding 5): a miss means the receiver sees the point.
    pub shadow_hits: Buffer,
    pixels: u32,
    width: u32,
}

impl ReceiverCasts {
    /// Buffers for `height` transducers of `width` rays each; fails when they do not fit one
    /// binding.
    pub fn new(engine: Engine, label: &str, width: u32, height: u32) -> Result<ReceiverCasts> {
        let n = width as u64 * height as u64;
        let (ray, hit) = (std::mem::size_of::<GpuRay>() as u64, std::mem::size_of::<GpuHit>() as u64);
        if n * ray.max(hit) > engine.max_binding_bytes() {
            return Err(Error::Limit(format!("{width}×{height} rays do not fit one binding of {}", engine.adapter())));
        }
        Ok(ReceiverCasts {
            rays: engine.storage(&format!("{label}.rays"), n * ray),
            hits: engine.storage(&format!("{label}.hits"), n * hit),
            shadows: engine.storage(&format!("{label}.shadows"), n * ray),
            shadow_hits: engine.storage(&format!("{label}.shadow_hits"), n * hit),
            pixels: n as u32,
            width,
        })
    }

    /// The sensor's pass group: `params` at binding 0, the emitter rays and hits at 1 and 2,
    /// the scene's materials at 3, the visibility rays and hits at 4 and 5, then `rest`.
    pub fn bind<'b>(
        &'b self,
        ctx: &FrameCtx<'b>,
        label: &str,
        layout: &'b BindLayout,
        params: &'b Buffer,
        rest: &[&'b Buffer],
    ) -> Group<'b> {
        let mut buffers = vec![params, &self.rays, &self.hits, &ctx.scene.materials, &self.shadows, &self.shadow_hits];
        buffers.extend_from_slice(rest);
        ctx.engine.bind(label, layout, &buffers)
    }

    /// Emitter rays, their closest hits, visibility rays, their any-hits.
    pub fn run(&self, ctx: &FrameCtx, bind: &Group, rays_pass: &Pass, shadow_pass: &Pass) -> Result<()> {
        let engine = ctx.engine;
        let layout = Layout::image(self.width);
        engine.dispatch(rays_pass, bind, self.pixels)?;
        engine.cast(ctx.caster, &self.rays, &self.hits, self.pixels, Query::Closest, layout)?;
        engine.dispatch(shadow_pass, bind, self.pixels)?;
        engine.cast(ctx.caster, &self.shadows, &self.shadow_hits, self.pixels, Query::Any, layout)
    }
}
