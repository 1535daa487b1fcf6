//! The one ray-cast core on the GPU: BVH and triangles uploaded once, rays in, hits out, in
//! batches that fit the device's binding and dispatch limits. Shader: `shaders/raycast.wgsl`.

use crate::accel::instances::{Instanced, Tlas};
use obvhs::cwbvh::node::CwBvhNode;

use crate::accel::pack::{self, PackedBvh};
use crate::error::{Error, Result};
use crate::gpu::context::{Binding, Gpu};
use crate::gpu::shaders::{ShaderSource, TRAVERSE, TYPES};
use crate::layout::{GpuCastParams, GpuHit, GpuInstance, GpuRay};
use crate::rays::{Layout, Query};

const RAY_BYTES: u64 = std::mem::size_of::<GpuRay>() as u64;
const HIT_BYTES: u64 = std::mem::size_of::<GpuHit>() as u64;

/// The cast core's shader: the CWBVH traversal over a batch of rays.
pub const SHADER: ShaderSource = ShaderSource {
    name: "raycast.wgsl",
    body: include_str!("../../shaders/raycast.wgsl"),
    includes: &[&TYPES, &TRAVERSE],
};

/// When the rays of a device cast are (see `Clock` of the packet kernel): `s0 + times[i] ·
/// scale` of the frame, clamped to 0..1; `s0` for all without a ray-time buffer.
#[derive(Debug, Clone, Copy)]
pub struct GpuClock<'a> {
    /// One f32 per ray: its time after the cast's base time, s.
    pub times: Option<&'a wgpu::Buffer>,
    /// The base time's fraction of the frame.
    pub s0: f32,
    /// Fraction of the frame per second.
    pub scale: f32,
}

impl GpuClock<'_> {
    /// Every ray at the frame's start.
    pub const START: GpuClock<'static> = GpuClock { times: None, s0: 0.0, scale: 0.0 };
}

/// The WGSL traversal with the scene's BVH resident on the device.
pub struct RayCaster {
    nodes: wgpu::Buffer,
    triangles: wgpu::Buffer,
    params: wgpu::Buffer,
    /// A two-level scene's instances in top-level leaf order (one unused element for a single
    /// tree).
    instances: wgpu::Buffer,
    /// Per instance (scene order): its mesh tree's root node and its first scene triangle.
    slots: Vec<(u32, u32)>,
    /// Where the top-level tree starts in `nodes` (after every mesh's tree, room for one node
    /// per instance), and the deepest mesh tree.
    tlas_root: u32,
    mesh_depth: usize,
    /// Whether node 0 is the static world's root.
    world: bool,
    /// Bound as the ray times of casts without them.
    no_times: wgpu::Buffer,
    layout: wgpu::BindGroupLayout,
    closest: wgpu::ComputePipeline,
    any: wgpu::ComputePipeline,
    batch: u32,
}

impl RayCaster {
    /// Uploads the packed BVH and builds the cast pipelines.
    pub fn new(gpu: &Gpu, bvh: &PackedBvh) -> Result<RayCaster> {
        Self::upload(gpu, bvh, true, Vec::new())
    }

    /// Uploads a two-level scene (the static world's tree, if any, then every mesh's) and
    /// places its instances as `tlas` has them.
    pub fn instanced(gpu: &Gpu, inst: &Instanced, tlas: &Tlas) -> Result<RayCaster> {
        let mut trees = Vec::with_capacity(inst.meshes.len() + 1);
        if let Some(w) = &inst.world {
            trees.push(pack::pack_part(w)?);
        }
        for m in &inst.meshes {
            trees.push(pack::pack_part(m)?);
        }
        let world = inst.world.is_some() as usize;
        let mesh_depth = trees[world..].iter().map(|t| t.depth).max().unwrap_or(0);
        let (mut packed, roots) = pack::concat(&trees);
        let slots = inst.instances.iter().map(|i| (roots[world + i.mesh as usize], i.prim_base)).collect();
        // The top-level tree's room: a wide tree of n one-instance leaves has at most n nodes.
        let tlas_root = packed.nodes.len() as u32;
        packed.nodes.resize(packed.nodes.len() + inst.instances.len(), Default::default());
        let mut rc = Self::upload(gpu, &packed, world == 1, slots)?;
        rc.tlas_root = tlas_root;
        rc.mesh_depth = mesh_depth;
        rc.place(gpu, tlas)?;
        Ok(rc)
    }

