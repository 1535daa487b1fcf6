//! Semantic labels: the `class` of a `[[mesh]]` entry and of a `[material."Name"]` table (the
//! material's wins), the manifest's `classes`, and the camera's `semantic.png` and its colour
//! preview, on both backends, against the classes worked out from the geometry by hand.

mod common;

use common::render_cli as render;

use std::path::Path;

const SCENE: &str = r#"
name = "labels"

[[mesh]]
path = "floor.obj"
up = "z"
class = "road"

[[mesh]]
path = "wall.obj"
up = "z"
class = "dock"

[material."brick"]
class = "building"

[[sensor]]
name = "cam"
kind = "camera"
width = 64
height = 48
hfov_deg = 90
translation = [0, 0, 1]

[run]
frames = 1
"#;

/// A floor (z = 0) and a wall at x = 3 m: brick up to z = 1 m, plaster from 1 to 2 m.
fn write_scene(dir: &Path, scene: &str) -> std::path::PathBuf {
    let floor = "v -1 -20 0\nv 30 -20 0\nv 30 20 0\nv -1 20 0\nf 1 2 3\nf 1 3 4\n";
    let wall = "mtllib wall.mtl\nv 3 -20 0\nv 3 20 0\nv 3 20 1\nv 3 -20 1\nv 3 20 2\nv 3 -20 2\n\
                usemtl brick\nf 1 2 3\nf 1 3 4\nusemtl plaster\nf 4 3 5\nf 4 5 6\n";
    let mtl = "newmtl brick\nKd 0.8 0.3 0.2\nnewmtl plaster\nKd 0.9 0.9 0.9\n";
    for (name, text) in [("floor.obj", floor), ("wall.obj", wall), ("wall.mtl", mtl), ("labels.toml", scene)] {
        std::fs::write(dir.join(name), text).expect("write");
    }
    dir.join("labels.toml")
}

#[test]
fn camera_labels_follow_the_mesh_and_material_classes() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = write_scene(dir.path(), SCENE);
    let mut images = Vec::new();
    for backend in ["cpu", "gpu"] {
        let out = dir.path().join(backend);
        let run = render(&scene, &out, backend);
        assert!(run.status.success(), "{backend}: {}", String::from_utf8_lossy(&run.stderr));
        let cam = out.join("labels/cam");
        let semantic = rangesim::output::png::read_u16(&cam.join("000000_semantic.png")).expect("semantic.png");
        assert_eq!((semantic.width, semantic.height), (64, 48));
        // fy = 32 px: row r looks tan⁻¹((r + 0.5 − 24)/32) below the horizon. The wall's top
        // (z = 2 m at 3 m, 18.4° up) and its brick/plaster seam (the horizon) and its foot
        // (18.4° down) fall between rows 13|14, 23|24 and 34|35.
        let at = |row: u32| semantic.data[(row * 64 + 32) as usize];
        for (rows, class, what) in [
            (0..13, 0, "sky"),
            (14..23, 1000, "plaster: the mesh's dock"),
            (24..34, 50, "brick: building"),
            (36..48, 40, "floor: road"),
        ] {
            for r in rows {
                assert_eq!(at(r), class, "{backend}: row {r} should be {what}");
            }
        }
        let color = image::open(cam.join("000000_semantic_color.png")).expect("semantic_color.png").to_rgb8();
        assert_eq!(color.get_pixel(32, 40).0, [255, 0, 255], "{backend}: road is SemanticKITTI's magenta");
        assert_eq!(color.get_pixel(32, 30).0, [255, 200, 0], "{backend}: building");
        assert_eq!(color.get_pixel(32, 5).0, [0, 0, 0], "{backend}: no hit is black");
        let manifest: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("labels/manifest.json")).expect("manifest"))
                .expect("json");
        let classes: Vec<(u64, &str)> = manifest["classes"]
            .as_array()
            .expect("classes")
            .iter()
            .map(|c| (c["id"].as_u64().unwrap_or(9999), c["name"].as_str().unwrap_or("")))
            .collect();
        assert_eq!(classes, [(0, "unlabeled"), (40, "road"), (1000, "dock"), (50, "building")]);
        images.push(semantic.data);
    }
    let differ = images[0].iter().zip(&images[1]).filter(|(a, b)| a != b).count();
    assert!(differ <= images[0].len() / 100, "{differ} pixels' labels differ between the backends");
}

