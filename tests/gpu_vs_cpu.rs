//! The WGSL traversal against the CPU reference, per ray; the CPU reference against brute
//! force; and the native CPU backend against both. Hit/miss must agree except for rays
//! grazing a triangle edge; t within 1e-5 relative; the same triangle unless two surfaces
//! are within that tolerance.

mod common;

use std::sync::Arc;

use common::*;
use glam::Vec3;
use rangesim::accel::Accel;
use rangesim::cast::{Backend, Caster, Query};
use rangesim::cpu::reference;
use rangesim::cpu::rng::{rng_key, rng_uniform};
use rangesim::gpu::layout::{GpuHit, GpuRay};
use rangesim::scene::Scene;

/// Deterministic uniform numbers for fixtures.
struct Draw(u32, u32);
impl Draw {
    fn next(&mut self) -> f32 {
        self.1 += 1;
        rng_uniform(self.0, self.1)
    }
    fn vec(&mut self, lo: f32, hi: f32) -> Vec3 {
        Vec3::new(self.next(), self.next(), self.next()) * (hi - lo) + Vec3::splat(lo)
    }
    fn dir(&mut self) -> Vec3 {
        loop {
            let v = self.vec(-1.0, 1.0);
            if v.length_squared() > 0.01 && v.length_squared() <= 1.0 {
                return v.normalize();
            }
        }
    }
}

/// A soup of `n` random triangles in a 10 m cube, sizes from 1 cm to 2 m.
fn soup(n: usize, seed: u32) -> Scene {
    let mut d = Draw(rng_key(seed, 0, 0, 0), 0);
    let triangles: Vec<[Vec3; 3]> = (0..n)
        .map(|_| {
            let c = d.vec(-5.0, 5.0);
            let s = 0.01 + 2.0 * d.next().powi(3);
            [c + d.vec(-s, s), c + d.vec(-s, s), c + d.vec(-s, s)]
        })
        .collect();
    let material = (0..n as u32).map(|i| i % 3).collect();
    let object = vec![0; n];
    Scene {
        triangles,
        material,
        object,
        materials: vec![material_named("a"), material_named("b"), material_named("c")],
    }
}

fn material_named(n: &str) -> rangesim::scene::Material {
    material(n, 0.5)
}

/// Rays from random origins inside `lo..hi` in random directions, with a few tmin/tmax limits.
fn rays(n: usize, lo: f32, hi: f32, seed: u32) -> Vec<GpuRay> {
    let mut d = Draw(rng_key(seed, 1, 0, 0), 0);
    (0..n)
        .map(|i| {
            let o = d.vec(lo, hi);
            let tmax = if i % 7 == 0 { 3.0 } else { f32::INFINITY };
            let tmin = if i % 11 == 0 { 0.5 } else { 0.0 };
            GpuRay::new(o.into(), d.dir().into(), tmin, tmax)
        })
        .collect()
}

/// Smallest barycentric coordinate of `h`: near 0 means the ray grazes an edge.
fn edge_margin(h: &GpuHit) -> f32 {
    h.u.min(h.v).min(1.0 - h.u - h.v)
}

/// Compares `got` with `want` per ray; returns the number of edge-grazing disagreements.
fn compare(label: &str, got: &[GpuHit], want: &[GpuHit]) -> usize {
    let mut grazing = 0;
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        if g.is_hit() != w.is_hit() {
            let h = if g.is_hit() { g } else { w };
            assert!(edge_margin(h) < 1e-5, "{label}: ray {i}: hit/miss differ away from an edge: {g:?} vs {w:?}");
            grazing += 1;
            continue;
        }
        if !g.is_hit() {
            continue;
        }
        let tol = 1e-5 * w.t.abs().max(1e-3);
        if (g.t - w.t).abs() > tol {
            // Another, nearer surface found by one side: only allowed when grazing an edge, or
            // for a surface within 1 mm of the origin (self-intersection range, where the
            // wide BVH's quantised boxes may round the entry distance).
            let near_origin = g.t.min(w.t) < 1e-3;
            assert!(near_origin || edge_margin(g).min(edge_margin(w)) < 1e-5, "{label}: ray {i}: t {} vs {}", g.t, w.t);
            grazing += 1;
            continue;
        }
        if g.prim == w.prim {
            assert!((g.u - w.u).abs() < 1e-4 && (g.v - w.v).abs() < 1e-4, "{label}: ray {i}: barycentrics");
            let dn: f32 = (0..3).map(|k| (g.normal[k] - w.normal[k]).abs()).sum();
            assert!(dn < 1e-5, "{label}: ray {i}: normals {:?} vs {:?}", g.normal, w.normal);
            assert_eq!(g.material, w.material, "{label}: ray {i}: material");
        }
    }
    grazing
}

