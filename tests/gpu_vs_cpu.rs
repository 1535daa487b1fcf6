//! The WGSL traversal against the CPU reference, per ray; the CPU reference against brute
//! force; and the native CPU backend against both. Hit/miss must agree except for rays
//! grazing a triangle edge; t within 1e-5 relative; the same triangle unless two surfaces
//! are within that tolerance.

mod common;

use std::sync::Arc;

use common::*;
use glam::Vec3;
use rangesim::accel::Accel;
use rangesim::cast::{Backend, Caster, Layout, Query};
use rangesim::cpu::reference;
use rangesim::cpu::rng::{rng_key, rng_uniform};
use rangesim::layout::{GpuHit, GpuRay};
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
        ..Default::default()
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

fn check_scene(scene: &Scene, rays: &[GpuRay]) {
    let gpu = gpu();
    let accel = Arc::new(Accel::build(scene).expect("build"));
    let cpu_ref: Vec<GpuHit> =
        rays.iter().map(|r| reference::trace(&accel, &scene.material, r, Query::Closest)).collect();
    let hits = cpu_ref.iter().filter(|h| h.is_hit()).count();
    assert!(hits > rays.len() / 10 && hits < rays.len(), "fixture should mix hits ({hits}) and misses");
    let allowed = rays.len() / 1000 + 1;
    for backend in [Backend::Gpu, Backend::Cpu] {
        let caster = Caster::new(Some(gpu), accel.clone(), scene, backend).expect("caster");
        let got = caster.cast_host(Some(gpu), rays, Query::Closest, Layout::Linear).expect("cast");
        let grazing = compare(&format!("{backend:?} closest"), rays, &scene.triangles, &got, &cpu_ref);
        assert!(grazing <= allowed, "{backend:?}: {grazing} edge disagreements (allowed {allowed})");
        // Any-hit: hit/miss agrees with closest hit; the reported hit lies within (tmin, tmax).
        let any = caster.cast_host(Some(gpu), rays, Query::Any, Layout::Linear).expect("cast any");
        let mut differ = 0;
        for ((a, c), r) in any.iter().zip(&cpu_ref).zip(rays) {
            if a.is_hit() != c.is_hit() {
                differ += 1;
            } else if a.is_hit() {
                assert!(
                    a.t > r.tmin && a.t < r.tmax && a.t >= c.t - (1e-5 + 1e-5 * c.t),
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
    let grazing = compare("reference vs brute force", &rs, &scene.triangles, &bvh, &brute);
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
        ..Default::default()
    };
    let gpu = gpu();
    let accel = Arc::new(Accel::build(&scene).expect("build"));
    for backend in [Backend::Gpu, Backend::Cpu] {
        let caster = Caster::new(Some(gpu), accel.clone(), &scene, backend).expect("caster");
        let rays = [
            GpuRay::new([0.0; 3], [1.0, 0.0, 0.0], 0.0, f32::INFINITY),
            GpuRay::new([0.0; 3], [-1.0, 0.0, 0.0], 0.0, f32::INFINITY),
            GpuRay::new([0.0; 3], [1.0, 0.0, 0.0], 0.0, 1.5),
        ];
        let h = caster.cast_host(Some(gpu), &rays, Query::Closest, Layout::Linear).expect("cast");
        assert!((h[0].t - 2.0).abs() < 1e-6 && h[0].prim == 0 && h[0].normal == [-1.0, 0.0, 0.0], "{backend:?}");
        assert!(!h[1].is_hit() && h[1].t == f32::INFINITY, "{backend:?}");
        assert!(!h[2].is_hit(), "{backend:?}: tmax 1.5 stops short of the triangle at 2 m");
    }
}

/// The shipped room, rays from inside it.
#[test]
fn gpu_matches_reference_in_room() {
    let scene = shipped("room.toml");
    let (lo, hi) = scene.bounds().expect("bounds");
    let mut rs = rays(20_000, 0.0, 1.0, 3);
    for r in &mut rs {
        let o = lo + (hi - lo) * Vec3::from(r.origin);
        r.origin = o.into();
    }
    check_scene(&scene, &rs);
}

/// Rays along the axes (direction components exactly ±0, the wide tree's quantised boxes seen
/// edge on) and a coherent camera fan, from a grid of points inside the room: floor, walls and
/// furniture at grazing and normal incidence.
#[test]
fn gpu_matches_reference_on_axis_rays_and_camera_fan_in_room() {
    let scene = shipped("room.toml");
    let (lo, hi) = scene.bounds().expect("bounds");
    let axes = [Vec3::X, Vec3::NEG_X, Vec3::Y, Vec3::NEG_Y, Vec3::Z, Vec3::NEG_Z];
    let mut rs = Vec::new();
    for (i, k) in (0..6 * 6 * 6).enumerate() {
        let f = Vec3::new((k % 6) as f32, (k / 6 % 6) as f32, (k / 36) as f32) / 5.0;
        let o = lo + (hi - lo) * (0.02 + 0.96 * f);
        // Short rays miss, so the fixture mixes hits and misses.
        let tmax = if i % 5 == 0 { 0.05 } else { f32::INFINITY };
        for a in &axes {
            rs.push(GpuRay::new(o.into(), (*a).into(), 0.0, tmax));
        }
        for j in 0..48 {
            let (az, el) = (j as f32 * 0.13 - 3.0, (j % 8) as f32 * 0.1 - 0.4);
            let d = Vec3::new(az.cos() * el.cos(), el.sin(), az.sin() * el.cos());
            rs.push(GpuRay::new(o.into(), d.into(), 0.0, tmax));
        }
    }
    // Direction components of -0.0 too.
    rs.push(GpuRay::new(((lo + hi) * 0.5).into(), [-0.0, -0.0, 1.0], 0.0, 1.0));
    rs.push(GpuRay::new(((lo + hi) * 0.5).into(), [-0.0, -1.0, -0.0], 0.0, f32::INFINITY));
    check_scene(&scene, &rs);
}

/// The wide tree the WGSL traversal walks holds every triangle exactly once, in leaves of one
/// to three triangles within each node's range, and fits the traversal stack.
#[test]
fn wide_bvh_holds_every_triangle_once() {
    use rangesim::accel::pack::{pack_scene, STACK_SIZE};
    for scene in [soup(3000, 9), soup(1, 2)] {
        let accel = Accel::build(&scene).expect("build");
        let packed = pack_scene(&accel, &scene).expect("pack");
        let mut prims: Vec<u32> = packed.triangles.iter().map(|t| t.prim).collect();
        prims.sort_unstable();
        assert_eq!(prims, (0..scene.triangles.len() as u32).collect::<Vec<_>>());
        let mut seen = vec![0u32; packed.triangles.len()];
        let mut inner = 0;
        for n in &packed.nodes {
            for c in 0..8 {
                if n.is_child_empty(c) {
                    continue;
                }
                if n.is_leaf(c) {
                    let (first, count) = n.child_primitives(c);
                    assert!((1..=3).contains(&count), "leaf of {count}");
                    for k in first..first + count {
                        seen[k as usize] += 1;
                    }
                } else {
                    assert!((n.child_node_index(c) as usize) < packed.nodes.len());
                    inner += 1;
                }
            }
        }
        assert!(seen.iter().all(|&s| s == 1), "every triangle in exactly one leaf");
        assert_eq!(inner + 1, packed.nodes.len(), "every node but the root is one node's child");
        assert!(packed.depth < STACK_SIZE && (scene.triangles.len() < 100 || packed.depth >= 2));
    }
}

/// A cast split into many batches (bindings at offsets) equals the same cast in one batch, and
/// image-tiled invocation orders equal the linear one.
#[test]
fn batched_and_tiled_casts_equal_the_single_linear_batch() {
    let scene = soup(2000, 5);
    let accel = Accel::build(&scene).expect("build");
    let packed = rangesim::accel::pack::pack_scene(&accel, &scene).expect("pack");
    let gpu = gpu();
    let whole = rangesim::gpu::raycast::RayCaster::new(gpu, &packed).expect("caster");
    let mut split = rangesim::gpu::raycast::RayCaster::new(gpu, &packed).expect("caster");
    split.set_batch_rays(1024);
    assert_eq!(split.batch_rays(), 1024);
    let rs = rays(5000, -6.0, 6.0, 6);
    let a = whole.cast_host(gpu, &rs, Query::Closest, Layout::Linear).expect("cast");
    let b = split.cast_host(gpu, &rs, Query::Closest, Layout::Linear).expect("cast");
    assert_eq!(a, b);
    assert!(a.iter().filter(|h| h.is_hit()).count() > 500);
    // Workgroups walking image tiles (cut at the right and bottom edges, a row wider than the
    // cast, a batched cast that falls back to the linear order) cast every ray once, the same.
    for (w, tw) in [(100, 8), (37, 8), (37, 3), (71, 64), (64, 1), (9000, 8)] {
        let layout = Layout::Image { width: w, tile_width: tw };
        let t = whole.cast_host(gpu, &rs, Query::Closest, layout).expect("cast");
        assert!(t == a, "image {w} wide, tiles {tw} wide");
        let any = whole.cast_host(gpu, &rs, Query::Any, layout).expect("cast");
        assert!(any.iter().zip(&a).all(|(x, y)| x.is_hit() == y.is_hit()), "any-hit, image {w} wide");
    }
    let t = split.cast_host(gpu, &rs, Query::Closest, Layout::image(100)).expect("cast");
    assert_eq!(t, a);
}

/// Image-shaped batches (tiles cut at the right and bottom edges) give the same hits as the
/// linear order, and every kernel variant this CPU runs agrees with the reference.
#[test]
fn cpu_packets_in_every_layout_and_isa_match_reference() {
    use rangesim::cpu::packet::{Isa, PacketBvh};
    let scene = soup(5000, 11);
    let accel = Accel::build(&scene).expect("build");
    // A 37 × 29 fan of rays from one origin (the same-origin path), then random rays.
    let (w, h) = (37u32, 29u32);
    let mut fan: Vec<GpuRay> = (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as f32 / w as f32 - 0.5, (i / w) as f32 / h as f32 - 0.5);
            let d = Vec3::new(1.0, 1.5 * x, 1.2 * y).normalize();
            GpuRay::new([-6.0, 0.1, 0.2], d.into(), 0.0, f32::INFINITY)
        })
        .collect();
    fan[5].tmax = fan[5].tmin; // empty interval: a miss
    fan[6].origin[0] = f32::NAN; // non-finite ray: a miss
    let random = rays(4000, -6.0, 6.0, 12);
    let allowed = 4;
    for (label, batch, layout) in [
        ("fan", &fan, Layout::image(w)),
        ("fan in 3-wide tiles", &fan, Layout::Image { width: w, tile_width: 3 }),
        ("fan as one row wider than the batch", &fan, Layout::image(1_000_000_000)),
        ("fan linear", &fan, Layout::Linear),
        ("random", &random, Layout::Linear),
        ("fan reordered by direction", &fan, Layout::Scattered),
        ("random reordered by direction", &random, Layout::Scattered),
    ] {
        let want: Vec<GpuHit> =
            batch.iter().map(|r| reference::trace(&accel, &scene.material, r, Query::Closest)).collect();
        let want_any: Vec<GpuHit> =
            batch.iter().map(|r| reference::trace(&accel, &scene.material, r, Query::Any)).collect();
        assert!(want.iter().filter(|h| h.is_hit()).count() > batch.len() / 10, "{label}: too few hits");
        // The AVX-512 kernel (which loads and stores rows of four records by transposes) and
        // the AVX2 one do the same arithmetic: every field of every hit agrees bit for bit.
        let mut avx2_hits: Option<Vec<GpuHit>> = None;
        for isa in [Isa::Avx2, Isa::Avx512, Isa::Baseline] {
            let Ok(bvh) = PacketBvh::new(&accel, &scene.material).expect("pack").with_isa(isa) else {
                assert_ne!(isa, Isa::detect(), "the detected kernel must run");
                continue;
            };
            let mut got = Vec::new();
            bvh.cast_into(batch, Query::Closest, layout, &mut got);
            assert_eq!(got.len(), batch.len());
            // Loading rays and storing hits by whole-record transposes (rows of four
            // consecutive rays) or lane by lane: every field of every hit the same, bit for bit.
            let lanes =
                PacketBvh::new(&accel, &scene.material).expect("pack").with_isa(isa).expect("runs").lane_by_lane();
            let cast = |bvh: &PacketBvh, query| {
                let mut hits = Vec::new();
                bvh.cast_into(batch, query, layout, &mut hits);
                hits
            };
            for query in [Query::Closest, Query::Any] {
                let (hits, by_lane) = (cast(&bvh, query), cast(&lanes, query));
                let differ =
                    hits.iter().zip(&by_lane).filter(|(a, b)| bytemuck::bytes_of(*a) != bytemuck::bytes_of(*b));
                assert_eq!(differ.count(), 0, "{label} {isa:?} {query:?}: transposed and lane-by-lane hits differ");
            }
            match (isa, &avx2_hits) {
                (Isa::Avx2, _) => avx2_hits = Some(got.clone()),
                (Isa::Avx512, Some(h)) => {
                    let differ = got.iter().zip(h).filter(|(a, b)| bytemuck::bytes_of(*a) != bytemuck::bytes_of(*b));
                    assert_eq!(differ.count(), 0, "{label}: AVX-512 and AVX2 hits differ");
                }
                _ => {}
            }
            let grazing = compare(&format!("{label} {isa:?}"), batch, &scene.triangles, &got, &want);
            assert!(grazing <= allowed, "{label} {isa:?}: {grazing} edge disagreements");
            bvh.cast_into(batch, Query::Any, layout, &mut got);
            let differ = got.iter().zip(&want_any).filter(|(a, b)| a.is_hit() != b.is_hit()).count();
            assert!(differ <= allowed, "{label} {isa:?} any-hit: {differ} disagreements");
        }
    }
    assert!(!reference::trace(&accel, &scene.material, &fan[5], Query::Closest).is_hit());
}
