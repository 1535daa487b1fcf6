//! Shared test helpers: the one GPU of a test binary (failing, never skipping, when the
//! expected adapter is missing) and small analytic worlds.
#![allow(dead_code)]

use std::sync::{Arc, OnceLock};

use glam::Vec3;
use rangesim::accel::Accel;
use rangesim::cast::{Backend, Caster};
use rangesim::engine::{Engine, SceneBuffers, TwinCheck};
use rangesim::gpu::Gpu;
use rangesim::layout::GpuHit;
use rangesim::pose::{Pose, Trajectory};
use rangesim::scene::{Material, Scene};
use rangesim::sensor::camera::{Camera, CameraConfig, CameraFrame};
use rangesim::sensor::lidar::{Lidar, LidarConfig};
use rangesim::sensor::plugin::FrameCtx;

/// The test binary's device. Panics (fails the test) when no adapter opens, or when
/// `RANGESIM_EXPECT_ADAPTER` is set and the adapter's name does not contain it.
pub fn gpu() -> &'static Gpu {
    static GPU: OnceLock<Gpu> = OnceLock::new();
    GPU.get_or_init(|| {
        let gpu = Gpu::new().unwrap_or_else(|e| panic!("GPU tests need an adapter: {e}"));
        if let Ok(want) = std::env::var("RANGESIM_EXPECT_ADAPTER") {
            assert!(
                gpu.info.name.to_lowercase().contains(&want.to_lowercase()),
                "expected adapter {want:?}, got {:?}",
                gpu.info.name
            );
        }
        gpu
    })
}

/// A scene, its BVH, a caster and the engine the sensors run on: `Backend::Gpu` puts every
/// pass and the cast on the device (WGSL), `Backend::Cpu` every pass and the cast natively.
pub struct World {
    pub scene: Scene,
    pub accel: Arc<Accel>,
    pub caster: Caster,
    pub buffers: SceneBuffers,
    pub engine: Engine<'static>,
}

/// Both paths, for tests that must hold on each.
pub const PATHS: [Backend; 2] = [Backend::Gpu, Backend::Cpu];

/// The engine of `backend` (`Auto` is the device, as on a machine with a GPU).
pub fn engine(backend: Backend) -> Engine<'static> {
    match backend {
        Backend::Cpu => Engine::Host,
        _ => Engine::Gpu(gpu()),
    }
}

/// A world from triangles with one material each (index into `materials`).
pub fn world(triangles: Vec<[Vec3; 3]>, material: Vec<u32>, materials: Vec<Material>, backend: Backend) -> World {
    let n = triangles.len();
    let scene =
        Scene { triangles, material, object: (0..n as u32).map(|i| i / 2).collect(), materials, ..Default::default() };
    world_of(scene, backend)
}

/// A world from a whole scene.
pub fn world_of(scene: Scene, backend: Backend) -> World {
    let engine = engine(backend);
    let accel = Arc::new(Accel::build(&scene).expect("BVH build"));
    let caster = Caster::new(engine.gpu(), accel.clone(), &scene, backend).expect("caster");
    let buffers = SceneBuffers::new(&engine, &scene);
    World { scene, accel, caster, buffers, engine }
}

/// An axis-aligned rectangle as two triangles: centre `c`, spanned by `a` and `b` (half extents).
pub fn quad(c: Vec3, a: Vec3, b: Vec3) -> [[Vec3; 3]; 2] {
    let p = [c - a - b, c + a - b, c + a + b, c - a + b];
    [[p[0], p[1], p[2]], [p[0], p[2], p[3]]]
}

/// A material of reflectivity `rho`.
pub fn material(name: &str, rho: f32) -> Material {
    Material { name: name.into(), reflectivity: rho, ..Material::default() }
}

