//! The cast stage: a batch of rays in, a batch of hits out, behind one seam. Sensors call
//! [`Caster`] and never know whether the WGSL traversal or the native CPU backend ran it, so
//! secondary rays (bounces, visibility) are just further casts.

use std::sync::Arc;

use glam::Vec3;

use crate::accel::instances::{Instanced, Part, Tlas};
use crate::accel::{pack, Accel, BuildStats};
use crate::cpu::packet::{Clock, PacketBvh};
use crate::error::{Error, Result};
/// The cast core's shader (the WGSL backend's traversal).
pub use crate::gpu::raycast::SHADER as RAYCAST_SHADER;
use crate::gpu::raycast::{GpuClock, RayCaster};
use crate::gpu::Gpu;
use crate::layout::{GpuHit, GpuRay};
pub use crate::rays::{Layout, Query};
use crate::scene::Scene;

/// Which implementation casts the rays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// WGSL traversal on the wgpu device.
    Gpu,
    /// Native CPU traversal on all cores.
    Cpu,
    /// The GPU when the adapter is a real GPU, else the CPU backend.
    Auto,
}

enum Imp {
    Gpu(RayCaster),
    Cpu(PacketBvh),
}

/// The cast stage of a run: the scene's acceleration structure on the chosen backend.
pub struct Caster {
    tree: Tree,
    imp: Imp,
    /// The CPU backend's hit vector for device casts, reused.
    hits: std::sync::Mutex<Vec<GpuHit>>,
}

/// What the backend casts against.
enum Tree {
    /// One tree over the whole scene: its build figures, and the build itself unless the CPU
    /// backend's packet tree took it apart (its records then hold the only triangles).
    One { build: BuildStats, accel: Option<Arc<Accel>> },
    /// A two-level scene, every triangle in the world frame as last placed, and the frame its
    /// instances sweep (start and length, s).
    Two { inst: Box<Instanced>, triangles: Vec<[Vec3; 3]>, build: BuildStats, frame: (f64, f64) },
}

/// When the rays of a cast are: at scene time `base_s` (s; `None`: the frame's start), each
/// plus its offset in `times` (s, one per ray) when given. Only moving objects care: each is
/// cast where it is at its ray's time within the frame ([`Caster::place`]).
#[derive(Debug, Clone, Copy)]
pub struct When<T> {
    /// The cast's base time, scene seconds.
    pub base_s: Option<f64>,
    /// Per ray, its time after the base, s.
    pub times: Option<T>,
}

impl<T> When<T> {
    /// Every ray at the frame's start.
    pub const START: When<T> = When { base_s: None, times: None };
}

const HIT_BYTES: u64 = std::mem::size_of::<GpuHit>() as u64;
const RAY_BYTES: u64 = std::mem::size_of::<GpuRay>() as u64;

impl Caster {
    /// Prepares `backend` (auto resolved against `gpu`) for `accel` built from `scene`; without a
    /// device only the CPU backend can be had.
    pub fn new(gpu: Option<&Gpu>, accel: Arc<Accel>, scene: &Scene, backend: Backend) -> Result<Caster> {
        Self::with_materials(gpu, accel, &scene.material, &scene.object, backend)
    }

    /// The cast stage of `scene` with its objects placed for the frame from `t` to `t +
    /// length` (s): one tree when no object moves, else the two-level form
    /// (src/accel/instances.rs), whose instances [`Caster::place`] moves frame by frame.
    /// A ray at the frame's start sees the objects as `scene` has them placed at `t`; a ray
    /// given a later time (`cast_*_at`) sees each where it is then.
    pub fn for_scene(gpu: Option<&Gpu>, scene: &Scene, t: f64, length: f64, backend: Backend) -> Result<Caster> {
        let Some(inst) = Instanced::from_scene(scene)? else {
            return Self::new(gpu, Arc::new(Accel::build(scene)?), scene, backend);
        };
        let start = std::time::Instant::now();
        let tlas = Tlas::build(&inst, &inst.poses_at(scene, t), &inst.poses_at(scene, t + length));
        let imp = Imp::new(
            backend,
            gpu,
            || PacketBvh::instanced(&inst, &tlas),
            |gpu| RayCaster::instanced(gpu, &inst, &tlas),
        )?;
        let part = |p: &Part| p.accel.stats;
        let parts = inst.world.iter().chain(&inst.meshes).map(part);
        let build = parts.fold(BuildStats { triangles: 0, nodes: 0, max_depth: 0, build_s: 0.0 }, |a, b| BuildStats {
            triangles: a.triangles + b.triangles,
            nodes: a.nodes + b.nodes,
            max_depth: a.max_depth.max(b.max_depth),
            build_s: a.build_s + b.build_s,
        });
        let build = BuildStats { build_s: start.elapsed().as_secs_f64().max(build.build_s), ..build };
        let triangles = scene.triangles.clone();
        let tree = Tree::Two { inst: Box::new(inst), triangles, build, frame: (t, length) };
        Ok(Caster { tree, imp, hits: Default::default() })
    }

