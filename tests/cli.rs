//! The commands as a user runs them, through the `rangesim` binary on the Vulkan backend
//! (lavapipe here): `adapters`, `render` (layout, manifest, poses, resume, overrides, depth
//! values), `cast` (distances against an analytic plane, GPU and CPU backends) and `info`.
//!
//! Set `RANGESIM_EXPECT_ADAPTER` (e.g. `llvmpipe`) to also check which adapter gets chosen.

use std::collections::BTreeMap;
use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::SystemTime;

use serde_json::Value;

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

/// Output of one successful run of the binary.
struct Run {
    stdout: String,
    stderr: String,
}

/// Runs `rangesim args…` on the Vulkan backend and asserts it exits 0 without panicking.
fn rangesim(args: &[&dyn AsRef<OsStr>]) -> Run {
    let out = Command::new(env!("CARGO_BIN_EXE_rangesim"))
        .args(args.iter().map(|a| a.as_ref()))
        .env("WGPU_BACKEND", "vulkan")
        .output()
        .expect("the rangesim binary runs");
    let run = Run {
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    };
    let shown: Vec<String> = args.iter().map(|a| a.as_ref().to_string_lossy().into_owned()).collect();
    assert!(
        out.status.success() && !run.stderr.contains("panicked"),
        "rangesim {} failed ({:?})\nstdout: {}\nstderr: {}",
        shown.join(" "),
        out.status,
        run.stdout,
        run.stderr
    );
    run
}

/// The adapter name a run must report, when the environment names one.
fn expected_adapter() -> Option<String> {
    std::env::var("RANGESIM_EXPECT_ADAPTER").ok().filter(|s| !s.is_empty())
}

/// Every regular file below `dir`, recursively.
fn files_below(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())).flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(files_below(&p));
        } else {
            out.push(p);
        }
    }
    out
}

/// Modification time of every file below `dir`.
fn mtimes(dir: &Path) -> BTreeMap<PathBuf, SystemTime> {
    files_below(dir)
        .into_iter()
        .map(|p| {
            let t = std::fs::metadata(&p).and_then(|m| m.modified()).unwrap();
            (p, t)
        })
        .collect()
}

fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: not JSON: {e}\n{text}", path.display()))
}

fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|f| f.to_le_bytes()).collect()
}

/// A tiny deterministic generator (64-bit LCG) of uniform values in [-1, 1).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f32 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((self.0 >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
    }
}

// ---------------------------------------------------------------------------------------------
// The render scene
//
// `floor.obj` is a 100 × 100 m square in the OBJ's y = −0.5 plane. OBJ defaults to y-up, so on
// load (x, y, z) → (x, −z, y) puts it in the world plane z = −0.5. The camera is mounted at
// z = 1.5 (2 m above the floor) with `rotation_deg = [0, 30, 0]`: positive pitch tips its
// forward axis 30° down. The rig moves along +x (t = 0 → x = 0, t = 1 → x = 1), which does not
// change what a camera looking at a horizontal floor measures.
//
// With cx = 16.5, cy = 12.5 the centre of pixel (16, 12) lies on the optical axis; with
// hfov 90° on 32 px, fx = fy = 16. A pixel in row v has y_n = (v + 0.5 − cy)/fy (optical y is
// down). Its ray, scaled to unit optical z, is (x_n, y_n, 1) in the optical frame, i.e.
// (1, −x_n, −y_n) in the body frame; after the pitch θ the body x axis is (cos θ, 0, −sin θ)
// and body z is (sin θ, 0, cos θ), so its world z is −(sin θ + y_n cos θ). The floor, h = 2 m
// below, is hit at depth (z along the optical axis) s = h / (sin θ + y_n cos θ), whatever the
// column.
// Centre pixel: s = 2 / sin 30° = 4 m.
// ---------------------------------------------------------------------------------------------

const FLOOR_OBJ: &str = "v -50 -0.5 -50\nv 50 -0.5 -50\nv 50 -0.5 50\nv -50 -0.5 50\nf 1 2 3\nf 1 3 4\n";

const SCENE: &str = r#"name = "floor"

[[mesh]]
path = "floor.obj"

