//! The one ray-cast core on the GPU: BVH and triangles uploaded once, rays in, hits out, in
//! batches that fit the device's binding and dispatch limits. Shader: `shaders/raycast.wgsl`.

use crate::accel::pack::PackedBvh;
use crate::error::{Error, Result};
use crate::gpu::context::{Binding, Gpu};
use crate::gpu::shaders::{ShaderSource, TRAVERSE, TYPES};
use crate::layout::{GpuCastParams, GpuHit, GpuRay};
use crate::rays::{Layout, Query};

const RAY_BYTES: u64 = std::mem::size_of::<GpuRay>() as u64;
const HIT_BYTES: u64 = std::mem::size_of::<GpuHit>() as u64;

/// The cast core's shader: the CWBVH traversal over a batch of rays.
pub const SHADER: ShaderSource = ShaderSource {
    name: "raycast.wgsl",
    body: include_str!("../../shaders/raycast.wgsl"),
    includes: &[&TYPES, &TRAVERSE],
};

/// The WGSL traversal with the scene's BVH resident on the device.
pub struct RayCaster {
    nodes: wgpu::Buffer,
    triangles: wgpu::Buffer,
    params: wgpu::Buffer,
    layout: wgpu::BindGroupLayout,
    closest: wgpu::ComputePipeline,
    any: wgpu::ComputePipeline,
    batch: u32,
}

impl RayCaster {
    /// Uploads the packed BVH and builds the cast pipelines.
    pub fn new(gpu: &Gpu, bvh: &PackedBvh) -> Result<RayCaster> {
        let max = gpu.max_binding_bytes();
        let node_bytes = std::mem::size_of_val(bvh.nodes.as_slice()) as u64;
        let tri_bytes = std::mem::size_of_val(bvh.triangles.as_slice()) as u64;
        if node_bytes > max || tri_bytes > max {
            return Err(Error::Limit(format!(
                "the scene needs {} MiB of BVH nodes and {} MiB of triangles in single bindings; \
                 {} allows {} MiB",
                node_bytes >> 20,
                tri_bytes >> 20,
                gpu.info.name,
                max >> 20
            )));
        }
        let none = wgpu::BufferUsages::empty();
        let layout = gpu.layout(
            "rangesim.raycast",
            &[Binding::Read, Binding::Read, Binding::Read, Binding::ReadWrite, Binding::Uniform],
        );
        let module = gpu.shader(&SHADER);
        // Rays per batch: what one binding holds, a multiple of 1024 so offsets stay aligned.
        let batch = ((max / HIT_BYTES.max(RAY_BYTES)).min(1 << 22) as u32 / 1024 * 1024).max(1024);
        Ok(RayCaster {
            nodes: gpu.storage_init("rangesim.bvh_nodes", bytemuck::cast_slice(&bvh.nodes), none),
            triangles: gpu.storage_init("rangesim.bvh_triangles", bytemuck::cast_slice(&bvh.triangles), none),
            params: gpu.uniform("rangesim.cast_params", std::mem::size_of::<GpuCastParams>() as u64),
            closest: gpu.pipeline_with("rangesim.raycast.closest", &module, "cast_rays", &layout, &[("ANY_HIT", 0.0)]),
            any: gpu.pipeline_with("rangesim.raycast.any", &module, "cast_rays", &layout, &[("ANY_HIT", 1.0)]),
            layout,
            batch,
        })
    }

    /// Rays per dispatch (set from the device's binding limit).
    pub fn batch_rays(&self) -> u32 {
        self.batch
    }

    /// Sets the rays per dispatch (rounded down to a multiple of 1024, at least 1024), e.g. to
    /// exercise batching on small inputs; never above what the device allows.
    pub fn set_batch_rays(&mut self, rays: u32) {
        self.batch = (rays / 1024 * 1024).clamp(1024, self.batch);
    }