#[test]
fn bad_class_names_name_the_key() {
    let dir = tempfile::tempdir().expect("temp dir");
    for (from, to, key) in [
        ("class = \"dock\"", "class = \"a dock\"", "mesh[1].class"),
        ("class = \"building\"", "class = \"\"", "material.\"brick\".class"),
    ] {
        let scene = write_scene(dir.path(), &SCENE.replace(from, to));
        let run = render(&scene, &dir.path().join("out"), "cpu");
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "{to} was accepted");
        assert!(err.contains("labels.toml") && err.contains(key) && err.contains("letters, digits"), "{err}");
    }
}

/// The labels scene seen while the rig turns, then drives: from t = 0 to 1 s it yaws 0.5 rad in
/// place (the camera on the axis: a pure rotation), from 1 to 2 s it drives 2 m along world x
/// at that heading. One frame a second, with a camera and a ToF camera of the same intrinsics.
const MOVING: &str = r#"
[[sensor]]
name = "tof"
kind = "tof"
preset = "generic"
width = 64
height = 48
hfov_deg = 90
translation = [0, 0, 1]

[trajectory]
rate_hz = 1.0

[[trajectory.keyframe]]
t = 0.0
translation = [0, 0, 0]
rotation_deg = [0, 0, 0]

[[trajectory.keyframe]]
t = 1.0
translation = [0, 0, 0]
rotation_deg = [0, 0, 28.64788976]

[[trajectory.keyframe]]
t = 2.0
translation = [2, 0, 0]
rotation_deg = [0, 0, 28.64788976]
"#;

