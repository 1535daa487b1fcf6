//! glTF animations drive nodes: a file with a static ground, a cart translated LINEAR along y
//! (with a wheel turning LINEAR on top of it, a child node), and a flag turned by STEP and a
//! post raised by CUBICSPLINE. Under `animation = "Drive"` each moved mesh node is an instance
//! of its own, at the pose its channels give at any time (looping), with the velocity they
//! imply; a lidar sees the cart where the animation has it; bad animations are refused with
//! the file, the channel and what is allowed named.

mod common;

use std::path::{Path, PathBuf};

use common::render_cli as render;
use glam::{DQuat, DVec3};
use rangesim::scene::motion::Motion;
use serde_json::json;

/// A glTF document and its binary buffer, built accessor by accessor.
#[derive(Default)]
struct Doc {
    bin: Vec<u8>,
    views: Vec<serde_json::Value>,
    accessors: Vec<serde_json::Value>,
}

impl Doc {
    /// Appends f32 data as an accessor of `kind` (`SCALAR`, `VEC3`, `VEC4`); returns its index.
    fn floats(&mut self, kind: &str, data: &[f32], per: usize) -> usize {
        let offset = self.bin.len();
        self.bin.extend(data.iter().flat_map(|f| f.to_le_bytes()));
        self.views.push(json!({"buffer": 0, "byteOffset": offset, "byteLength": data.len() * 4}));
        let mut acc =
            json!({"bufferView": self.views.len() - 1, "componentType": 5126, "count": data.len() / per, "type": kind});
        if kind == "VEC3" && per == 3 {
            let lo: Vec<f32> =
                (0..3).map(|k| data.iter().skip(k).step_by(3).copied().fold(f32::MAX, f32::min)).collect();
            let hi: Vec<f32> =
                (0..3).map(|k| data.iter().skip(k).step_by(3).copied().fold(f32::MIN, f32::max)).collect();
            acc["min"] = json!(lo);
            acc["max"] = json!(hi);
        }
        if kind == "SCALAR" {
            acc["min"] = json!([data.iter().copied().fold(f32::MAX, f32::min)]);
            acc["max"] = json!([data.iter().copied().fold(f32::MIN, f32::max)]);
        }
        self.accessors.push(acc);
        self.accessors.len() - 1
    }

    /// Appends u16 indices; returns the accessor.
    fn indices(&mut self, data: &[u16]) -> usize {
        let offset = self.bin.len();
        self.bin.extend(data.iter().flat_map(|i| i.to_le_bytes()));
        while self.bin.len() % 4 != 0 {
            self.bin.push(0);
        }
        self.views.push(json!({"buffer": 0, "byteOffset": offset, "byteLength": data.len() * 2}));
        self.accessors.push(
            json!({"bufferView": self.views.len() - 1, "componentType": 5123, "count": data.len(), "type": "SCALAR"}),
        );
        self.accessors.len() - 1
    }
}

/// A box of half extents `h` centred on its node's origin: (positions, indices).
fn cube(h: [f32; 3]) -> (Vec<f32>, Vec<u16>) {
    let mut p = Vec::new();
    for k in 0..8 {
        p.extend([
            if k & 1 == 0 { -h[0] } else { h[0] },
            if k & 2 == 0 { -h[1] } else { h[1] },
            if k & 4 == 0 { -h[2] } else { h[2] },
        ]);
    }
    let idx = vec![
        0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6, 1, 3, 5, 3, 7, 5,
    ];
    (p, idx)
}

const CART_V: f64 = 3.0;

/// Which channels the test file has besides the plain ones.
#[derive(Clone, Copy, PartialEq)]
enum Variant {
    Plain,
    Grow,
    Shear,
}