    /// Casts `count` rays from device buffer `rays` into `hits` (both at offset 0). With an
    /// image layout, and when the cast fits one batch, each workgroup takes one tile of the
    /// image, so that neighbouring invocations trace neighbouring rays.
    pub fn cast(
        &self,
        gpu: &Gpu,
        rays: &wgpu::Buffer,
        hits: &wgpu::Buffer,
        count: u32,
        query: Query,
        layout: Layout,
    ) -> Result<()> {
        let pipeline = match query {
            Query::Closest => &self.closest,
            Query::Any => &self.any,
        };
        let (width, tile_width) = match layout {
            Layout::Image { width, tile_width } if count <= self.batch && (1..=64).contains(&tile_width) => {
                (width.min(count), tile_width)
            }
            _ => (0, 1),
        };
        let mut first = 0u32;
        while first < count {
            let n = (count - first).min(self.batch);
            let invocations = if width == 0 {
                n
            } else {
                let bands = n.div_ceil(width).div_ceil(64 / tile_width);
                bands * width.div_ceil(tile_width) * 64
            };
            let params = GpuCastParams { count: n, width, tile_width, _pad: 0 };
            gpu.queue.write_buffer(&self.params, 0, bytemuck::bytes_of(&params));
            fn range(buf: &wgpu::Buffer, first: u32, n: u32, stride: u64) -> wgpu::BindingResource<'_> {
                wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer: buf,
                    offset: first as u64 * stride,
                    size: wgpu::BufferSize::new(n as u64 * stride),
                })
            }
            let bind = gpu.bind(
                "rangesim.raycast",
                &self.layout,
                &[
                    self.nodes.as_entire_binding(),
                    self.triangles.as_entire_binding(),
                    range(rays, first, n, RAY_BYTES),
                    range(hits, first, n, HIT_BYTES),
                    self.params.as_entire_binding(),
                ],
            );
            gpu.dispatch("rangesim.raycast", pipeline, &bind, invocations);
            first += n;
        }
        Ok(())
    }

    /// Casts rays from host memory and returns the hits in host memory.
    pub fn cast_host(&self, gpu: &Gpu, rays: &[GpuRay], query: Query, layout: Layout) -> Result<Vec<GpuHit>> {
        if rays.is_empty() {
            return Ok(Vec::new());
        }
        let count = u32::try_from(rays.len()).map_err(|_| Error::Limit("more than 2^32 rays in one cast".into()))?;
        let span = crate::profile::span("cast: rays to the device");
        let ray_buf = gpu.storage_init("rangesim.rays", bytemuck::cast_slice(rays), wgpu::BufferUsages::empty());
        drop(span);
        let hit_buf = gpu.storage("rangesim.hits", count as u64 * HIT_BYTES);
        self.cast(gpu, &ray_buf, &hit_buf, count, query, layout)?;
        let bytes = gpu.read_back(&hit_buf, 0, count as u64 * HIT_BYTES)?;
        Ok(bytemuck::pod_collect_to_vec(&bytes))
    }
}

#[cfg(test)]
mod tests {
    use std::mem::size_of;

    use super::*;
    use crate::gpu::shaders::check_layout;
    use crate::layout::*;

    #[test]
    fn core_structs_match() {
        check_layout!(&SHADER, "Ray", GpuRay, [("origin", origin), ("tmin", tmin), ("dir", dir), ("tmax", tmax)]);
        check_layout!(
            &SHADER,
            "Hit",
            GpuHit,
            [("t", t), ("prim", prim), ("u", u), ("v", v), ("normal", normal), ("material", material)]
        );
        check_layout!(
            &SHADER,
            "CwNode",
            GpuCwNode,
            [
                ("p", p),
                ("e_imask", e),
                ("child_base", child_base_idx),
                ("prim_base", primitive_base_idx),
                ("child_meta", child_meta),
                ("x", child_min_x),
                ("y", child_min_y),
                ("z", child_min_z),
            ]
        );
        check_layout!(
            &SHADER,
            "Triangle",
            GpuTriangle,
            [("v0", v0), ("material", material), ("v1", v1), ("object", object), ("v2", v2), ("prim", prim)]
        );
        check_layout!(
            &SHADER,
            "CastParams",
            GpuCastParams,
            [("count", count), ("width", width), ("tile_width", tile_width)]
        );
        check_layout!(
            &SHADER,
            "Material",
            GpuMaterial,
            [
                ("reflectivity", reflectivity),
                ("specularity", specularity),
                ("specular_exponent", specular_exponent),
                ("transmission", transmission),
                ("acoustic_reflectivity", acoustic_reflectivity),
                ("acoustic_roughness", acoustic_roughness),
                ("texture", texture),
            ]
        );
    }

    /// Byte sizes the packers and shaders rely on.
    #[test]
    fn byte_sizes() {
        assert_eq!(size_of::<GpuRay>(), 32);
        assert_eq!(size_of::<GpuHit>(), 32);
        assert_eq!(size_of::<GpuCwNode>(), 80);
        assert_eq!(size_of::<GpuTriangle>(), 48);
        assert_eq!(size_of::<GpuMaterial>(), 32);
        assert_eq!(size_of::<GpuTexture>(), 32);
    }
}
