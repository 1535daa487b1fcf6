//! The native CPU cast backend: obvhs's 8-wide compressed BVH traversal on all cores (rayon),
//! for machines whose only Vulkan device is a software rasteriser.

use glam::Vec3A;
use obvhs::cwbvh::CwBvh;
use obvhs::ray::{Ray, RayHit};
use rayon::prelude::*;

use crate::accel::Accel;
use crate::cast::Query;
use crate::cpu::reference::make_hit;
use crate::cpu::{intersect_triangle, RayShear};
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
        let o = Vec3A::from(ray.origin);
        let d = Vec3A::from(ray.dir);
        let sh = RayShear::new(d);
        let r = Ray::new(o, d, ray.tmin, ray.tmax);
        let mut best: Option<(f32, f32, f32, u32)> = None;
        let bvh = &self.cwbvh;
        let mut test = |r: &Ray, id: usize| {
            let p = bvh.primitive_indices[id];
            let t = &accel.triangles[p as usize];
            match intersect_triangle(o, &sh, t.v0, t.v1, t.v2, ray.tmin, r.tmax) {
                Some((th, u, v)) => {
                    best = Some((th, u, v, p));
                    th
                }
                None => f32::INFINITY,
            }
        };
        match query {
            Query::Closest => {
                bvh.ray_traverse(r, &mut RayHit::none(), &mut test);
            }
            Query::Any => {
                bvh.ray_traverse_miss(r, &mut test);
            }
        }
        make_hit(accel, &self.material, d, best)
    }
}