/// The test file, z up: ground (node 0); the cart (node 1) from (5, −3, 0.5) to (5, 3, 0.5)
/// LINEAR over 2 s, its wheel (node 2, 1 m above it) turning 90° a second about z; the flag
/// (node 3, at (−5, 0, 1)) turned 90° about z by STEP at 1 s; the post (node 4, at (0, −6,
/// 1)) raised 1 m by a CUBICSPLINE with zero tangents over 2 s. [`Variant::Grow`] grows the
/// flag uniformly from 1 to 2 over 2 s; [`Variant::Shear`] stretches the cart along x, which
/// shears its turning wheel, and which the loader must refuse.
fn write_file(dir: &Path, variant: Variant) -> PathBuf {
    let mut d = Doc::default();
    let ground = d.floats("VEC3", &[-20.0, -20.0, 0.0, 20.0, -20.0, 0.0, 20.0, 20.0, 0.0, -20.0, 20.0, 0.0], 3);
    let ground_i = d.indices(&[0, 1, 2, 0, 2, 3]);
    let (cp, ci) = cube([0.5, 0.5, 0.5]);
    let cube_p = d.floats("VEC3", &cp, 3);
    let cube_i = d.indices(&ci);
    let t2 = d.floats("SCALAR", &[0.0, 2.0], 1);
    let cart_out = d.floats("VEC3", &[5.0, -3.0, 0.5, 5.0, 3.0, 0.5], 3);
    let t0124 = d.floats("SCALAR", &[0.0, 1.0, 2.0], 1);
    let s = std::f32::consts::FRAC_1_SQRT_2;
    let wheel_out = d.floats("VEC4", &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, s, s, 0.0, 0.0, 1.0, 0.0], 4);
    let t01 = d.floats("SCALAR", &[0.0, 1.0], 1);
    let flag_out = d.floats("VEC4", &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, s, s], 4);
    // CUBICSPLINE: (in-tangent, value, out-tangent) per key.
    let post_out = d.floats(
        "VEC3",
        &[0.0, 0.0, 0.0, 0.0, -6.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -6.0, 2.0, 0.0, 0.0, 0.0],
        3,
    );
    let grow = d.floats("VEC3", &[1.0, 1.0, 1.0, 2.0, 2.0, 2.0], 3);
    let stretch = d.floats("VEC3", &[1.0, 1.0, 1.0, 2.0, 1.0, 1.0], 3);
    let mut channels = vec![
        json!({"sampler": 0, "target": {"node": 1, "path": "translation"}}),
        json!({"sampler": 1, "target": {"node": 2, "path": "rotation"}}),
        json!({"sampler": 2, "target": {"node": 3, "path": "rotation"}}),
        json!({"sampler": 3, "target": {"node": 4, "path": "translation"}}),
    ];
    match variant {
        Variant::Plain => {}
        Variant::Grow => channels.push(json!({"sampler": 4, "target": {"node": 3, "path": "scale"}})),
        Variant::Shear => channels.push(json!({"sampler": 5, "target": {"node": 1, "path": "scale"}})),
    }
    let prim = |p: usize, i: usize| json!({"primitives": [{"attributes": {"POSITION": p}, "indices": i}]});
    let doc = json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0, 1, 3, 4]}],
        "nodes": [
            {"name": "ground", "mesh": 0},
            {"name": "cart", "mesh": 1, "translation": [5.0, -3.0, 0.5], "children": [2]},
            {"name": "wheel", "mesh": 1, "translation": [0.0, 0.0, 1.0]},
            {"name": "flag", "mesh": 1, "translation": [-5.0, 0.0, 1.0]},
            {"name": "post", "mesh": 1, "translation": [0.0, -6.0, 1.0]},
        ],
        "meshes": [prim(ground, ground_i), prim(cube_p, cube_i)],
        "animations": [
            {"name": "Drive", "channels": channels, "samplers": [
                {"input": t2, "output": cart_out, "interpolation": "LINEAR"},
                {"input": t0124, "output": wheel_out, "interpolation": "LINEAR"},
                {"input": t01, "output": flag_out, "interpolation": "STEP"},
                {"input": t2, "output": post_out, "interpolation": "CUBICSPLINE"},
                {"input": t2, "output": grow, "interpolation": "LINEAR"},
                {"input": t2, "output": stretch, "interpolation": "LINEAR"},
            ]},
            {"name": "Idle", "channels": [{"sampler": 0, "target": {"node": 3, "path": "translation"}}],
             "samplers": [{"input": t2, "output": cart_out}]},
        ],
        "buffers": [{"uri": "anim.bin", "byteLength": d.bin.len()}],
        "bufferViews": d.views,
        "accessors": d.accessors,
    });
    std::fs::write(dir.join("anim.bin"), &d.bin).expect("write bin");
    let path = dir.join("anim.gltf");
    std::fs::write(&path, serde_json::to_string(&doc).expect("json")).expect("write gltf");
    path
}

const SCENE: &str = r#"
name = "anim"
animation = "Drive"

[[mesh]]
path = "anim.gltf"
up = "z"
class = "car"

[[sensor]]
name = "scan"
kind = "lidar"
preset = "sick_lms200"
range_noise_m = 0
range_resolution_m = 0
translation = [0, 0, 0.5]

[trajectory]
rate_hz = 10

[run]
frames = 3
"#;

fn scene_file(dir: &Path, text: &str) -> PathBuf {
    let path = dir.join("anim.toml");
    std::fs::write(&path, text).expect("write scene");
    path
}