fn check_scene(scene: &Scene, rays: &[GpuRay]) {
    let gpu = gpu();
    let accel = Arc::new(Accel::build(scene).expect("build"));
    let cpu_ref: Vec<GpuHit> =
        rays.iter().map(|r| reference::trace(&accel, &scene.material, r, Query::Closest)).collect();
    let hits = cpu_ref.iter().filter(|h| h.is_hit()).count();
    assert!(hits > rays.len() / 10 && hits < rays.len(), "fixture should mix hits ({hits}) and misses");
    let allowed = rays.len() / 1000 + 1;
    for backend in [Backend::Gpu, Backend::Cpu] {
        let caster = Caster::new(gpu, accel.clone(), scene, backend).expect("caster");
        let got = caster.cast_host(gpu, rays, Query::Closest).expect("cast");
        let grazing = compare(&format!("{backend:?} closest"), &got, &cpu_ref);
        assert!(grazing <= allowed, "{backend:?}: {grazing} edge disagreements (allowed {allowed})");
        // Any-hit: hit/miss agrees with closest hit; the reported hit lies within (tmin, tmax).
        let any = caster.cast_host(gpu, rays, Query::Any).expect("cast any");
        let mut differ = 0;
        for ((a, c), r) in any.iter().zip(&cpu_ref).zip(rays) {
            if a.is_hit() != c.is_hit() {
                differ += 1;
            } else if a.is_hit() {
                assert!(
                    a.t > r.tmin && a.t < r.tmax && a.t >= c.t * (1.0 - 1e-5),
                    "any-hit t {} vs closest {}",
                    a.t,
                    c.t
                );
            }
        }
        assert!(differ <= allowed, "{backend:?} any-hit: {differ} disagreements");
    }
}

/// The reference traversal equals brute force over all triangles.
#[test]
fn reference_matches_brute_force() {
    let scene = soup(3000, 7);
    let accel = Accel::build(&scene).expect("build");
    let rs = rays(3000, -6.0, 6.0, 8);
    let bvh: Vec<_> = rs.iter().map(|r| reference::trace(&accel, &scene.material, r, Query::Closest)).collect();
    let brute: Vec<_> = rs.iter().map(|r| reference::trace_brute_force(&accel, &scene.material, r)).collect();
    let grazing = compare("reference vs brute force", &bvh, &brute);
    assert!(grazing <= 3, "{grazing}");
    assert!(bvh.iter().filter(|h| h.is_hit()).count() > 300);
}

#[test]
fn gpu_matches_reference_on_triangle_soup() {
    check_scene(&soup(20_000, 1), &rays(20_000, -6.0, 6.0, 2));
}

/// One triangle: the packer's one-leaf tree (the root is a leaf).
#[test]
fn single_triangle_scene() {
    let scene = Scene {
        triangles: vec![[Vec3::new(2.0, -1.0, -1.0), Vec3::new(2.0, 1.0, -1.0), Vec3::new(2.0, 0.0, 1.0)]],
        material: vec![0],
        object: vec![0],
        materials: vec![material_named("a")],
    };
    let gpu = gpu();
    let accel = Arc::new(Accel::build(&scene).expect("build"));
    let caster = Caster::new(gpu, accel, &scene, Backend::Gpu).expect("caster");
    let rays = [
        GpuRay::new([0.0; 3], [1.0, 0.0, 0.0], 0.0, f32::INFINITY),
        GpuRay::new([0.0; 3], [-1.0, 0.0, 0.0], 0.0, f32::INFINITY),
        GpuRay::new([0.0; 3], [1.0, 0.0, 0.0], 0.0, 1.5),
    ];
    let h = caster.cast_host(gpu, &rays, Query::Closest).expect("cast");
    assert!((h[0].t - 2.0).abs() < 1e-6 && h[0].prim == 0 && h[0].normal == [-1.0, 0.0, 0.0]);
    assert!(!h[1].is_hit() && h[1].t == f32::INFINITY);
    assert!(!h[2].is_hit(), "tmax 1.5 stops short of the triangle at 2 m");
}

/// The shipped room, rays from inside it.
#[test]
fn gpu_matches_reference_in_room() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/room.toml");
    let cfg = rangesim::config::load(&path).expect("scenes/room.toml");
    let scene = rangesim::render::load_scene(&cfg).expect("room scene");
    let (lo, hi) = scene.bounds().expect("bounds");
    let mut rs = rays(20_000, 0.0, 1.0, 3);
    for r in &mut rs {
        let o = lo + (hi - lo) * Vec3::from(r.origin);
        r.origin = o.into();
    }
    check_scene(&scene, &rs);
}

/// A cast split into many batches (bindings at offsets) equals the same cast in one batch.
#[test]
fn batched_cast_equals_single_batch() {
    let scene = soup(2000, 5);
    let accel = Accel::build(&scene).expect("build");
    let packed = rangesim::accel::pack::pack_scene(&accel, &scene).expect("pack");
    let gpu = gpu();
    let whole = rangesim::gpu::raycast::RayCaster::new(gpu, &packed).expect("caster");
    let mut split = rangesim::gpu::raycast::RayCaster::new(gpu, &packed).expect("caster");
    split.set_batch_rays(1024);
    assert_eq!(split.batch_rays(), 1024);
    let rs = rays(5000, -6.0, 6.0, 6);
    let a = whole.cast_host(gpu, &rs, Query::Closest).expect("cast");
    let b = split.cast_host(gpu, &rs, Query::Closest).expect("cast");
    assert_eq!(a, b);
    assert!(a.iter().filter(|h| h.is_hit()).count() > 500);
}
