//! CPU reference of the WGSL traversal: the same BVH2 (obvhs's stack traversal), the same
//! triangle test. Tests compare the GPU and the native CPU backend with it per ray.

use glam::Vec3A;
use obvhs::ray::{Ray, RayHit};

use crate::accel::Accel;
use crate::cpu::{facing_normal, intersect_triangle, RayShear};
use crate::layout::{GpuHit, GpuRay};
use crate::rays::Query;

/// Casts one ray through `accel`'s BVH2 (the tree the GPU traverses) with the shader's triangle
/// test; `material` gives each triangle's material.
pub fn trace(accel: &Accel, material: &[u32], ray: &GpuRay, query: Query) -> GpuHit {
    let bvh = &accel.bvh2;
    let o = Vec3A::from(ray.origin);
    let d = Vec3A::from(ray.dir);
    let sh = RayShear::new(d);
    let mut best: Option<(f32, f32, f32, u32)> = None;
    let indices = &bvh.primitive_indices;
    let mut test = |r: &Ray, id: usize| {
        let p = indices[id];
        let [v0, v1, v2] = accel.triangles[p as usize].map(Vec3A::from);
        match intersect_triangle(o, &sh, v0, v1, v2, ray.tmin, r.tmax) {
            Some((th, u, v)) => {
                best = Some((th, u, v, p));
                th
            }
            None => f32::INFINITY,
        }
    };
    let r = Ray::new(o, d, ray.tmin, ray.tmax);
    match query {
        Query::Closest => {
            bvh.ray_traverse(r, &mut RayHit::none(), &mut test);
        }
        Query::Any => {
            bvh.ray_traverse_miss(r, &mut test);
        }
    }
    make_hit(accel, material, d, best)
}

/// The hit record of `(t, u, v, prim)`, or the miss record.
pub(crate) fn make_hit(accel: &Accel, material: &[u32], d: Vec3A, best: Option<(f32, f32, f32, u32)>) -> GpuHit {
    let Some((t, u, v, p)) = best else { return GpuHit::MISS };
    let [v0, v1, v2] = accel.triangles[p as usize].map(Vec3A::from);
    GpuHit {
        t,
        prim: p,
        u,
        v,
        normal: facing_normal(v0, v1, v2, d).into(),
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
        let [v0, v1, v2] = t.map(Vec3A::from);
        if let Some((th, u, v)) = intersect_triangle(o, &sh, v0, v1, v2, ray.tmin, tmax) {
            best = Some((th, u, v, p as u32));
        }
    }
    make_hit(accel, material, d, best)
}