/// Each moved node is an instance at the pose its channels give: the cart at y = −3 + 3t
/// (looping every 2 s) moving at 3 m/s, its wheel on top turning at 90°/s, the flag turned
/// a quarter from t = 1 s, the post on its smoothstep; the ground stays in the static world.
#[test]
fn animated_nodes_move_as_their_channels_say() {
    let dir = tempfile::tempdir().expect("temp dir");
    write_file(dir.path(), Variant::Plain);
    let cfg = rangesim::config::load(&scene_file(dir.path(), SCENE)).expect("config");
    let scene = rangesim::render::load_scene(&cfg).expect("scene");
    let names: Vec<&str> = scene.entries.iter().map(|e| e.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "mesh[0]",
            "mesh[0]/node 1 ('cart')",
            "mesh[0]/node 2 ('wheel')",
            "mesh[0]/node 3 ('flag')",
            "mesh[0]/node 4 ('post')"
        ]
    );
    assert!(scene.entries[1..].iter().all(|e| e.motion == "animation" && e.class == 10));
    let motion = |name: &str| {
        let o = scene.objects.iter().find(|o| o.name.ends_with(&format!("('{name}')"))).expect("object");
        assert!(matches!(o.motion, Motion::Animated(_)) && o.local.len() == 12, "{name}");
        o.motion.clone()
    };
    let (cart, wheel, flag, post) = (motion("cart"), motion("wheel"), motion("flag"), motion("post"));
    for t in [0.0, 0.25, 1.0, 1.7, 2.5, 3.9] {
        let ta = t % 2.0;
        let at = cart.pose_at(t);
        assert!((at.translation - DVec3::new(5.0, -3.0 + CART_V * ta, 0.5)).length() < 1e-9, "cart at {t}: {at:?}");
        assert!((cart.twist_at(t).linear - DVec3::new(0.0, CART_V, 0.0)).length() < 1e-6, "cart speed at {t}");
        // The wheel rides 1 m above the cart, turned 90°/s (its keys span 2 s of the loop).
        let w = wheel.pose_at(t);
        assert!((w.translation - (at.translation + DVec3::Z)).length() < 1e-9, "wheel at {t}");
        let turn = DQuat::from_rotation_z(ta * std::f64::consts::FRAC_PI_2);
        assert!(w.rotation.angle_between(turn) < 1e-6, "wheel turn at {t}");
        let f = flag.pose_at(t).rotation;
        let want = if ta < 1.0 { DQuat::IDENTITY } else { DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2) };
        assert!(f.angle_between(want) < 1e-6, "flag at {t}");
        let s = ta / 2.0;
        let z = 1.0 + 3.0 * s * s - 2.0 * s * s * s;
        assert!((post.pose_at(t).translation - DVec3::new(0.0, -6.0, z)).length() < 1e-6, "post at {t}");
    }
    let w = wheel.twist_at(0.5);
    assert!((w.angular - DVec3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2)).length() < 1e-6, "{w:?}");
    assert!((w.linear - DVec3::new(0.0, CART_V, 0.0)).length() < 1e-6, "{w:?}");
    assert_eq!(scene.objects.iter().filter(|o| o.motion.moves()).count(), 4);
}

/// A planar lidar at the origin, 0.5 m up, sees the cart's face x = 4.5 where the animation
/// has the cart at each beam's firing time, and the manifest lists the animated instances.
#[test]
fn a_lidar_sees_the_cart_where_the_animation_has_it() {
    let dir = tempfile::tempdir().expect("temp dir");
    write_file(dir.path(), Variant::Plain);
    let scene = scene_file(dir.path(), SCENE);
    for backend in ["cpu", "gpu"] {
        let out = dir.path().join(backend);
        let run = render(&scene, &out, backend);
        assert!(run.status.success(), "{backend}: {}", String::from_utf8_lossy(&run.stderr));
        let root = out.join("anim");
        let manifest: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(root.join("manifest.json")).unwrap()).unwrap();
        let instances = manifest["instances"].as_array().expect("instances");
        assert_eq!(instances.len(), 5, "{backend}");
        assert_eq!(instances[1]["name"], "mesh[0]/node 1 ('cart')");
        assert_eq!((instances[1]["id"].as_u64(), instances[1]["motion"].as_str()), (Some(2), Some("animation")));
        for frame in 0..3u32 {
            let path = root.join(format!("scan/{frame:06}.ply"));
            let points = rangesim::output::pointcloud::decode_ply(&path, &std::fs::read(&path).unwrap()).unwrap();
            let front: Vec<_> = points.iter().filter(|p| p.instance == 2 && (p.x - 4.5).abs() < 1e-3).collect();
            assert!(front.len() >= 5, "{backend} frame {frame}: {} points on the cart's face", front.len());
            for p in &front {
                let y = -3.0 + CART_V * (frame as f64 * 0.1 + p.time as f64);
                assert!((p.y as f64 - y).abs() <= 0.5 + 1e-3, "{backend} frame {frame}: y {} off the cart at {y}", p.y);
                assert!((p.velocity[1] as f64 - CART_V).abs() < 1e-3, "{backend}: {:?}", p.velocity);
            }
        }
    }
}

