//! The two-level cast (a static world's tree and moving instances of shared meshes under a
//! top-level tree) against the same scene flattened into one tree, ray for ray, on both
//! backends: the shipped street frozen at one time, and one mesh instanced a thousand times
//! against a thousand copies of it. Hit/miss, distance, triangle and normal agree as in
//! `gpu_vs_cpu.rs` (a ray grazing an edge may go either way).

mod common;

use std::sync::Arc;

use common::*;
use glam::{DVec3, Vec3};
use rangesim::accel::instances::{Instanced, Tlas};
use rangesim::accel::pack;
use rangesim::accel::Accel;
use rangesim::cast::{Backend, Caster, Layout, Query};
use rangesim::cpu::rng::{rng_key, rng_uniform};
use rangesim::layout::{GpuHit, GpuRay};
use rangesim::pose::{Pose, Twist};

use rangesim::scene::motion::Motion;
use rangesim::scene::{Scene, SceneObject};

/// Casts `rays` on the scene flattened into one tree and on its two-level form, at time `t`,
/// each backend against itself: the two-level hits must equal the flattened ones.
fn check(label: &str, scene: &Scene, t: f64, length: f64, rays: &[GpuRay]) {
    let gpu = gpu();
    let accel = Arc::new(Accel::build(scene).expect("build"));
    let allowed = rays.len() / 1000 + 1;
    let mut two_level = Vec::new();
    for backend in [Backend::Cpu, Backend::Gpu] {
        let flat = Caster::new(Some(gpu), accel.clone(), scene, backend).expect("caster");
        let want = flat.cast_host(Some(gpu), rays, Query::Closest, Layout::Linear).expect("cast");
        let want_any = flat.cast_host(Some(gpu), rays, Query::Any, Layout::Linear).expect("cast");
        let hits = want.iter().filter(|h| h.is_hit()).count();
        assert!(
            hits > rays.len() / 10 && hits < rays.len(),
            "{label}: the fixture should mix hits ({hits}) and misses"
        );
        let two = Caster::for_scene(Some(gpu), scene, t, length, backend).expect("two-level caster");
        assert!(two.is_two_level(), "{label}: moving objects make a two-level scene");
        for layout in [Layout::Linear, Layout::image(64)] {
            let got = two.cast_host(Some(gpu), rays, Query::Closest, layout).expect("cast");
            let grazing = compare(&format!("{label} {backend:?} {layout:?}"), rays, &scene.triangles, &got, &want);
            assert!(grazing <= allowed, "{label} {backend:?}: {grazing} edge disagreements (allowed {allowed})");
            // The scene triangle a hit reports (its labels and materials follow from it).
            let other = got.iter().zip(&want).filter(|(g, w)| g.is_hit() && w.is_hit() && g.prim != w.prim).count();
            assert!(other <= allowed, "{label} {backend:?}: {other} hits on another triangle");
        }
        two_level.push(two.cast_host(Some(gpu), rays, Query::Closest, Layout::Linear).expect("cast"));
        let any = two.cast_host(Some(gpu), rays, Query::Any, Layout::Linear).expect("cast any");
        let differ = any.iter().zip(&want_any).filter(|(a, b)| a.is_hit() != b.is_hit()).count();
        assert!(differ <= allowed, "{label} {backend:?} any-hit: {differ} disagreements");
        for (a, (r, c)) in any.iter().zip(rays.iter().zip(&want)) {
            if a.is_hit() && c.is_hit() {
                assert!(a.t > r.tmin && a.t < r.tmax && a.t >= c.t - (1e-5 + 1e-5 * c.t), "{label}: any-hit t {}", a.t);
            }
        }
    }
    // The WGSL instance walk against its twin, the packet kernel's, directly.
    let grazing = compare(&format!("{label} wgsl vs native"), rays, &scene.triangles, &two_level[1], &two_level[0]);
    assert!(grazing <= allowed, "{label}: {grazing} edge disagreements between the two-level paths");
    let other = two_level[1].iter().zip(&two_level[0]).filter(|(g, c)| g.is_hit() && c.is_hit() && g.prim != c.prim);
    assert!(other.count() <= allowed, "{label}: the two-level paths hit other triangles");
}

