//! CPU twins of the GPU code: the reference traversal used by tests, the native CPU cast
//! backend, and the hash RNG.

pub mod backend;
pub mod reference;
pub mod rng;

use glam::Vec3A;

/// Möller–Trumbore, written like `intersect_triangle` in `shaders/shared/traverse.wgsl`:
/// (t, u, v) of the hit in (tmin, tmax), or `None`.
#[inline(always)]
pub fn intersect_triangle(o: Vec3A, d: Vec3A, v0: Vec3A, v1: Vec3A, v2: Vec3A, tmin: f32, tmax: f32) -> Option<(f32, f32, f32)> {
    let e1 = v1 - v0;
    let e2 = v2 - v0;
    let p = d.cross(e2);
    let det = e1.dot(p);
    if det == 0.0 {
        return None;
    }
    let inv_det = 1.0 / det;
    let s = o - v0;
    let u = s.dot(p) * inv_det;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(e1);
    let v = d.dot(q) * inv_det;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = e2.dot(q) * inv_det;
    (t > tmin && t < tmax).then_some((t, u, v))
}

/// Unit geometric normal of a triangle, turned to face against `d`.
#[inline(always)]
pub fn facing_normal(v0: Vec3A, v1: Vec3A, v2: Vec3A, d: Vec3A) -> Vec3A {
    let n = (v1 - v0).cross(v2 - v0).normalize_or_zero();
    if n.dot(d) > 0.0 {
        -n
    } else {
        n
    }
}