[[sensor]]
name = "cam"
kind = "camera"
width = 32
height = 24
hfov_deg = 90
cx = 16.5
cy = 12.5
translation = [0, 0, 1.5]
rotation_deg = [0, 30, 0]

[trajectory]
rate_hz = 10

[[trajectory.keyframe]]
t = 0.0
translation = [0, 0, 0]

[[trajectory.keyframe]]
t = 1.0
translation = [1, 0, 0]

[run]
frames = 2
seed = 3
"#;

const CAMERA_HEIGHT_M: f64 = 2.0;
const PITCH_DEG: f64 = 30.0;
const FX: f64 = 16.0;
const CY: f64 = 12.5;

/// The per-frame files of the camera.
const KINDS: [&str; 15] = [
    "depth.exr",
    "depth_mm.png",
    "range.exr",
    "intensity.exr",
    "intensity.png",
    "normal.exr",
    "material.png",
    "depth.png",
    "semantic.png",
    "semantic_color.png",
    "instance.png",
    "instance_color.png",
    "velocity.exr",
    "flow.exr",
    "label_2.txt",
];

/// A temporary directory with `floor.obj` and `floor.toml`.
fn render_fixture() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("floor.obj"), FLOOR_OBJ).unwrap();
    let scene = dir.path().join("floor.toml");
    std::fs::write(&scene, SCENE).unwrap();
    (dir, scene)
}

/// Analytic depth of row `v` (see the scene description), `None` when the ray misses the floor
/// or hits it far from the centre of the square.
fn floor_depth(v: u32) -> Option<f64> {
    let (s, c) = PITCH_DEG.to_radians().sin_cos();
    let yn = (v as f64 + 0.5 - CY) / FX;
    let denom = s + yn * c;
    let depth = CAMERA_HEIGHT_M / denom;
    (denom > 0.0 && depth < 30.0).then_some(depth)
}

// ---------------------------------------------------------------------------------------------
// adapters
// ---------------------------------------------------------------------------------------------

#[test]
fn adapters_lists_and_marks_the_chosen_one() {
    let run = rangesim(&[&"adapters"]);
    let chosen: Vec<&str> = run.stdout.lines().filter(|l| l.starts_with("* ")).collect();
    assert_eq!(chosen.len(), 1, "exactly one adapter must be marked `* `:\n{}", run.stdout);
    match expected_adapter() {
        Some(want) => {
            assert!(
                chosen[0].to_lowercase().contains(&want.to_lowercase()),
                "the chosen adapter is not {want:?}:\n{}",
                run.stdout
            );
        }
        None => assert!(chosen[0].len() > 2, "the chosen adapter line has no name:\n{}", run.stdout),
    }
    for l in run.stdout.lines() {
        assert!(l.starts_with("* ") || l.starts_with("  "), "unexpected line {l:?}");
    }
}

// ---------------------------------------------------------------------------------------------
// render
// ---------------------------------------------------------------------------------------------