/// A fan of `w` × `h` rays from `origin` about `axis` (x forward, z up), ±`half` radians.
fn fan(origin: Vec3, yaw: f32, w: u32, h: u32, half: f32) -> Vec<GpuRay> {
    (0..w * h)
        .map(|i| {
            let az = yaw + half * (2.0 * (i % w) as f32 / (w - 1) as f32 - 1.0);
            let el = 0.4 * half * (2.0 * (i / w) as f32 / (h - 1) as f32 - 1.0);
            let d = Vec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
            GpuRay::new(origin.into(), d.into(), 0.0, f32::INFINITY)
        })
        .collect()
}

/// The street at t = 1.7 s (every car and walker moved from its start): rays from the roof
/// lidar's place all round, and a camera fan along the street.
#[test]
fn street_two_level_equals_flattened() {
    let (mut scene, pose) = shipped_scene("street.toml", "roof");
    let t = 1.7;
    scene.place_at(t);
    let inst = Instanced::from_scene(&scene).expect("instanced").expect("the street has moving objects");
    assert!(inst.meshes.len() < inst.instances.len(), "the street's cars share a mesh, and its walkers");
    let o = pose.translation.as_vec3();
    let mut rays = fan(o, 0.0, 360, 32, std::f32::consts::PI);
    rays.extend(fan(o + Vec3::new(-8.0, 0.0, -0.5), std::f32::consts::PI, 96, 48, 0.6));
    check("street", &scene, t, 0.0, &rays);
    // Sweeping the frame that starts there (every instance moving within it): rays at its
    // start see the same.
    check("street, a frame's sweep", &scene, t, 0.1, &rays);
}

/// The WGSL path's top-level tree: the street's instances' BVH2 converted to a wide tree holds
/// each instance in exactly one leaf, whose (quantised) box contains the instance's swept box;
/// and a top-level path with an instance's own fits the one traversal stack or is refused.
#[test]
fn the_wide_top_level_tree_holds_every_instance_once() {
    let (mut scene, _) = shipped_scene("street.toml", "roof");
    scene.place_at(1.7);
    let inst = Instanced::from_scene(&scene).expect("instanced").expect("moving objects");
    let tlas = Tlas::build(&inst, &inst.poses_at(&scene, 1.7), &inst.poses_at(&scene, 1.8));
    let wide = pack::pack_tlas(&tlas);
    let n = inst.instances.len();
    assert!(wide.nodes.len() <= n, "{} nodes for {n} instances", wide.nodes.len());
    let mut order = wide.order.clone();
    order.sort_unstable();
    assert_eq!(order, (0..n as u32).collect::<Vec<_>>(), "every instance in one leaf slot");
    // Each instance's box (its BVH2 leaf's) inside the wide leaf that holds it.
    let leaf_box = |i: u32| {
        let k = tlas.bvh2.primitive_indices.iter().position(|&p| p == i).unwrap() as u32;
        tlas.bvh2.nodes.iter().find(|b| b.prim_count > 0 && b.first_index == k).unwrap().aabb
    };
    let mut seen = 0;
    for node in &wide.nodes {
        for c in (0..8).filter(|&c| node.is_leaf(c) && !node.is_child_empty(c)) {
            let (first, count) = node.child_primitives(c);
            let b = node.child_aabb(c);
            for slot in first..first + count {
                let want = leaf_box(wide.order[slot as usize]);
                assert!(
                    b.min.cmple(want.min).all() && b.max.cmpge(want.max).all(),
                    "leaf box {b:?} does not hold instance box {want:?}"
                );
                seen += 1;
            }
        }
    }
    assert_eq!(seen, n, "every leaf slot visited once");
    let stack = rangesim::accel::pack::STACK_SIZE;
    assert!(pack::check_stack(wide.depth, stack - 1 - wide.depth).is_ok());
    assert!(pack::check_stack(wide.depth, stack - wide.depth).is_err(), "one level too many is refused");
}