/// An unknown animation, a scale that shears a node, and an object that would not be rigid
/// are refused, naming the scene key or the file and what is allowed.
#[test]
fn bad_animations_are_refused() {
    let dir = tempfile::tempdir().expect("temp dir");
    write_file(dir.path(), Variant::Plain);
    let load = |text: &str| {
        let cfg = rangesim::config::load(&scene_file(dir.path(), text)).expect("config");
        rangesim::render::load_scene(&cfg).map(|_| ()).unwrap_err().to_string()
    };
    let e = load(&SCENE.replace("\"Drive\"", "\"Dance\""));
    assert!(e.contains("anim.toml") && e.contains("animation") && e.contains("Drive, Idle"), "{e}");
    // Objects need a [[mesh]] beside them: a floor.
    std::fs::write(dir.path().join("floor.obj"), "v -1 -1 0\nv 1 -1 0\nv 1 1 0\nf 1 2 3\n").expect("floor");
    let floor = "[[mesh]]\npath = \"floor.obj\"\nup = \"z\"\n\n";
    let object = SCENE.replace("[[mesh]]\npath", &format!("{floor}[[object]]\nname = \"all\"\npath"));
    let e = load(&object);
    assert!(e.contains("anim.gltf") && e.contains("rigid") && e.contains("[[mesh]]"), "{e}");
    let node = SCENE.replace("[[mesh]]\npath", &format!("{floor}[[object]]\nname = \"c\"\nnode = \"cart\"\npath"));
    let e = load(&node);
    assert!(e.contains("wheel") && e.contains("rigid"), "{e}");
    write_file(dir.path(), Variant::Shear);
    let e = load(SCENE);
    assert!(e.contains("anim.gltf") && e.contains("shears") && e.contains("wheel") && e.contains("scale"), "{e}");
    let e = rangesim::config::load(&scene_file(dir.path(), &SCENE.replace("\"Drive\"", "3"))).unwrap_err().to_string();
    assert!(e.contains("animation") && e.contains("name of an animation"), "{e}");
}

/// An [[object]] naming an animated node follows the node's channels (the [[mesh]] of the
/// same file leaves the node out), under its own name and class.
#[test]
fn an_object_naming_an_animated_node_follows_it() {
    let dir = tempfile::tempdir().expect("temp dir");
    write_file(dir.path(), Variant::Plain);
    let text = SCENE.replace(
        "[[sensor]]",
        "[[object]]\nname = \"flag\"\npath = \"anim.gltf\"\nnode = \"flag\"\nup = \"z\"\nclass = \"pole\"\n\n[[sensor]]",
    );
    let cfg = rangesim::config::load(&scene_file(dir.path(), &text)).expect("config");
    let scene = rangesim::render::load_scene(&cfg).expect("scene");
    let flag = scene.objects.iter().find(|o| o.name == "flag").expect("the flag object");
    assert!(matches!(flag.motion, Motion::Animated(_)));
    assert_eq!(scene.entries[flag.entry as usize].class, 80);
    assert_eq!(scene.entries[flag.entry as usize].motion, "animation");
    let quarter = DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2);
    assert!(flag.motion.pose_at(1.5).rotation.angle_between(quarter) < 1e-6);
    assert!((flag.motion.pose_at(0.5).translation - DVec3::new(-5.0, 0.0, 1.0)).length() < 1e-9);
    // The mesh entry's own moving nodes are the other three.
    assert_eq!(scene.objects.iter().filter(|o| o.name.starts_with("mesh[0]/")).count(), 3);
}