/// A full run: layout, manifest, poses, no temporaries; a rerun skips every frame and touches
/// no frame file; a rerun with another seed renders again.
#[test]
fn render_writes_the_run_and_resumes() {
    let (dir, scene) = render_fixture();
    let out = dir.path().join("out");
    let run = rangesim(&[&"render", &scene, &"--out", &out]);
    assert!(run.stdout.contains("rendered 2 frame(s), skipped 0"), "{}", run.stdout);
    let root = out.join("floor");

    // manifest.json
    let m = read_json(&root.join("manifest.json"));
    let hash = m["scene_hash"].as_str().expect("scene_hash is a string");
    assert_eq!(hash.len(), 64, "SHA-256 hex: {hash}");
    assert!(hash.chars().all(|c| c.is_ascii_hexdigit()), "{hash}");
    assert_eq!(m["seed"], 3);
    let sensor = &m["sensors"][0];
    assert_eq!(sensor["kind"], "camera");
    assert_eq!(sensor["name"], "cam");
    let p = &sensor["parameters"];
    assert_eq!(p["width"], 32);
    assert_eq!(p["height"], 24);
    for (key, want) in [("fx", FX), ("fy", FX), ("cx", 16.5), ("cy", CY)] {
        let got = p[key].as_f64().unwrap_or_else(|| panic!("parameters.{key} missing: {p}"));
        assert!((got - want).abs() < 1e-9, "parameters.{key} = {got}, want {want}");
    }
    let frames = m["frames"].as_array().expect("frames is an array");
    assert_eq!(frames.len(), 2);
    for (i, f) in frames.iter().enumerate() {
        let t = f["time_s"].as_f64().expect("time_s is a number");
        assert!((t - 0.1 * i as f64).abs() < 1e-9, "frame {i}: time_s = {t}");
    }

    // poses.txt (TUM): the rig at x = 0 and x = 0.1 (10 Hz along a 1 m/s keyframe segment).
    let poses = std::fs::read_to_string(root.join("poses.txt")).unwrap();
    let mut lines = poses.lines();
    assert!(lines.next().is_some_and(|h| h.starts_with('#')), "no header:\n{poses}");
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split_whitespace().map(|w| w.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len(), 2, "{poses}");
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r.len(), 8, "line {i}: {r:?}");
        let want = [0.1 * i as f64, 0.1 * i as f64, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0];
        for (k, (g, w)) in r.iter().zip(want).enumerate() {
            assert!((g - w).abs() < 1e-6, "poses line {i} value {k}: {g}, want {w}");
        }
    }

    // Per-frame files, and no temporaries anywhere.
    for frame in 0..2 {
        for kind in KINDS {
            let f = root.join("cam").join(format!("{frame:06}_{kind}"));
            assert!(f.is_file(), "missing {}", f.display());
            // Without [[object]] entries the KITTI label file has no line (as KITTI's frames
            // without objects).
            let len = std::fs::metadata(&f).unwrap().len();
            assert!(len > 0 || kind == "label_2.txt", "empty {}", f.display());
        }
    }
    let all = files_below(&out);
    let hidden: Vec<_> = all.iter().filter(|p| p.file_name().unwrap().to_string_lossy().starts_with('.')).collect();
    assert!(hidden.is_empty(), "temporary files left: {hidden:?}");
    assert_eq!(all.len(), 2 + 2 * KINDS.len(), "unexpected files: {all:?}");

    // Rerun: every frame is complete, nothing is rewritten.
    let before = mtimes(&root.join("cam"));
    std::thread::sleep(std::time::Duration::from_millis(20));
    let run = rangesim(&[&"render", &scene, &"--out", &out]);
    assert!(run.stdout.contains("rendered 0 frame(s), skipped 2"), "{}", run.stdout);
    assert_eq!(mtimes(&root.join("cam")), before, "a resumed run rewrote frame files");

    // Another seed: the manifest no longer matches, so every frame is rendered again.
    let run = rangesim(&[&"render", &scene, &"--out", &out, &"--seed", &"5"]);
    assert!(run.stdout.contains("rendered 2 frame(s), skipped 0"), "{}", run.stdout);
    assert_eq!(read_json(&root.join("manifest.json"))["seed"], 5);
    assert_ne!(mtimes(&root.join("cam")), before, "a run with another seed reused the frames");
}

#[test]
fn render_frames_override() {
    let (dir, scene) = render_fixture();
    let out = dir.path().join("out");
    let run = rangesim(&[&"render", &scene, &"--out", &out, &"--frames", &"1", &"-q"]);
    assert!(run.stdout.trim().is_empty(), "-q printed: {}", run.stdout);
    let root = out.join("floor");
    let m = read_json(&root.join("manifest.json"));
    assert_eq!(m["frames"].as_array().map(Vec::len), Some(1));
    let poses = std::fs::read_to_string(root.join("poses.txt")).unwrap();
    assert_eq!(poses.lines().count(), 2, "header + 1 pose:\n{poses}");
    for kind in KINDS {
        assert!(root.join("cam").join(format!("000000_{kind}")).is_file(), "missing frame 0 {kind}");
        assert!(!root.join("cam").join(format!("000001_{kind}")).exists(), "frame 1 {kind} written");
    }
}