/// A frame context for frame 0 of `w`, with the sensor at world pose `pose`.
pub fn frame_ctx<'a>(w: &'a World, pose: Pose, trajectory: &'a Trajectory) -> FrameCtx<'a> {
    FrameCtx {
        previews: true,
        engine: w.engine,
        caster: &w.caster,
        scene: &w.buffers,
        frame: 0,
        time_s: 0.0,
        frame_period_s: 0.1,
        pose,
        trajectory,
        mount: Pose::IDENTITY,
        seed: 0,
        sensor_index: 0,
        name: "test",
        bag: false,
        ground_truth: true,
        earlier: &[],
        give: false,
    }
}

/// Renders one camera frame of `world` from world pose `pose`.
pub fn render_camera(w: &World, cfg: &CameraConfig, pose: Pose) -> CameraFrame {
    let cam = Camera::new(w.engine, cfg.clone());
    let trajectory = Trajectory::default();
    cam.render(&frame_ctx(w, pose, &trajectory)).expect("camera render")
}

/// Scans `w` once with `cfg`: the rig follows `trajectory` from t = 0, the sensor mounted at
/// `mount`.
pub fn scan_lidar(
    w: &World,
    cfg: &LidarConfig,
    trajectory: &Trajectory,
    mount: Pose,
    seed: u64,
) -> rangesim::sensor::lidar::Scan {
    let lidar = Lidar::new(w.engine, cfg.clone()).expect("lidar");
    let mut ctx = frame_ctx(w, Pose::IDENTITY, trajectory);
    ctx.mount = mount;
    ctx.seed = seed;
    lidar.scan(&ctx).expect("scan")
}

/// A trajectory that holds the rig at `pose`.
pub fn still(pose: Pose) -> Trajectory {
    Trajectory::new(vec![(0.0, pose)])
}

/// Pings `w` once with `cfg` from sensor world pose `pose`.
pub fn ping_sonar(
    w: &World,
    cfg: &rangesim::sensor::sonar::SonarConfig,
    pose: Pose,
    seed: u64,
) -> rangesim::sensor::sonar::Ping {
    let mut sonar = rangesim::sensor::sonar::Sonar::new(w.engine, cfg.clone()).expect("sonar");
    let trajectory = Trajectory::default();
    let mut ctx = frame_ctx(w, pose, &trajectory);
    ctx.seed = seed;
    sonar.ping(&ctx).expect("ping")
}

/// Renders one structured-light frame of `w` from sensor world pose `pose`.
pub fn render_sl(
    w: &World,
    cfg: &rangesim::sensor::structured_light::StructuredLightConfig,
    pose: Pose,
    seed: u64,
) -> rangesim::sensor::structured_light::SlFrame {
    let mut sl =
        rangesim::sensor::structured_light::StructuredLight::new(w.engine, cfg.clone()).expect("structured light");
    let trajectory = Trajectory::default();
    let mut ctx = frame_ctx(w, pose, &trajectory);
    ctx.seed = seed;
    sl.render(&ctx).expect("render")
}

/// A world whose sensors run checked: every pass in WGSL on the device and, on host copies of
/// the same inputs, through its Rust twin (the cast on the CPU backend). The check records how
/// the two differ, pass by pass.
pub fn checked_world_of(scene: Scene) -> (World, &'static TwinCheck) {
    let check: &'static TwinCheck = Box::leak(Box::default());
    let engine = Engine::Checked(gpu(), check);
    let accel = Arc::new(Accel::build(&scene).expect("BVH build"));
    let caster = Caster::new(Some(gpu()), accel.clone(), &scene, Backend::Cpu).expect("caster");
    let buffers = SceneBuffers::new(&engine, &scene);
    (World { scene, accel, caster, buffers, engine }, check)
}

/// Prints how each pass's dispatches compared (shown when a test fails).
pub fn report_twins(check: &TwinCheck) {
    for d in check.diffs() {
        if d.differing > 0 {
            let worst = d
                .samples
                .iter()
                .map(|&(_, a, b)| (f32::from_bits(a) - f32::from_bits(b)).abs())
                .filter(|x| x.is_finite())
                .fold(0f32, f32::max);
            eprintln!(
                "{} binding {}: {} of {} words differ, max |Δ| {worst:e}",
                d.label, d.binding, d.differing, d.words
            );
        }
    }
}

