//! CPU twins of the GPU code: the reference traversal used by tests, the native CPU cast
//! backend, and the hash RNG.

// The twins write the shaders' float literals digit for digit (6.2831853, 1.5707964…), so that
// both paths round the same constants.
#![allow(clippy::approx_constant)]

pub mod packet;
pub mod reference;
pub mod rng;

use glam::Vec3A;

/// Per-ray set-up of the watertight triangle test (Woop, Benthin, Wald 2013), as `ray_shear`
/// in `shaders/traverse.wgsl`: permuted axes (z dominant) and the shear onto +z.
#[derive(Debug, Clone, Copy)]
pub struct RayShear {
    k: [usize; 3],
    s: [f32; 3],
}

impl RayShear {
    /// The set-up for unit direction `d`.
    #[inline(always)]
    pub fn new(d: Vec3A) -> RayShear {
        let a = d.abs();
        let kz = if a.x >= a.y && a.x >= a.z {
            0
        } else if a.y >= a.z {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        if d[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        let sz = 1.0 / d[kz];
        RayShear { k: [kx, ky, kz], s: [d[kx] * sz, d[ky] * sz, sz] }
    }
}

/// Watertight ray/triangle test, written like `intersect_triangle` in
/// `shaders/traverse.wgsl`: (t, u, v) of the hit in (tmin, tmax), or `None`. `u` and `v`
/// are the barycentric weights of `v1` and `v2`.
#[inline(always)]
pub fn intersect_triangle(
    o: Vec3A,
    sh: &RayShear,
    v0: Vec3A,
    v1: Vec3A,
    v2: Vec3A,
    tmin: f32,
    tmax: f32,
) -> Option<(f32, f32, f32)> {
    let (a, b, c) = (v0 - o, v1 - o, v2 - o);
    let [kx, ky, kz] = sh.k;
    let [sx, sy, sz] = sh.s;
    let (ax, ay) = (a[kx] - sx * a[kz], a[ky] - sy * a[kz]);
    let (bx, by) = (b[kx] - sx * b[kz], b[ky] - sy * b[kz]);
    let (cx, cy) = (c[kx] - sx * c[kz], c[ky] - sy * c[kz]);
    let u = cx * by - cy * bx;
    let v = ax * cy - ay * cx;
    let w = bx * ay - by * ax;
    if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
        return None;
    }
    let det = u + v + w;
    if det == 0.0 {
        return None;
    }
    let tt = u * sz * a[kz] + v * sz * b[kz] + w * sz * c[kz];
    let t = tt / det;
    (t > tmin && t < tmax).then_some((t, v / det, w / det))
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