/// One 12-triangle box instanced 1000 times (10 × 10 × 10, each turned its own way and moving)
/// casts as 1000 copies of its triangles in one tree; one mesh tree serves them all.
#[test]
fn thousand_instances_equal_thousand_copies() {
    let c = |x: f32, y: f32, z: f32| Vec3::new(x, y, z) * 0.3;
    let corners = [
        c(-1., -1., -1.),
        c(1., -1., -1.),
        c(1., 1., -1.),
        c(-1., 1., -1.),
        c(-1., -1., 1.),
        c(1., -1., 1.),
        c(1., 1., 1.),
        c(-1., 1., 1.),
    ];
    let faces = [
        [0, 2, 1],
        [0, 3, 2],
        [4, 5, 6],
        [4, 6, 7],
        [0, 1, 5],
        [0, 5, 4],
        [1, 2, 6],
        [1, 6, 5],
        [2, 3, 7],
        [2, 7, 6],
        [3, 0, 4],
        [3, 4, 7],
    ];
    let local: Vec<[Vec3; 3]> = faces.iter().map(|f| f.map(|k| corners[k])).collect();
    let mut scene = Scene { materials: vec![material("box", 0.5)], ..Default::default() };
    let r = |k: u32, i: u32| rng_uniform(rng_key(7, k, i, 0), 0);
    for i in 0..1000u32 {
        let at = DVec3::new((i % 10) as f64, (i / 10 % 10) as f64, (i / 100) as f64) * 1.5;
        let rpy = [r(0, i) as f64 * 6.0, r(1, i) as f64 * 6.0, r(2, i) as f64 * 6.0];
        let start = Pose::from_rpy(at.to_array(), rpy);
        let twist = Twist { linear: DVec3::new(0.1, 0.0, 0.0), angular: DVec3::new(0.0, 0.0, 0.2) };
        let range = scene.triangles.len()..scene.triangles.len() + local.len();
        scene.objects.push(SceneObject {
            name: format!("box{i}"),
            entry: i,
            range: range.clone(),
            local: local.clone(),
            motion: Motion::Constant { start, twist },
            driven: false,
        });
        scene.triangles.extend(local.iter().copied());
        scene.material.extend(std::iter::repeat_n(0, local.len()));
        scene.object.extend(std::iter::repeat_n(i, local.len()));
    }
    let t = 0.5;
    scene.place_at(t);
    let inst = Instanced::from_scene(&scene).expect("instanced").expect("moving boxes");
    assert_eq!((inst.meshes.len(), inst.instances.len()), (1, 1000));
    assert!(inst.world.is_none(), "everything moves: no static tree");
    let mut rays = fan(Vec3::new(-3.0, 6.5, 7.0), 0.0, 200, 100, 0.9);
    let mut d = 0;
    rays.extend((0..4000).map(|i| {
        d += 6;
        let u = |k: u32| rng_uniform(rng_key(9, i, k, 0), 0);
        let o = Vec3::new(u(0), u(1), u(2)) * 16.0 - Vec3::splat(1.5);
        let dir = (Vec3::new(u(3), u(4), u(5)) - 0.5).normalize_or(Vec3::X);
        GpuRay::new(o.into(), dir.into(), 0.0, if i % 7 == 0 { 2.0 } else { f32::INFINITY })
    }));
    check("1000 boxes", &scene, t, 0.1, &rays);
    // Moved on: a later frame's placement casts as that frame's copies.
    let mut two = Caster::for_scene(None, &scene, t, 0.0, Backend::Cpu).expect("caster");
    scene.place_at(2.0);
    two.place(None, &scene, 2.0, 0.0).expect("place");
    let flat = Caster::new(None, Arc::new(Accel::build(&scene).expect("build")), &scene, Backend::Cpu).expect("caster");
    let want: Vec<GpuHit> = flat.cast_host(None, &rays, Query::Closest, Layout::Linear).expect("cast");
    let got = two.cast_host(None, &rays, Query::Closest, Layout::Linear).expect("cast");
    assert!(compare("1000 boxes at 2 s", &rays, &scene.triangles, &got, &want) <= rays.len() / 1000 + 1);
    let placed = two.triangles().nth(12 * 999).expect("a triangle");
    assert_eq!(placed, flat.triangles().nth(12 * 999).expect("a triangle"), "placed triangles follow the frame");
    assert_eq!(placed, scene.triangles[12 * 999], "in scene order");
}