/// Depth and range of the floor seen by the pitched camera, against the formula in the scene
/// description: centre pixel 4 m (within 1e-5), every row that sees the floor within 1e-5
/// relative, rows above the horizon NaN. Both cast backends.
#[test]
fn render_depth_matches_the_plane() {
    for backend in ["gpu", "cpu"] {
        let (dir, scene) = render_fixture();
        let out = dir.path().join("out");
        rangesim(&[&"render", &scene, &"--out", &out, &"--frames", &"1", &"--backend", &backend]);
        let cam = out.join("floor").join("cam");
        let depth = rangesim::output::exr::read(&cam.join("000000_depth.exr")).unwrap();
        assert_eq!((depth.width, depth.height, depth.channels), (32, 24, 1));
        let centre = depth.data[12 * 32 + 16] as f64;
        assert!((centre - 4.0).abs() <= 1e-5, "{backend}: centre depth {centre}, want 4");
        let range = rangesim::output::exr::read(&cam.join("000000_range.exr")).unwrap();
        let centre_range = range.data[12 * 32 + 16] as f64;
        assert!((centre_range - 4.0).abs() <= 1e-5, "{backend}: centre range {centre_range}, want 4");

        let mut checked = 0;
        for v in 0..24u32 {
            for u in 0..32u32 {
                let got = depth.data[(v * 32 + u) as usize];
                match floor_depth(v) {
                    Some(want) => {
                        let err = (got as f64 - want).abs();
                        assert!(err <= 1e-5 * want, "{backend}: pixel ({u}, {v}): depth {got}, want {want}");
                        checked += 1;
                    }
                    None if (v as f64 + 0.5 - CY) / FX < -0.6 => {
                        assert!(got.is_nan(), "{backend}: pixel ({u}, {v}) looks above the horizon: {got}")
                    }
                    None => {}
                }
            }
        }
        assert!(checked >= 32 * 12, "{backend}: only {checked} pixels checked");
    }
}

/// Without any Vulkan driver (the loader pointed at none, so wgpu finds no adapter at all),
/// `--backend cpu` renders the floor natively and its depth matches the plane, `auto` does the
/// same, while `--backend gpu` fails and says how to get a driver: the native path needs no
/// device. The room rig renders too, every sensor's files written.
#[test]
fn render_without_any_vulkan_driver() {
    let (dir, scene) = render_fixture();
    let none = dir.path().join("no-driver.json");
    let run = |backend: &str, out: &Path| {
        Command::new(env!("CARGO_BIN_EXE_rangesim"))
            .args([OsStr::new("render"), scene.as_os_str(), OsStr::new("--out"), out.as_os_str()])
            .args(["--frames", "1", "-q", "--backend", backend])
            .env("WGPU_BACKEND", "vulkan")
            .env("VK_ICD_FILENAMES", &none)
            .env("VK_DRIVER_FILES", &none)
            .output()
            .expect("the rangesim binary runs")
    };
    let gpu = run("gpu", &dir.path().join("gpu"));
    let stderr = String::from_utf8_lossy(&gpu.stderr);
    assert!(!gpu.status.success() && stderr.contains("mesa-vulkan-drivers"), "gpu without a driver: {stderr}");
    for backend in ["cpu", "auto"] {
        let out = dir.path().join(backend);
        let r = run(backend, &out);
        assert!(r.status.success(), "{backend} without a driver: {}", String::from_utf8_lossy(&r.stderr));
        let manifest = read_json(&out.join("floor").join("manifest.json"));
        assert_eq!(manifest["passes"], "cpu", "{backend}: {manifest}");
        assert_eq!(manifest["backend"], "cpu");
        let depth = rangesim::output::exr::read(&out.join("floor").join("cam").join("000000_depth.exr")).unwrap();
        let centre = depth.data[12 * 32 + 16] as f64;
        assert!((centre - 4.0).abs() <= 1e-5, "{backend}: centre depth {centre}, want 4");
    }
    // The shipped room rig, every sensor, natively without a driver: each sensor's files.
    let room = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/room.toml");
    let out = dir.path().join("room");
    let r = Command::new(env!("CARGO_BIN_EXE_rangesim"))
        .args([OsStr::new("render"), room.as_os_str(), OsStr::new("--out"), out.as_os_str()])
        .args(["--frames", "1", "-q", "--backend", "cpu"])
        .env("WGPU_BACKEND", "vulkan")
        .env("VK_ICD_FILENAMES", &none)
        .env("VK_DRIVER_FILES", &none)
        .output()
        .expect("the rangesim binary runs");
    assert!(r.status.success(), "room without a driver: {}", String::from_utf8_lossy(&r.stderr));
    let manifest = read_json(&out.join("room").join("manifest.json"));
    for sensor in manifest["sensors"].as_array().expect("sensors") {
        let name = sensor["name"].as_str().expect("name");
        for file in sensor["files"].as_array().expect("files") {
            let suffix = file.as_str().expect("file");
            let path = rangesim::output::product_path(&out.join("room"), name, 0, suffix);
            assert!(path.is_file(), "room without a driver: {} missing", path.display());
        }
    }
}