    fn upload(gpu: &Gpu, bvh: &PackedBvh, world: bool, slots: Vec<(u32, u32)>) -> Result<RayCaster> {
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
            &[
                Binding::Read,
                Binding::Read,
                Binding::Read,
                Binding::ReadWrite,
                Binding::Uniform,
                Binding::Read,
                Binding::Read,
            ],
        );
        let module = gpu.shader(&SHADER);
        // Rays per batch: what one binding holds, a multiple of 1024 so offsets stay aligned.
        let batch = ((max / HIT_BYTES.max(RAY_BYTES)).min(1 << 22) as u32 / 1024 * 1024).max(1024);
        let n = slots.len().max(1) as u64;
        let instanced = if slots.is_empty() { 0.0 } else { 1.0 };
        Ok(RayCaster {
            nodes: gpu.storage_init("rangesim.bvh_nodes", bytemuck::cast_slice(&bvh.nodes), none),
            triangles: gpu.storage_init("rangesim.bvh_triangles", bytemuck::cast_slice(&bvh.triangles), none),
            params: gpu.uniform("rangesim.cast_params", std::mem::size_of::<GpuCastParams>() as u64),
            instances: gpu.storage("rangesim.instances", n * std::mem::size_of::<GpuInstance>() as u64),
            no_times: gpu.storage("rangesim.ray_times", 16),
            slots,
            tlas_root: 0,
            mesh_depth: 0,
            world,
            closest: gpu.pipeline_with(
                "rangesim.raycast.closest",
                &module,
                "cast_rays",
                &layout,
                &[("ANY_HIT", 0.0), ("INSTANCED", instanced)],
            ),
            any: gpu.pipeline_with(
                "rangesim.raycast.any",
                &module,
                "cast_rays",
                &layout,
                &[("ANY_HIT", 1.0), ("INSTANCED", instanced)],
            ),
            layout,
            batch,
        })
    }

    /// Places the instances as `tlas` has them (a new frame): uploads the top-level tree (as a
    /// wide tree after the meshes') and the instances' transforms in its leaf order.
    pub fn place(&self, gpu: &Gpu, tlas: &Tlas) -> Result<()> {
        let wide = pack::pack_tlas(tlas);
        if wide.nodes.len() > self.slots.len().max(1) || tlas.to_local.len() != self.slots.len() {
            return Err(Error::Limit(format!(
                "a top-level tree of {} nodes over {} instances for a scene of {}",
                wide.nodes.len(),
                tlas.to_local.len(),
                self.slots.len()
            )));
        }
        pack::check_stack(wide.depth, self.mesh_depth)?;
        let nodes: Vec<_> =
            wide.nodes.iter().map(|n| CwBvhNode { child_base_idx: n.child_base_idx + self.tlas_root, ..*n }).collect();
        let instances: Vec<GpuInstance> = wide
            .order
            .iter()
            .map(|&i| {
                let xf = &tlas.to_local[i as usize];
                let (m, t) = (xf.matrix3.transpose(), xf.translation);
                let row = |k: usize| {
                    let r = m.col(k);
                    [r.x, r.y, r.z, t[k]]
                };
                let (root, prim_base) = self.slots[i as usize];
                let sw = &tlas.sweep[i as usize];
                GpuInstance {
                    to_local: [row(0), row(1), row(2)],
                    root,
                    prim_base,
                    moves: sw.moves() as u32,
                    _pad: 0,
                    q0: sw.q0.to_array(),
                    q1: sw.q1.to_array(),
                    p0: sw.p0.extend(0.0).to_array(),
                    p1: sw.p1.extend(0.0).to_array(),
                    k0: sw.k0.extend(1.0).to_array(),
                    k1: sw.k1.extend(1.0).to_array(),
                }
            })
            .collect();
        let at = self.tlas_root as u64 * std::mem::size_of::<CwBvhNode>() as u64;
        gpu.queue.write_buffer(&self.nodes, at, bytemuck::cast_slice(&nodes));
        gpu.queue.write_buffer(&self.instances, 0, bytemuck::cast_slice(&instances));
        Ok(())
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
        self.cast_timed(gpu, rays, hits, count, query, layout, GpuClock::START)
    }

    /// As [`RayCaster::cast`], each ray at its time on `clock`.
    #[allow(clippy::too_many_arguments)]
    pub fn cast_timed(
        &self,
        gpu: &Gpu,
        rays: &wgpu::Buffer,
        hits: &wgpu::Buffer,
        count: u32,
        query: Query,
        layout: Layout,
        clock: GpuClock,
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
            let params = GpuCastParams {
                count: n,
                width,
                tile_width,
                instances: self.slots.len() as u32,
                world: self.world as u32,
                timed: clock.times.is_some() as u32,
                s0: clock.s0,
                scale: clock.scale,
                tlas_root: self.tlas_root,
                _pad: [0; 3],
            };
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
                    self.instances.as_entire_binding(),
                    match clock.times {
                        Some(t) => range(t, first, n, 4),
                        None => self.no_times.as_entire_binding(),
                    },
                ],
            );
            gpu.dispatch("rangesim.raycast", pipeline, &bind, invocations);
            first += n;
        }
        Ok(())
    }

    /// Casts rays from host memory and returns the hits in host memory.
    pub fn cast_host(&self, gpu: &Gpu, rays: &[GpuRay], query: Query, layout: Layout) -> Result<Vec<GpuHit>> {
        self.cast_host_timed(gpu, rays, GpuClock::START, query, layout)
    }

    /// As [`RayCaster::cast_host`], each ray at its time on `clock`.
    pub fn cast_host_timed(
        &self,
        gpu: &Gpu,
        rays: &[GpuRay],
        clock: GpuClock,
        query: Query,
        layout: Layout,
    ) -> Result<Vec<GpuHit>> {
        if rays.is_empty() {
            return Ok(Vec::new());
        }
        let count = u32::try_from(rays.len()).map_err(|_| Error::Limit("more than 2^32 rays in one cast".into()))?;
        let span = crate::profile::span("cast: rays to the device");
        let ray_buf = gpu.storage_init("rangesim.rays", bytemuck::cast_slice(rays), wgpu::BufferUsages::empty());
        drop(span);
        let hit_buf = gpu.storage("rangesim.hits", count as u64 * HIT_BYTES);
        self.cast_timed(gpu, &ray_buf, &hit_buf, count, query, layout, clock)?;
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
            [
                ("count", count),
                ("width", width),
                ("tile_width", tile_width),
                ("instances", instances),
                ("world", world),
                ("timed", timed),
                ("s0", s0),
                ("scale", scale),
                ("tlas_root", tlas_root)
            ]
        );
        check_layout!(
            &SHADER,
            "Instance",
            GpuInstance,
            [
                ("to_local", to_local),
                ("root", root),
                ("prim_base", prim_base),
                ("moves", moves),
                ("q0", q0),
                ("q1", q1),
                ("p0", p0),
                ("p1", p1),
                ("k0", k0),
                ("k1", k1)
            ]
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
                ("color", color),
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
        assert_eq!(size_of::<GpuInstance>(), 160);
        assert_eq!(size_of::<GpuCastParams>(), 48);
        assert_eq!(size_of::<GpuMaterial>(), 32);
        assert_eq!(size_of::<GpuTexture>(), 32);
    }
}
