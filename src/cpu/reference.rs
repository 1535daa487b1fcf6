//! CPU reference of the WGSL traversal: the same BVH2 (obvhs's stack traversal), the same
//! triangle test. Tests compare the GPU with it per ray.

use glam::Vec3A;
use obvhs::ray::{Ray, RayHit};

use crate::accel::Accel;
use crate::cast::Query;
use crate::cpu::{facing_normal, intersect_triangle, RayShear};
use crate::gpu::layout::{GpuHit, GpuRay};

/// An obvhs BVH the CPU can traverse: BVH2 (the reference) or CWBVH (the native backend).
pub(crate) trait CpuBvh {
    /// Leaf slot → scene triangle.
    fn primitive_indices(&self) -> &[u32];
    /// Closest-hit traversal calling `test(ray, leaf slot)` → t.
    fn closest(&self, ray: Ray, test: &mut dyn FnMut(&Ray, usize) -> f32);
    /// Traversal that stops at the first hit.
    fn any(&self, ray: Ray, test: &mut dyn FnMut(&Ray, usize) -> f32);
}

/// Both obvhs trees expose the same traversal entry points.
macro_rules! cpu_bvh {
    ($t:ty) => {
        impl CpuBvh for $t {
            fn primitive_indices(&self) -> &[u32] {
                &self.primitive_indices
            }
            fn closest(&self, ray: Ray, test: &mut dyn FnMut(&Ray, usize) -> f32) {
                self.ray_traverse(ray, &mut RayHit::none(), test);
            }
            fn any(&self, ray: Ray, test: &mut dyn FnMut(&Ray, usize) -> f32) {
                self.ray_traverse_miss(ray, test);
            }
        }
    };
}

cpu_bvh!(obvhs::bvh2::Bvh2);
cpu_bvh!(obvhs::cwbvh::CwBvh);

/// Casts one ray through `bvh` over `accel`'s triangles with the shader's triangle test.
pub(crate) fn trace_bvh(bvh: &impl CpuBvh, accel: &Accel, material: &[u32], ray: &GpuRay, query: Query) -> GpuHit {
    let o = Vec3A::from(ray.origin);
    let d = Vec3A::from(ray.dir);
    let sh = RayShear::new(d);
    let mut best: Option<(f32, f32, f32, u32)> = None;
    let indices = bvh.primitive_indices();
    let mut test = |r: &Ray, id: usize| {
        let p = indices[id];
        let t = &accel.triangles[p as usize];
        match intersect_triangle(o, &sh, t.v0, t.v1, t.v2, ray.tmin, r.tmax) {
            Some((th, u, v)) => {
                best = Some((th, u, v, p));
                th
            }
            None => f32::INFINITY,
        }
    };
    let r = Ray::new(o, d, ray.tmin, ray.tmax);
    match query {
        Query::Closest => bvh.closest(r, &mut test),
        Query::Any => bvh.any(r, &mut test),
    }
    make_hit(accel, material, d, best)
}

/// Casts one ray through `accel`'s BVH2 (the tree the GPU traverses); `material` gives each
/// triangle's material.
pub fn trace(accel: &Accel, material: &[u32], ray: &GpuRay, query: Query) -> GpuHit {
    trace_bvh(&accel.bvh2, accel, material, ray, query)
}

/// The hit record of `(t, u, v, prim)`, or the miss record.
pub(crate) fn make_hit(accel: &Accel, material: &[u32], d: Vec3A, best: Option<(f32, f32, f32, u32)>) -> GpuHit {
    let Some((t, u, v, p)) = best else { return GpuHit::MISS };
    let tri = &accel.triangles[p as usize];
    GpuHit {
        t,
        prim: p,
        u,
        v,
        normal: facing_normal(tri.v0, tri.v1, tri.v2, d).into(),
        material: material.get(p as usize).copied().unwrap_or(0),
    }
}

/// Brute force over every triangle: the reference of the reference.
pub fn trace_brute_force(accel: &Accel, material: &[u32], ray: &GpuRay) -> GpuHit {
    let o = Vec3A::from(ray.origin);
    let d = Vec3A::from(ray.dir);
    let sh = RayShear::new(d);
    let mut best: Option<(f32, f32, f32, u32)> = None;
    for (p, t) in accel.triangles.iter().enumerate() {
        let tmax = best.map_or(ray.tmax, |b| b.0);
        if let Some((th, u, v)) = intersect_triangle(o, &sh, t.v0, t.v1, t.v2, ray.tmin, tmax) {
            best = Some((th, u, v, p as u32));
        }
    }
    make_hit(accel, material, d, best)
}