/// The camera's and the ToF camera's ground truth from the known motion, on both backends:
/// - frame 0 (turning): the flow is the homography of the rotation, K·Rᵀ·K⁻¹, whatever the
///   depth: each pixel's ray turned 0.5 rad about the world z axis, projected again (by hand
///   from the intrinsics, fx = 32 px, principal point (32, 24));
/// - frame 1 (driving at 2 m/s along world x, heading 0.5 rad): every surface point moves at
///   −v relative to the camera, in the optical frame (x right = −body y, y down = −body z,
///   z forward = body x): (−2 sin 0.5, 0, −2 cos 0.5) m/s;
/// - the instance image is the scene entry + 1 (floor 1, wall 2), NaN where nothing is seen,
///   and the ToF camera writes the camera's truth, pixel for pixel.
#[test]
fn camera_truth_follows_the_known_motion() {
    let dir = tempfile::tempdir().expect("temp dir");
    let text = SCENE.replace("[run]\nframes = 1", &format!("{MOVING}\n[run]\nframes = 2"));
    let scene = write_scene(dir.path(), &text);
    let (f, c) = (32.0f64, [32.0f64, 24.0]);
    for backend in ["cpu", "gpu"] {
        let out = dir.path().join(backend);
        let run = render(&scene, &out, backend);
        assert!(run.status.success(), "{backend}: {}", String::from_utf8_lossy(&run.stderr));
        let file = |sensor: &str, frame: u32, suffix: &str| out.join(format!("labels/{sensor}/{frame:06}_{suffix}"));
        let exr = |p: std::path::PathBuf| rangesim::output::exr::read(&p).unwrap_or_else(|e| panic!("{e}"));
        let flow = exr(file("cam", 0, "flow.exr"));
        assert_eq!((flow.width, flow.height, flow.channels), (64, 48, 2));
        let (yaw, mut checked) = (0.5f64, 0);
        for y in 0..48 {
            for x in 0..64 {
                let i = (y * 64 + x) as usize;
                let (du, dv) = (flow.data[2 * i] as f64, flow.data[2 * i + 1] as f64);
                let range = exr(file("cam", 0, "range.exr")).data[i];
                if !range.is_finite() {
                    assert!(du.is_nan() && dv.is_nan(), "{backend}: ({x}, {y}) sees nothing: flow NaN");
                    continue;
                }
                // The pixel's ray in the body frame (x forward, y left, z up), turned by −yaw
                // into the next frame's body frame, projected again.
                let (ox, oy) = ((x as f64 + 0.5 - c[0]) / f, (y as f64 + 0.5 - c[1]) / f);
                let body = glam::DVec3::new(1.0, -ox, -oy);
                let next = glam::DQuat::from_rotation_z(-yaw) * body;
                let (u, v) = (c[0] - f * next.y / next.x, c[1] - f * next.z / next.x);
                let want = (u - (x as f64 + 0.5), v - (y as f64 + 0.5));
                assert!(
                    (du - want.0).abs() < 2e-3 && (dv - want.1).abs() < 2e-3,
                    "{backend}: ({x}, {y}) flow ({du}, {dv}) vs {want:?}"
                );
                checked += 1;
            }
        }
        assert!(checked > 64 * 48 / 2, "{backend}: {checked} pixels with a flow");
        let velocity = exr(file("cam", 1, "velocity.exr"));
        let want = [-2.0 * yaw.sin(), 0.0, -2.0 * yaw.cos()];
        let mut seen = 0;
        for v in velocity.data.chunks_exact(3).filter(|v| v[0].is_finite()) {
            assert!((0..3).all(|k| (v[k] as f64 - want[k]).abs() < 1e-5), "{backend}: velocity {v:?} vs {want:?}");
            seen += 1;
        }
        assert!(seen > 64 * 48 / 2, "{backend}: {seen} pixels with a velocity");
        let instance = rangesim::output::png::read_u16(&file("cam", 0, "instance.png")).expect("instance.png");
        assert_eq!(instance.data[(40 * 64 + 32) as usize], 1, "{backend}: the floor is the first entry");
        assert_eq!(instance.data[(30 * 64 + 32) as usize], 2, "{backend}: the wall is the second");
        assert_eq!(instance.data[(2 * 64 + 32) as usize], 0, "{backend}: the sky is none");
        // The ToF camera: the same truth as the camera (same intrinsics and pose).
        for frame in 0..2 {
            for name in ["semantic.png", "instance.png"] {
                let a = rangesim::output::png::read_u16(&file("cam", frame, name)).expect("png");
                let b = rangesim::output::png::read_u16(&file("tof", frame, name)).expect("tof png");
                assert_eq!(a.data, b.data, "{backend}: tof {name} of frame {frame}");
            }
            for name in ["velocity.exr", "flow.exr"] {
                let (a, b) = (exr(file("cam", frame, name)), exr(file("tof", frame, name)));
                let same = a.data.iter().zip(&b.data).all(|(a, b)| (a.is_nan() && b.is_nan()) || (a - b).abs() < 1e-4);
                assert!(same, "{backend}: tof {name} of frame {frame}");
            }
        }
    }
}

/// `ground_truth = false` leaves a sensor's truth files out (and their work): the camera
/// writes its own images only, the manifest says so and lists only those, and a rerun finds the
/// frame complete without them.
#[test]
fn ground_truth_can_be_turned_off() {
    let dir = tempfile::tempdir().expect("temp dir");
    let text =
        SCENE.replace("name = \"cam\"\nkind = \"camera\"", "name = \"cam\"\nkind = \"camera\"\nground_truth = false");
    let scene = write_scene(dir.path(), &text);
    let out = dir.path().join("out");
    let run = render(&scene, &out, "cpu");
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let files: Vec<String> = std::fs::read_dir(out.join("labels/cam"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(files.iter().any(|f| f.ends_with("_depth.exr")), "{files:?}");
    for gone in rangesim::config::GROUND_TRUTH_FILES {
        assert!(!files.iter().any(|f| f.ends_with(gone)), "{gone} written: {files:?}");
    }
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("labels/manifest.json")).unwrap()).unwrap();
    let cam = &manifest["sensors"][0];
    assert_eq!(cam["ground_truth"], false);
    assert_eq!(cam["files"].as_array().unwrap().len(), files.len(), "the manifest lists what was written");
    let again = render(&scene, &out, "cpu");
    assert!(again.status.success() && !String::from_utf8_lossy(&again.stderr).contains("error"));
    let bad = write_scene(dir.path(), &SCENE.replace("kind = \"camera\"", "kind = \"camera\"\nground_truth = 1"));
    let run = render(&bad, &out, "cpu");
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success() && err.contains("sensor[0].ground_truth") && err.contains("true or false"), "{err}");
}
