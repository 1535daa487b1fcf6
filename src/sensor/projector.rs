//! What the structured-light camera and the light striper share: a camera whose hits are
//! checked for visibility from a projector. The four buffers and the two casts between their
//! ray passes (`make_rays`, `make_shadow_rays` with `shaders/shared/projector.wgsl`).

use crate::cast::{Layout, Query};
use crate::error::{Error, Result};
use crate::gpu::layout::{GpuHit, GpuRay};
use crate::gpu::Gpu;
use crate::sensor::FrameCtx;

/// Camera rays and their hits, and shadow rays toward the projector and theirs.
pub struct ProjectorCasts {
    /// Camera rays (binding 1 of both shaders).
    pub rays: wgpu::Buffer,
    /// Their hits (binding 2).
    pub hits: wgpu::Buffer,
    /// Visibility rays toward the projector (binding 4).
    pub shadows: wgpu::Buffer,
    /// Their hits (binding 5): a miss means the projector lights the point.
    pub shadow_hits: wgpu::Buffer,
    pixels: u32,
    width: u32,
}

impl ProjectorCasts {
    /// Buffers for a `width` × `height` camera; fails when they do not fit one binding.
    pub fn new(gpu: &Gpu, label: &str, width: u32, height: u32) -> Result<ProjectorCasts> {
        let n = width as u64 * height as u64;
        let (ray, hit) = (std::mem::size_of::<GpuRay>() as u64, std::mem::size_of::<GpuHit>() as u64);
        if n * ray.max(hit) > gpu.max_binding_bytes() {
            return Err(Error::Limit(format!("{width}×{height} rays do not fit one binding of {}", gpu.info.name)));
        }
        Ok(ProjectorCasts {
            rays: gpu.storage(&format!("{label}.rays"), n * ray),
            hits: gpu.storage(&format!("{label}.hits"), n * hit),
            shadows: gpu.storage(&format!("{label}.shadows"), n * ray),
            shadow_hits: gpu.storage(&format!("{label}.shadow_hits"), n * hit),
            pixels: n as u32,
            width,
        })
    }

    /// Camera rays, their closest hits, shadow rays, their any-hits.
    pub fn run(
        &self,
        ctx: &FrameCtx,
        bind: &wgpu::BindGroup,
        rays_pass: &wgpu::ComputePipeline,
        shadow_pass: &wgpu::ComputePipeline,
    ) -> Result<()> {
        let gpu = ctx.gpu;
        let layout = Layout::image(self.width);
        gpu.dispatch("rangesim.projector.rays", rays_pass, bind, self.pixels);
        ctx.caster.cast_device(gpu, &self.rays, &self.hits, self.pixels, Query::Closest, layout)?;
        gpu.dispatch("rangesim.projector.shadow_rays", shadow_pass, bind, self.pixels);
        ctx.caster.cast_device(gpu, &self.shadows, &self.shadow_hits, self.pixels, Query::Any, layout)
    }
}