/// A VLP-16 at rest, and a 2 × 0.5 × 2 m box 8 m to its left driving away from it at 10 m/s
/// across the sweep, before a static wall. Each ray meets the box where the box is at that
/// ray's firing time: every point of its front face lies at y = 8 + 10·t to 1 mm, so the face
/// is sheared by v·Δt between the first and last columns that see it (about 4 cm over its
/// 14° of azimuth), on both paths; each point moves at (0, 10, 0) m/s in the sensor frame.
#[test]
fn a_box_crossing_a_vlp16_sweep_is_sheared_by_its_motion() {
    let v = 10.0;
    let (x, y, z) = (Vec3::X, Vec3::Y, Vec3::Z);
    let half = Vec3::new(1.0, 0.25, 1.0);
    let local: Vec<[Vec3; 3]> = [
        quad(-half.y * y, half.x * x, half.z * z),
        quad(half.y * y, half.x * x, half.z * z),
        quad(-half.x * x, half.y * y, half.z * z),
        quad(half.x * x, half.y * y, half.z * z),
        quad(-half.z * z, half.x * x, half.y * y),
        quad(half.z * z, half.x * x, half.y * y),
    ]
    .into_iter()
    .flatten()
    .collect();
    let wall = quad(Vec3::new(0.0, 14.0, 0.0), 12.0 * x, 4.0 * z);
    let start = Pose::from_rpy([0.0, 8.0 + half.y as f64, 0.0], [0.0; 3]);
    let mut scene = Scene { materials: vec![material("paint", 0.6)], ..Default::default() };
    scene.triangles.extend(wall);
    scene.triangles.extend(local.iter().map(|t| t.map(|p| p + start.translation.as_vec3())));
    scene.material = vec![0; scene.triangles.len()];
    scene.object = [0, 0].into_iter().chain(std::iter::repeat_n(1, local.len())).collect();
    scene.labels.object_class = vec![50, 10];
    scene.objects.push(SceneObject {
        name: "car".into(),
        entry: 1,
        range: 2..2 + local.len(),
        local,
        motion: Motion::Constant { start, twist: Twist { linear: DVec3::new(0.0, v, 0.0), angular: DVec3::ZERO } },
        driven: false,
    });
    let mut cfg = rangesim::sensor::lidar::LidarConfig::vlp16();
    cfg.subrays = 1;
    cfg.range_noise_m = 0.0;
    cfg.range_resolution_m = 0.0;
    for backend in PATHS {
        let mut w = world_of(scene.clone(), backend);
        w.caster = Caster::for_scene(w.engine.gpu(), &w.scene, 0.0, 0.1, backend).expect("two-level caster");
        let scan = scan_lidar(&w, &cfg, &still(Pose::IDENTITY), Pose::IDENTITY, 0);
        let face: Vec<_> = scan.points.iter().filter(|p| p.instance == 2 && p.ret == 0).collect();
        assert!(face.len() > 200, "{backend:?}: {} points on the box", face.len());
        for p in &face {
            let want = 8.0 + v * p.time as f64;
            assert!(
                (p.y as f64 - want).abs() < 1e-3,
                "{backend:?}: a point at y = {} fired at {} s: want {want}",
                p.y,
                p.time
            );
            let vel = DVec3::from(p.velocity.map(f64::from));
            assert!((vel - DVec3::new(0.0, v, 0.0)).length() < 1e-4, "{backend:?}: velocity {vel}");
        }
        let first = face.iter().min_by(|a, b| a.time.total_cmp(&b.time)).unwrap();
        let last = face.iter().max_by(|a, b| a.time.total_cmp(&b.time)).unwrap();
        let (shear, dt) = ((last.y - first.y) as f64, (last.time - first.time) as f64);
        assert!(shear > 0.03, "{backend:?}: the face is sheared: {shear} m");
        assert!((shear - v * dt).abs() < 1e-3, "{backend:?}: shear {shear} m against v·Δt = {}", v * dt);
        // The static wall does not move.
        let wall: Vec<_> = scan.points.iter().filter(|p| p.instance == 1).collect();
        assert!(!wall.is_empty() && wall.iter().all(|p| (p.y - 14.0).abs() < 1e-3), "{backend:?}: the wall");
    }
}