/// Asserts that `check` saw exactly the passes of `tolerances` (label, abs, rel, outlier
/// words per dispatch) and that every dispatch of each is within its tolerance.
pub fn assert_twins(check: &TwinCheck, tolerances: &[(&str, f32, f32, usize)]) {
    let seen = check.labels();
    for label in &seen {
        assert!(tolerances.iter().any(|t| t.0 == *label), "pass {label} was checked but has no tolerance");
    }
    for &(label, abs, rel, outliers) in tolerances {
        let diffs = check.of(label);
        assert!(!diffs.is_empty(), "pass {label} never ran (seen: {seen:?})");
        for d in &diffs {
            let worst: Vec<_> = d
                .samples
                .iter()
                .take(8)
                .map(|&(i, a, b)| {
                    format!("word {i}: wgsl {a:#010x} ({}) twin {b:#010x} ({})", f32::from_bits(a), f32::from_bits(b))
                })
                .collect();
            assert!(
                d.within(abs, rel, outliers),
                "{label} binding {}: {} of {} words differ, {} beyond |Δ| ≤ {abs} + {rel}·|x| (allowed {outliers}); first: {worst:#?}",
                d.binding,
                d.differing,
                d.words,
                d.failing(abs, rel)
            );
        }
    }
}

/// Renders one time-of-flight frame of `w` from sensor world pose `pose`.
pub fn render_tof(
    w: &World,
    cfg: &rangesim::sensor::tof::TofConfig,
    pose: Pose,
    seed: u64,
) -> rangesim::sensor::tof::TofFrame {
    let tof = rangesim::sensor::tof::Tof::new(w.engine, cfg.clone()).expect("time-of-flight camera");
    let trajectory = Trajectory::default();
    let mut ctx = frame_ctx(w, pose, &trajectory);
    ctx.seed = seed;
    tof.render(&ctx).expect("render")
}

/// Writes `dir/name.gltf` (with `name.bin` and `name.png` beside it): one square, z up, of
/// corners `corners` (counter-clockwise) with texture coordinates `uv`, whose material
/// `name` has base colour factor `base` and the RGB texture `rgb` (`width` × `height`, rows
/// from the top) under a sampler with glTF wrap modes `wrap` (10497 REPEAT, 33071
/// CLAMP_TO_EDGE, 33648 MIRRORED_REPEAT).
pub fn write_textured_quad(
    dir: &std::path::Path,
    name: &str,
    corners: [[f32; 3]; 4],
    uv: [[f32; 2]; 4],
    base: [f32; 4],
    (width, height, rgb): (u32, u32, &[u8]),
    wrap: [u32; 2],
) -> std::path::PathBuf {
    let img = image::RgbImage::from_raw(width, height, rgb.to_vec()).expect("texels fill the image");
    img.save(dir.join(format!("{name}.png"))).expect("write png");
    let mut bin: Vec<u8> = corners.iter().flatten().flat_map(|f| f.to_le_bytes()).collect();
    bin.extend(uv.iter().flatten().flat_map(|f| f.to_le_bytes()));
    bin.extend([0u16, 1, 2, 0, 2, 3].iter().flat_map(|i| i.to_le_bytes()));
    std::fs::write(dir.join(format!("{name}.bin")), &bin).expect("write bin");
    let lo: Vec<f32> = (0..3).map(|k| corners.iter().map(|c| c[k]).fold(f32::MAX, f32::min)).collect();
    let hi: Vec<f32> = (0..3).map(|k| corners.iter().map(|c| c[k]).fold(f32::MIN, f32::max)).collect();
    let doc = serde_json::json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2, "material": 0}]}],
        "materials": [{"name": name, "pbrMetallicRoughness": {
            "baseColorFactor": base, "baseColorTexture": {"index": 0}, "metallicFactor": 0.0, "roughnessFactor": 1.0}}],
        "textures": [{"source": 0, "sampler": 0}],
        "samplers": [{"wrapS": wrap[0], "wrapT": wrap[1]}],
        "images": [{"uri": format!("{name}.png")}],
        "buffers": [{"uri": format!("{name}.bin"), "byteLength": bin.len()}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 48},
            {"buffer": 0, "byteOffset": 48, "byteLength": 32},
            {"buffer": 0, "byteOffset": 80, "byteLength": 12},
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": lo, "max": hi},
            {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC2"},
            {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"},
        ],
    });
    let path = dir.join(format!("{name}.gltf"));
    std::fs::write(&path, serde_json::to_string(&doc).expect("json")).expect("write gltf");
    path
}