    /// Moves a two-level scene's instances to the frame from `t` to `t + length` (s), `scene`
    /// placed at `t`; nothing for a single tree.
    pub fn place(&mut self, gpu: Option<&Gpu>, scene: &Scene, t: f64, length: f64) -> Result<()> {
        let Tree::Two { inst, triangles, frame, .. } = &mut self.tree else { return Ok(()) };
        let tlas = Tlas::build(inst, &inst.poses_at(scene, t), &inst.poses_at(scene, t + length));
        *frame = (t, length);
        match &mut self.imp {
            Imp::Cpu(cpu) => cpu.place(&tlas)?,
            Imp::Gpu(rc) => {
                let gpu = gpu.ok_or_else(|| Error::Gpu("a device cast without the device".into()))?;
                rc.place(gpu, &tlas)?
            }
        }
        for &o in &inst.objects {
            let range = scene.objects[o].range.clone();
            triangles[range.clone()].copy_from_slice(&scene.triangles[range]);
        }
        Ok(())
    }

    /// As [`Caster::new`], from per-triangle material and object indices.
    pub fn with_materials(
        gpu: Option<&Gpu>,
        accel: Arc<Accel>,
        material: &[u32],
        object: &[u32],
        backend: Backend,
    ) -> Result<Caster> {
        let imp = Imp::new(
            backend,
            gpu,
            || PacketBvh::new(&accel, material),
            |gpu| pack::pack(&accel, material, object).and_then(|p| RayCaster::new(gpu, &p)),
        )?;
        Ok(Caster { tree: Tree::One { build: accel.stats, accel: Some(accel) }, imp, hits: Default::default() })
    }

    /// As [`Caster::for_scene`], but a scene whose objects do not move gives its triangles to
    /// the cast stage instead of having them copied: `scene.triangles` is left empty
    /// ([`Caster::triangles`] holds them). On the CPU backend the build is then taken apart as
    /// its packet tree is made, so that the triangles, the BVH2 and the packet tree are never
    /// all alive at once: what lets a run's memory stay near the packet tree's own.
    pub fn for_scene_taking(
        gpu: Option<&Gpu>,
        scene: &mut Scene,
        t: f64,
        length: f64,
        backend: Backend,
    ) -> Result<Caster> {
        if scene.objects.iter().any(|o| o.placed()) {
            return Self::for_scene(gpu, scene, t, length, backend);
        }
        let accel = Accel::from_triangles(std::mem::take(&mut scene.triangles))?;
        // The build's boxes and node blocks, freed on every worker, go back before the packet
        // tree is made beside the BVH2.
        crate::heap::trim();
        if resolve(backend, gpu) != Backend::Cpu {
            return Self::with_materials(gpu, Arc::new(accel), &scene.material, &scene.object, backend);
        }
        let build = accel.stats;
        let imp = Imp::new(Backend::Cpu, gpu, || PacketBvh::from_accel(accel, &scene.material), |_| unreachable!())?;
        Ok(Caster { tree: Tree::One { build, accel: None }, imp, hits: Default::default() })
    }

