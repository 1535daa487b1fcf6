//! The native CPU cast backend: obvhs's 8-wide compressed BVH traversal on all cores (rayon),
//! for machines whose only Vulkan device is a software rasteriser.

use obvhs::cwbvh::CwBvh;
use rayon::prelude::*;

use crate::accel::Accel;
use crate::cast::Query;
use crate::cpu::reference::trace_bvh;
use crate::gpu::layout::{GpuHit, GpuRay};

/// Rays per rayon task: large enough to amortise scheduling, small enough to balance.
const CHUNK: usize = 1024;

/// Scene data for CPU casting.
pub struct CpuCaster {
    cwbvh: CwBvh,
    material: Vec<u32>,
}

impl CpuCaster {
    /// Builds the wide BVH from `accel`'s triangles.
    pub fn new(accel: &Accel, material: &[u32]) -> CpuCaster {
        CpuCaster { cwbvh: accel.build_cwbvh(), material: material.to_vec() }
    }

    /// Casts `rays` on all cores.
    pub fn cast(&self, accel: &Accel, rays: &[GpuRay], query: Query) -> Vec<GpuHit> {
        let mut hits = vec![GpuHit::MISS; rays.len()];
        hits.par_chunks_mut(CHUNK).zip(rays.par_chunks(CHUNK)).for_each(|(h, r)| {
            for (hit, ray) in h.iter_mut().zip(r) {
                *hit = self.trace(accel, ray, query);
            }
        });
        hits
    }

    fn trace(&self, accel: &Accel, ray: &GpuRay, query: Query) -> GpuHit {
        trace_bvh(&self.cwbvh, accel, &self.material, ray, query)
    }
}