// ---------------------------------------------------------------------------------------------
// cast
//
// `wall.obj` is the plane x = 3 (y, z in ±10 m), in the file's own coordinates (`cast` applies
// no up-axis rotation). A ray from o with unit direction d, d.x > 0, hits it at
// t = (3 − o.x) / d.x; rays with d.x < 0 miss (+inf).
// ---------------------------------------------------------------------------------------------

const WALL_OBJ: &str = "v 3 -10 -10\nv 3 10 -10\nv 3 10 10\nv 3 -10 10\nf 1 2 3\nf 1 3 4\n";

/// 100 rays from near the origin: 80 toward the wall, every fifth pointing away.
fn wall_rays() -> (Vec<f32>, Vec<f64>) {
    let mut rng = Lcg(17);
    let (mut rays, mut want) = (Vec::new(), Vec::new());
    for i in 0..100 {
        let o = [rng.next() * 0.5, rng.next(), rng.next()];
        let sign = if i % 5 == 0 { -1.0 } else { 1.0 };
        let d = [sign, rng.next(), rng.next()];
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let d = d.map(|c| c / len);
        rays.extend_from_slice(&o);
        rays.extend_from_slice(&d);
        want.push(if d[0] > 0.0 { (3.0 - o[0] as f64) / d[0] as f64 } else { f64::INFINITY });
    }
    (rays, want)
}