    /// Every triangle of the scene in the world frame, as last placed: in scene order, except
    /// where the CPU backend's packet tree holds the only copy ([`Caster::for_scene_taking`]),
    /// in its record order.
    pub fn triangles(&self) -> Box<dyn ExactSizeIterator<Item = [Vec3; 3]> + '_> {
        match (&self.tree, &self.imp) {
            (Tree::One { accel: Some(accel), .. }, _) => Box::new(accel.triangles.iter().copied()),
            (Tree::One { accel: None, .. }, Imp::Cpu(cpu)) => Box::new(cpu.triangles()),
            (Tree::One { accel: None, .. }, Imp::Gpu(_)) => Box::new(std::iter::empty()),
            (Tree::Two { triangles, .. }, _) => Box::new(triangles.iter().copied()),
        }
    }

    /// The build figures (a two-level scene's: all its trees).
    pub fn build_stats(&self) -> BuildStats {
        match &self.tree {
            Tree::One { build, .. } | Tree::Two { build, .. } => *build,
        }
    }

    /// Whether the scene is cast as two levels (moving instances over the static world).
    pub fn is_two_level(&self) -> bool {
        matches!(self.tree, Tree::Two { .. })
    }

    /// `"gpu"` or `"cpu"`.
    pub fn backend_name(&self) -> &'static str {
        match self.imp {
            Imp::Gpu(_) => "gpu",
            Imp::Cpu(_) => "cpu",
        }
    }

    /// Casts `count` rays held in device buffer `rays`, laid out as `layout`, into device
    /// buffer `hits`. Work submitted earlier on the queue (ray generation) is complete before
    /// the rays are read; the hits are in place for passes submitted afterwards.
    pub fn cast_device(
        &self,
        gpu: &Gpu,
        rays: &wgpu::Buffer,
        hits: &wgpu::Buffer,
        count: u32,
        query: Query,
        layout: Layout,
    ) -> Result<()> {
        self.cast_device_at(gpu, rays, hits, count, query, layout, When::START)
    }

    /// As [`Caster::cast_device`], each ray at its time: `when.times`, when given, is a device
    /// buffer of one f32 per ray.
    #[allow(clippy::too_many_arguments)]
    pub fn cast_device_at(
        &self,
        gpu: &Gpu,
        rays: &wgpu::Buffer,
        hits: &wgpu::Buffer,
        count: u32,
        query: Query,
        layout: Layout,
        when: When<&wgpu::Buffer>,
    ) -> Result<()> {
        let (s0, scale) = self.fraction(when.base_s);
        match &self.imp {
            Imp::Gpu(rc) => {
                let clock = GpuClock { times: when.times, s0, scale };
                rc.cast_timed(gpu, rays, hits, count, query, layout, clock)
            }
            Imp::Cpu(cpu) => {
                // The rays are traced straight from the mapped read-back; the hit vector is
                // kept between casts.
                let times = match when.times {
                    Some(t) => Some(bytemuck::pod_collect_to_vec::<u8, f32>(&gpu.read_back(t, 0, count as u64 * 4)?)),
                    None => None,
                };
                let clock = Clock { offsets: times.as_deref(), s0, scale };
                let mut out = self.hits.lock().unwrap_or_else(|e| e.into_inner());
                gpu.read_back_with(rays, 0, count as u64 * RAY_BYTES, |bytes| {
                    let _span = crate::profile::span("cast: cpu traversal");
                    match bytemuck::try_cast_slice::<u8, GpuRay>(bytes) {
                        Ok(rays) => cpu.cast_timed_into(rays, clock, query, layout, &mut out),
                        Err(_) => {
                            cpu.cast_timed_into(&bytemuck::pod_collect_to_vec(bytes), clock, query, layout, &mut out)
                        }
                    }
                })?;
                let _span = crate::profile::span("cast: hits to the device");
                gpu.queue.write_buffer(hits, 0, bytemuck::cast_slice(&out));
                Ok(())
            }
        }
    }

    /// Casts rays in host memory; hits in host memory.
    pub fn cast_host(&self, gpu: Option<&Gpu>, rays: &[GpuRay], query: Query, layout: Layout) -> Result<Vec<GpuHit>> {
        let mut out = Vec::new();
        self.cast_host_into(gpu, rays, query, layout, &mut out)?;
        Ok(out)
    }

    /// As [`Caster::cast_host`], reusing `out`'s allocation.
    pub fn cast_host_into(
        &self,
        gpu: Option<&Gpu>,
        rays: &[GpuRay],
        query: Query,
        layout: Layout,
        out: &mut Vec<GpuHit>,
    ) -> Result<()> {
        self.cast_host_at(gpu, rays, When::START, query, layout, out)
    }

    /// As [`Caster::cast_host_into`], each ray at its time (`when.times`: one per ray).
    pub fn cast_host_at(
        &self,
        gpu: Option<&Gpu>,
        rays: &[GpuRay],
        when: When<&[f32]>,
        query: Query,
        layout: Layout,
        out: &mut Vec<GpuHit>,
    ) -> Result<()> {
        let (s0, scale) = self.fraction(when.base_s);
        match &self.imp {
            Imp::Gpu(rc) => {
                let gpu = gpu.ok_or_else(|| Error::Gpu("a device cast without the device".into()))?;
                let times = when.times.map(|t| {
                    gpu.storage_init("rangesim.ray_times", bytemuck::cast_slice(t), wgpu::BufferUsages::empty())
                });
                *out = rc.cast_host_timed(gpu, rays, GpuClock { times: times.as_ref(), s0, scale }, query, layout)?
            }
            Imp::Cpu(cpu) => {
                let _span = crate::profile::span("cast: cpu traversal");
                cpu.cast_timed_into(rays, Clock { offsets: when.times, s0, scale }, query, layout, out)
            }
        }
        Ok(())
    }

    /// Casts rays in host memory into `out` (one hit per ray), each at its time.
    pub fn cast_slice(
        &self,
        rays: &[GpuRay],
        when: When<&[f32]>,
        query: Query,
        layout: Layout,
        out: &mut [GpuHit],
    ) -> Result<()> {
        let (s0, scale) = self.fraction(when.base_s);
        match &self.imp {
            Imp::Gpu(_) => {
                return Err(Error::Gpu("host passes cast on the CPU backend; this caster is on the device".into()))
            }
            Imp::Cpu(cpu) => {
                let _span = crate::profile::span("cast: cpu traversal");
                cpu.cast_slice(rays, Clock { offsets: when.times, s0, scale }, query, layout, out)
            }
        }
        Ok(())
    }

    /// The fraction of the frame the instances sweep at scene time `t` (s), and per second.
    fn fraction(&self, t: Option<f64>) -> (f32, f32) {
        match (&self.tree, t) {
            (Tree::Two { frame: (start, length), .. }, Some(t)) if *length > 0.0 => {
                (((t - start) / length) as f32, (1.0 / length) as f32)
            }
            _ => (0.0, 0.0),
        }
    }

    /// Bytes of a hit buffer for `count` rays.
    pub fn hit_bytes(count: u32) -> u64 {
        count as u64 * HIT_BYTES
    }
}