/// The scene of mesh files `paths` (z up, in place), with the given material overrides.
pub fn scene_of(
    paths: &[std::path::PathBuf],
    overrides: &std::collections::BTreeMap<String, rangesim::scene::MaterialOverride>,
) -> Scene {
    let placements: Vec<_> = paths
        .iter()
        .map(|p| rangesim::scene::MeshPlacement {
            path: p.clone(),
            up: rangesim::scene::UpAxis::Z,
            transform: glam::Mat4::IDENTITY,
            class: 0,
            object: None,
        })
        .collect();
    rangesim::scene::assemble(&placements, overrides, &Default::default(), None).expect("scene").0
}

/// Renders one stereo frame of `w` from sensor world pose `pose`.
pub fn render_stereo(
    w: &World,
    cfg: &rangesim::sensor::stereo::StereoConfig,
    pose: Pose,
    seed: u64,
) -> rangesim::sensor::stereo::StereoFrame {
    let mut s = rangesim::sensor::stereo::Stereo::new(w.engine, cfg.clone()).expect("stereo pair");
    let trajectory = Trajectory::default();
    let mut ctx = frame_ctx(w, pose, &trajectory);
    ctx.seed = seed;
    s.render(&ctx).expect("render")
}

/// Asserts that each `(keys, key, allowed)` case, as the keys of a `kind` sensor in a scene
/// file, is refused with an error that names the file, the key path and what is allowed.
pub fn assert_bad_sensor_keys(kind: &str, cases: &[(&str, &str, &str)]) {
    let dir = tempfile::tempdir().expect("tempdir");
    std::fs::write(dir.path().join("plane.obj"), "v -1 0 -1\nv 1 0 -1\nv 1 0 1\nf 1 2 3\n").expect("obj");
    let scene = dir.path().join("scene.toml");
    for (keys, key, allowed) in cases {
        std::fs::write(&scene, format!("[[mesh]]\npath = \"plane.obj\"\n[[sensor]]\nkind = \"{kind}\"\n{keys}\n"))
            .expect("toml");
        let msg = match rangesim::config::load(&scene) {
            Ok(_) => panic!("{keys}: accepted"),
            Err(e) => e.to_string(),
        };
        assert!(msg.contains("scene.toml") && msg.contains(key) && msg.contains(allowed), "{keys}: {msg}");
    }
}

