//! The cast stage: a batch of rays in, a batch of hits out, behind one seam. Sensors call
//! [`Caster`] and never know whether the WGSL traversal or the native CPU backend ran it, so
//! secondary rays (bounces, visibility) are just further casts.

use std::sync::Arc;

use crate::accel::{pack, Accel};
use crate::cpu::packet::PacketBvh;
use crate::error::{Error, Result};
use crate::gpu::raycast::RayCaster;
/// The cast core's shader (the WGSL backend's traversal).
pub use crate::gpu::raycast::SHADER as RAYCAST_SHADER;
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
    accel: Arc<Accel>,
    imp: Imp,
    /// The CPU backend's hit vector for device casts, reused.
    hits: std::sync::Mutex<Vec<GpuHit>>,
}

const HIT_BYTES: u64 = std::mem::size_of::<GpuHit>() as u64;
const RAY_BYTES: u64 = std::mem::size_of::<GpuRay>() as u64;

impl Caster {
    /// Prepares `backend` (auto resolved against `gpu`) for `accel` built from `scene`; without a
    /// device only the CPU backend can be had.
    pub fn new(gpu: Option<&Gpu>, accel: Arc<Accel>, scene: &Scene, backend: Backend) -> Result<Caster> {
        Self::with_materials(gpu, accel, &scene.material, &scene.object, backend)
    }

    /// As [`Caster::new`], from per-triangle material and object indices.
    pub fn with_materials(
        gpu: Option<&Gpu>,
        accel: Arc<Accel>,
        material: &[u32],
        object: &[u32],
        backend: Backend,
    ) -> Result<Caster> {
        let cpu = || -> Result<Imp> {
            let _span = crate::profile::span("cpu backend: packing");
            Ok(Imp::Cpu(PacketBvh::new(&accel, material)?))
        };
        let gpu = match (resolve(backend, gpu), gpu) {
            (Backend::Cpu, _) => None,
            (_, Some(g)) => Some(g),
            (_, None) => {
                return Err(Error::NoAdapter(format!(
                    "`--backend gpu` needs a device: {}",
                    crate::gpu::context::NO_ADAPTER_HINT
                )))
            }
        };
        let imp = match gpu {
            None => cpu()?,
            Some(gpu) => {
                let span = crate::profile::span("gpu backend: packing + upload");
                match pack::pack(&accel, material, object).and_then(|p| RayCaster::new(gpu, &p)) {
                    Ok(rc) => Imp::Gpu(rc),
                    // Auto: a scene the device cannot hold is cast on the CPU instead.
                    Err(Error::Limit(why)) if backend == Backend::Auto => {
                        drop(span);
                        log::warn!("casting on the CPU backend: {why}");
                        cpu()?
                    }
                    Err(e) => return Err(e),
                }
            }
        };
        Ok(Caster { accel, imp, hits: Default::default() })
    }

    /// `"gpu"` or `"cpu"`.
    pub fn backend_name(&self) -> &'static str {
        match self.imp {
            Imp::Gpu(_) => "gpu",
            Imp::Cpu(_) => "cpu",
        }
    }

    /// The acceleration structure.
    pub fn accel(&self) -> &Accel {
        &self.accel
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
        match &self.imp {
            Imp::Gpu(rc) => rc.cast(gpu, rays, hits, count, query, layout),
            Imp::Cpu(cpu) => {
                // The rays are traced straight from the mapped read-back; the hit vector is
                // kept between casts.
                let mut out = self.hits.lock().unwrap_or_else(|e| e.into_inner());
                gpu.read_back_with(rays, 0, count as u64 * RAY_BYTES, |bytes| {
                    let _span = crate::profile::span("cast: cpu traversal");
                    match bytemuck::try_cast_slice::<u8, GpuRay>(bytes) {
                        Ok(rays) => cpu.cast_into(rays, query, layout, &mut out),
                        Err(_) => cpu.cast_into(&bytemuck::pod_collect_to_vec(bytes), query, layout, &mut out),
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
        match &self.imp {
            Imp::Gpu(rc) => {
                let gpu = gpu.ok_or_else(|| Error::Gpu("a device cast without the device".into()))?;
                *out = rc.cast_host(gpu, rays, query, layout)?
            }
            Imp::Cpu(cpu) => {
                let _span = crate::profile::span("cast: cpu traversal");
                cpu.cast_into(rays, query, layout, out)
            }
        }
        Ok(())
    }

    /// Casts rays in host memory into `out` (one hit per ray).
    pub fn cast_slice(&self, rays: &[GpuRay], query: Query, layout: Layout, out: &mut [GpuHit]) -> Result<()> {
        match &self.imp {
            Imp::Gpu(_) => {
                return Err(Error::Gpu("host passes cast on the CPU backend; this caster is on the device".into()))
            }
            Imp::Cpu(cpu) => {
                let _span = crate::profile::span("cast: cpu traversal");
                cpu.cast_slice(rays, query, layout, out)
            }
        }
        Ok(())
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

/// Resolves `Auto`: a real GPU casts on the GPU; a software rasteriser (lavapipe) hands the
/// cast to the native CPU backend, which is far faster there.
pub fn resolve(backend: Backend, gpu: Option<&Gpu>) -> Backend {
    match backend {
        Backend::Auto if gpu.is_none_or(Gpu::is_software) => Backend::Cpu,
        Backend::Auto => Backend::Gpu,
        b => b,
    }
}