impl Backend {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Backend::Gpu => "gpu",
            Backend::Cpu => "cpu",
            Backend::Auto => "auto",
        }
    }
}

impl Imp {
    /// The backend `backend` resolves to on `gpu`, made by `cpu` or `device`; an error when the
    /// GPU backend is asked for without a device.
    fn new(
        backend: Backend,
        gpu: Option<&Gpu>,
        cpu: impl FnOnce() -> Result<PacketBvh>,
        device: impl FnOnce(&Gpu) -> Result<RayCaster>,
    ) -> Result<Imp> {
        let cpu = || {
            let _span = crate::profile::span("cpu backend: packing");
            cpu().map(Imp::Cpu)
        };
        let gpu = match (resolve(backend, gpu), gpu) {
            (Backend::Cpu, _) => return cpu(),
            (_, Some(g)) => g,
            (_, None) => {
                return Err(Error::NoAdapter(format!(
                    "`--backend gpu` needs a device: {}",
                    crate::gpu::context::NO_ADAPTER_HINT
                )))
            }
        };
        let span = crate::profile::span("gpu backend: packing + upload");
        match device(gpu) {
            Ok(rc) => Ok(Imp::Gpu(rc)),
            // Auto: a scene the device cannot hold is cast on the CPU instead.
            Err(Error::Limit(why)) if backend == Backend::Auto => {
                drop(span);
                log::warn!("casting on the CPU backend: {why}");
                cpu()
            }
            Err(e) => Err(e),
        }
    }
}

/// Resolves `Auto`: a real GPU casts on the GPU; a software rasteriser (lavapipe) hands the
/// cast to the native CPU backend, which is far faster there.
pub fn resolve(backend: Backend, gpu: Option<&Gpu>) -> Backend {
    match backend {
        Backend::Auto if gpu.is_none_or(Gpu::is_software) => Backend::Cpu,
        Backend::Auto => Backend::Gpu,
        b => b,
    }
}