/// The mean of `v`.
pub fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// The sample standard deviation of `v` (n − 1).
pub fn std_dev(v: &[f64]) -> f64 {
    let m = mean(v);
    (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

/// A shipped scene file's configuration (`scenes/<file>`).
fn shipped_config(file: &str) -> rangesim::config::RunConfig {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes").join(file);
    rangesim::config::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A shipped scene (`scenes/<file>`) and the world pose of its sensor `sensor` at t = 0.
pub fn shipped_scene(file: &str, sensor: &str) -> (Scene, Pose) {
    let cfg = shipped_config(file);
    let spec = cfg.sensors.iter().find(|s| s.name == sensor).unwrap_or_else(|| panic!("{file} has no {sensor}"));
    let pose = cfg.trajectory.pose_at(0.0).compose(&spec.mount);
    (rangesim::render::load_scene(&cfg).unwrap_or_else(|e| panic!("{file}: {e}")), pose)
}

/// A shipped scene (`scenes/<file>`), as a run loads it.
pub fn shipped(file: &str) -> Scene {
    rangesim::render::load_scene(&shipped_config(file)).unwrap_or_else(|e| panic!("{file}: {e}"))
}

/// Runs `rangesim --quiet render SCENE --out OUT --backend BACKEND` (on Vulkan).
pub fn render_cli(scene: &std::path::Path, out: &std::path::Path, backend: &str) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_rangesim"))
        .args(["--quiet", "render"])
        .arg(scene)
        .arg("--out")
        .arg(out)
        .args(["--backend", backend])
        .env("WGPU_BACKEND", "vulkan")
        .output()
        .expect("the rangesim binary runs")
}

/// Smallest barycentric coordinate of `h`: near 0 means the ray grazes an edge.
pub fn edge_margin(h: &GpuHit) -> f32 {
    h.u.min(h.v).min(1.0 - h.u - h.v)
}

/// Compares `got` with `want`, the hits of `rays`, per ray; returns the number of
/// edge-grazing disagreements. Distances and hit points (from the barycentrics on `tris`)
/// must agree within (10 µm + 1e-5 · t) / max(|cos θ|, 0.01), θ between the ray and the
/// normal: the triangle
/// tests differ (sheared 2D edges on the GPU and the reference, Plücker products in the packet
/// kernel, and a two-level cast tests a moving triangle in its own frame), both round at the
/// scale of the vertices' coordinates, and the rounding of the plane distance and of the
/// barycentrics grows as the ray grazes the plane (both divide by a product proportional to
/// cos θ).
pub fn compare(
    label: &str,
    rays: &[rangesim::layout::GpuRay],
    tris: &[[Vec3; 3]],
    got: &[GpuHit],
    want: &[GpuHit],
) -> usize {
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
        // Rounding in the plane distance grows as 1 / cos θ too.
        let cos = Vec3::from(rays[i].dir).dot(Vec3::from(w.normal)).abs().max(0.01);
        let tol = (1e-5 + 1e-5 * w.t.abs()) / cos;
        if (g.t - w.t).abs() > tol {
            // Another, nearer surface found by one side: only allowed when grazing an edge.
            assert!(edge_margin(g).min(edge_margin(w)) < 1e-5, "{label}: ray {i}: t {} vs {}: {g:?} {w:?}", g.t, w.t);
            grazing += 1;
            continue;
        }
        if g.prim == w.prim {
            let [a, b, c] = tris[g.prim as usize];
            let at = |h: &GpuHit| a + (b - a) * h.u + (c - a) * h.v;
            let gap = at(g).distance(at(w));
            assert!(gap < tol, "{label}: ray {i}: hit points {gap} m apart: {g:?} {w:?}");
            let dn: f32 = (0..3).map(|k| (g.normal[k] - w.normal[k]).abs()).sum();
            assert!(dn < 1e-5, "{label}: ray {i}: normals {:?} vs {:?}", g.normal, w.normal);
            assert_eq!(g.material, w.material, "{label}: ray {i}: material");
        }
    }
    grazing
}

/// A binary PGM read back by hand: "P5", width, height, "255" (whitespace apart), one
/// whitespace byte, then width × height bytes, row 0 first. Returns (width, height, pixels).
pub fn read_pgm(path: &std::path::Path) -> (usize, usize, Vec<u8>) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut fields = Vec::new();
    let mut at = 0;
    while fields.len() < 4 {
        while bytes[at].is_ascii_whitespace() {
            at += 1;
        }
        let start = at;
        while !bytes[at].is_ascii_whitespace() {
            at += 1;
        }
        fields.push(String::from_utf8(bytes[start..at].to_vec()).expect("an ASCII header"));
    }
    assert_eq!((fields[0].as_str(), fields[3].as_str()), ("P5", "255"), "header {fields:?}");
    let (width, height): (usize, usize) = (fields[1].parse().unwrap(), fields[2].parse().unwrap());
    let pixels = bytes[at + 1..].to_vec();
    assert_eq!(pixels.len(), width * height, "{width} × {height} pixels after the header");
    (width, height, pixels)
}
