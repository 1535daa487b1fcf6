//! Semantic labels: the `class` of a `[[mesh]]` entry and of a `[material."Name"]` table (the
//! material's wins), the manifest's `classes`, and the camera's `semantic.png` and its colour
//! preview, on both backends, against the classes worked out from the geometry by hand.

use std::path::Path;
use std::process::Command;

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

fn render(scene: &Path, out: &Path, backend: &str) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rangesim"))
        .args(["--quiet", "render"])
        .arg(scene)
        .arg("--out")
        .arg(out)
        .args(["--backend", backend])
        .env("WGPU_BACKEND", "vulkan")
        .output()
        .expect("the rangesim binary runs")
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