/// A scale channel scales its instance: the flag grows from 1 to 2 over 2 s (looping), so a
/// ray from the side meets its face at y = −0.5·k(t); within a frame, a ray later in it meets
/// the bigger flag; its box grows with it, and its points move with the growth. Both paths.
#[test]
fn a_scale_channel_scales_the_instance() {
    use rangesim::cast::{Backend, Caster, Layout, Query, When};
    use rangesim::layout::GpuRay;
    let dir = tempfile::tempdir().expect("temp dir");
    write_file(dir.path(), Variant::Grow);
    let cfg = rangesim::config::load(&scene_file(dir.path(), SCENE)).expect("config");
    let mut scene = rangesim::render::load_scene(&cfg).expect("scene");
    let flag = scene.objects.iter().position(|o| o.name.ends_with("('flag')")).expect("flag");
    let k = |t: f64| 1.0 + (t % 2.0) / 2.0;
    for t in [0.0, 0.5, 1.5, 2.5] {
        let got = scene.objects[flag].motion.scale_at(t);
        assert!((got - DVec3::splat(k(t))).length() < 1e-9, "scale at {t}: {got}");
    }
    // The flag's face towards −y, from a ray along +y through its centre at (−5, 0, 1).
    let ray = GpuRay::new([-5.0, -10.0, 1.0], [0.0, 1.0, 0.0], 0.0, f32::INFINITY);
    for backend in [Backend::Cpu, Backend::Gpu] {
        let gpu = common::gpu();
        for t in [0.5, 1.5] {
            scene.place_at(t);
            let caster = Caster::for_scene(Some(gpu), &scene, t, 0.2, backend).expect("caster");
            let hit = caster.cast_host(Some(gpu), &[ray], Query::Closest, Layout::Linear).expect("cast")[0];
            let want = 10.0 - 0.5 * k(t);
            assert!((hit.t as f64 - want).abs() < 1e-4, "{backend:?} at {t}: t {} want {want}", hit.t);
            assert!((hit.normal[1] + 1.0).abs() < 1e-5, "{backend:?}: normal {:?}", hit.normal);
            // 0.1 s later in the same frame.
            let mut out = Vec::new();
            let when = When { base_s: Some(t), times: Some(&[0.1f32][..]) };
            caster.cast_host_at(Some(gpu), &[ray], when, Query::Closest, Layout::Linear, &mut out).expect("cast");
            let want = 10.0 - 0.5 * k(t + 0.1);
            assert!((out[0].t as f64 - want).abs() < 1e-4, "{backend:?} at {t} + 0.1: t {} want {want}", out[0].t);
        }
    }
    // Frozen at 1.5 s, the two-level cast equals the scene flattened into one tree, ray for
    // ray: a fan from above over the whole file.
    scene.place_at(1.5);
    let fan: Vec<GpuRay> = (0..4096)
        .map(|i| {
            let (a, e) = ((i % 64) as f32 / 64.0 * std::f32::consts::TAU, 0.2 + (i / 64) as f32 / 64.0 * 1.2);
            GpuRay::new([0.0, 0.0, 4.0], [e.cos() * a.cos(), e.cos() * a.sin(), -e.sin()], 0.0, f32::INFINITY)
        })
        .collect();
    let accel = std::sync::Arc::new(rangesim::accel::Accel::build(&scene).expect("build"));
    let flat = Caster::new(None, accel, &scene, Backend::Cpu).expect("flat");
    let want = flat.cast_host(None, &fan, Query::Closest, Layout::Linear).expect("cast");
    for backend in [Backend::Cpu, Backend::Gpu] {
        let gpu = common::gpu();
        let two = Caster::for_scene(Some(gpu), &scene, 1.5, 0.0, backend).expect("two-level");
        let got = two.cast_host(Some(gpu), &fan, Query::Closest, Layout::Linear).expect("cast");
        // Rays along a shared edge (the ground's diagonal) may take either triangle.
        let edge = |h: &rangesim::layout::GpuHit| h.u.min(h.v).min(1.0 - h.u - h.v) < 1e-5;
        let differ = got
            .iter()
            .zip(&want)
            .filter(|(g, w)| g.prim != w.prim || (g.is_hit() && (g.t - w.t).abs() > 1e-4 * w.t.max(1.0)))
            .filter(|(g, w)| !(edge(g) && edge(w)))
            .count();
        assert!(differ <= 4, "{backend:?}: {differ} of {} rays differ from the flattened scene", fan.len());
        assert!(
            got.iter().any(|h| h.is_hit() && scene.object[h.prim as usize] == 4),
            "{backend:?}: the fan sees the flag"
        );
    }
    // The box grows; the face's point moves outwards at 0.5·dk/dt = 0.25 m/s.
    let boxes = scene.object_boxes();
    let b = boxes.iter().find(|b| b.name.ends_with("('flag')")).expect("box");
    assert!((b.size_at(0.5) - DVec3::splat(1.25)).length() < 1e-6, "{:?}", b.size_at(0.5));
    let v = scene.objects[flag].motion.point_velocity(0.5, DVec3::new(-5.0, -0.5 * k(0.5), 1.0));
    assert!((v - DVec3::new(0.0, -0.25, 0.0)).length() < 1e-6, "{v}");
}