fn cast_with(backend: &str, extra: &[&str]) -> Vec<f32> {
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("wall.obj");
    std::fs::write(&mesh, WALL_OBJ).unwrap();
    let (rays, want) = wall_rays();
    let rays_file = dir.path().join("rays.bin");
    std::fs::write(&rays_file, f32_bytes(&rays)).unwrap();
    let out = dir.path().join("t.bin");
    let mut args: Vec<&dyn AsRef<OsStr>> =
        vec![&"cast", &mesh, &"--rays", &rays_file, &"--out", &out, &"--repeat", &"2", &"--backend", &backend];
    args.extend(extra.iter().map(|a| a as &dyn AsRef<OsStr>));
    let run = rangesim(&args);

    let lines: Vec<&str> = run.stdout.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{backend}: expected one JSON line:\n{}", run.stdout);
    let v: Value = serde_json::from_str(lines[0]).unwrap_or_else(|e| panic!("{backend}: {e}: {}", lines[0]));
    let adapter = v["adapter"].as_str().expect("adapter");
    if backend == "cpu" {
        // The CPU backend opens no device.
        assert_eq!(adapter, "none");
    } else if let Some(want) = expected_adapter() {
        assert!(adapter.to_lowercase().contains(&want.to_lowercase()), "adapter {adapter:?}, want {want:?}");
    }
    assert!(!adapter.is_empty());
    assert_eq!(v["backend"], backend);
    assert_eq!(v["triangles"], 2);
    assert!(v["build_s"].as_f64().is_some_and(|s| s >= 0.0), "build_s: {v}");
    let cast_s = v["cast_s"].as_array().expect("cast_s is an array");
    assert_eq!(cast_s.len(), 2, "{v}");
    assert!(cast_s.iter().all(|s| s.as_f64().is_some_and(|s| s >= 0.0)), "{v}");

    let bytes = std::fs::read(&out).unwrap();
    assert_eq!(bytes.len(), 4 * 100, "{backend}: 4 bytes per ray");
    let t: Vec<f32> = bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    for (i, (got, want)) in t.iter().zip(&want).enumerate() {
        if want.is_infinite() {
            assert!(*got == f32::INFINITY, "{backend}: ray {i} points away but got {got}");
        } else {
            let err = (*got as f64 - want).abs();
            assert!(err <= 1e-5 * want, "{backend}: ray {i}: t = {got}, want {want}");
        }
    }
    let leftovers: Vec<_> = files_below(dir.path())
        .into_iter()
        .filter(|p| p.file_name().unwrap().to_string_lossy().starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
    t
}

#[test]
fn cast_gpu_and_cpu_match_the_plane_and_each_other() {
    let gpu = cast_with("gpu", &[]);
    let cpu = cast_with("cpu", &[]);
    // The same 100 rays as a 10 × 10 image (the CPU backend traces 8 × 8 tiles, cut at the
    // edges), and as a 7-wide one (rows that do not fill a tile).
    let tiled = cast_with("cpu", &["--image-width", "10"]);
    let narrow = cast_with("cpu", &["--image-width", "7"]);
    let scan = cast_with("cpu", &["--image-width", "10", "--tile-width", "4"]);
    for (i, (g, c)) in gpu.iter().zip(&cpu).enumerate() {
        let same = (g.is_infinite() && g == c) || (g - c).abs() <= 1e-5 * c.abs();
        assert!(same, "ray {i}: gpu {g}, cpu {c}");
        assert!(
            tiled[i] == *c && narrow[i] == *c && scan[i] == *c,
            "ray {i}: layouts differ: {c} {} {} {}",
            tiled[i],
            narrow[i],
            scan[i]
        );
    }
}

// ---------------------------------------------------------------------------------------------
// info
// ---------------------------------------------------------------------------------------------

fn assert_vec3(v: &Value, want: [f64; 3], what: &str) {
    let got: Vec<f64> = v
        .as_array()
        .unwrap_or_else(|| panic!("{what} is not an array: {v}"))
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(got.len(), 3, "{what}: {v}");
    for k in 0..3 {
        assert!((got[k] - want[k]).abs() < 1e-5, "{what}: {got:?}, want {want:?}");
    }
}

/// A mesh file is described in its own coordinates.
#[test]
fn info_on_a_mesh_file() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("wall.obj");
    std::fs::write(&mesh, WALL_OBJ).unwrap();
    let run = rangesim(&[&"info", &mesh]);
    let v: Value = serde_json::from_str(&run.stdout).unwrap_or_else(|e| panic!("{e}: {}", run.stdout));
    assert_eq!(v["triangles"], 2);
    assert_vec3(&v["bounds_min"], [3.0, -10.0, -10.0], "bounds_min");
    assert_vec3(&v["bounds_max"], [3.0, 10.0, 10.0], "bounds_max");
}

/// A scene file is described in the world: `floor.obj` rotated y-up → z-up to the plane
/// z = −0.5 with x, y in ±50, then scaled by 2 (→ ±100, z = −1) and translated by (1, 2, 3)
/// (→ x −99..101, y −98..102, z = 2).
#[test]
fn info_on_a_scene_file() {
    let (dir, _) = render_fixture();
    let scene = dir.path().join("placed.toml");
    std::fs::write(
        &scene,
        "[[mesh]]\npath = \"floor.obj\"\nscale = 2.0\ntranslation = [1, 2, 3]\n\
         [[sensor]]\nname = \"cam\"\nkind = \"camera\"\nwidth = 8\nheight = 6\n",
    )
    .unwrap();
    let run = rangesim(&[&"info", &scene]);
    let v: Value = serde_json::from_str(&run.stdout).unwrap_or_else(|e| panic!("{e}: {}", run.stdout));
    assert_eq!(v["triangles"], 2);
    assert_vec3(&v["bounds_min"], [-99.0, -98.0, 2.0], "bounds_min");
    assert_vec3(&v["bounds_max"], [101.0, 102.0, 2.0], "bounds_max");
    let sensors = v["sensors"].as_array().expect("sensors");
    assert_eq!(sensors.len(), 1);
    assert!(sensors[0].as_str().is_some_and(|s| s.contains("cam") && s.contains("camera")), "{v}");
}
