//! `[[object]]` entries: labelled instances that stand still or move (constant velocity,
//! keyframes, a TUM file), placed at each ray's time. A 1 m box drives at 10 m/s past a
//! planar lidar and a camera; its points and pixels carry its class and instance, its velocity
//! and its optical flow, against the positions and speeds worked out by hand; bad entries are
//! refused with the key named.

mod common;

use common::render_cli as render;

use std::path::Path;

/// A floor (the `[[mesh]]`, road) and a 1 m box (`car`, instance 2) starting with its centre
/// at (5, −3, 0.5) and driving at 10 m/s along world y; a SICK LMS 200 and a 64 × 48 camera
/// (fx = 32 px) at the origin, 0.5 m up, looking along x; 10 frames a second.
const SCENE: &str = r#"
name = "objects"

[[mesh]]
path = "floor.obj"
up = "z"
class = "road"

[[object]]
name = "car"
path = "box.obj"
up = "z"
class = "car"
translation = [5, -3, 0.5]
velocity = [0, 10, 0]

[[sensor]]
name = "scan"
kind = "lidar"
preset = "sick_lms200"
range_noise_m = 0
range_resolution_m = 0
translation = [0, 0, 0.5]

[[sensor]]
name = "cam"
kind = "camera"
width = 64
height = 48
hfov_deg = 90
translation = [0, 0, 0.5]

[trajectory]
rate_hz = 10

[run]
frames = 3
"#;

const FLOOR: &str = "v -1 -30 0\nv 40 -30 0\nv 40 30 0\nv -1 30 0\nf 1 2 3\nf 1 3 4\n";

/// A unit cube centred on its origin.
const BOX: &str = "v -0.5 -0.5 -0.5\nv 0.5 -0.5 -0.5\nv 0.5 0.5 -0.5\nv -0.5 0.5 -0.5\n\
                   v -0.5 -0.5 0.5\nv 0.5 -0.5 0.5\nv 0.5 0.5 0.5\nv -0.5 0.5 0.5\n\
                   f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\n\
                   f 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n";

fn write(dir: &Path, scene: &str) -> std::path::PathBuf {
    for (name, text) in [("floor.obj", FLOOR), ("box.obj", BOX), ("objects.toml", scene)] {
        std::fs::write(dir.join(name), text).expect("write");
    }
    dir.join("objects.toml")
}

#[test]
fn a_moving_box_is_labelled_where_it_is_with_its_velocity_and_flow() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = write(dir.path(), SCENE);
    for backend in ["cpu", "gpu"] {
        let out = dir.path().join(backend);
        let run = render(&scene, &out, backend);
        assert!(run.status.success(), "{backend}: {}", String::from_utf8_lossy(&run.stderr));
        let root = out.join("objects");
        let manifest: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(root.join("manifest.json")).expect("manifest"))
                .expect("json");
        let instances: Vec<(u64, &str, u64, &str)> = manifest["instances"]
            .as_array()
            .expect("instances")
            .iter()
            .map(|i| {
                (
                    i["id"].as_u64().unwrap(),
                    i["name"].as_str().unwrap(),
                    i["class"].as_u64().unwrap(),
                    i["motion"].as_str().unwrap(),
                )
            })
            .collect();
        assert_eq!(instances, [(1, "mesh[0]", 40, "mesh"), (2, "car", 10, "constant velocity")], "{backend}");
        for frame in 0..3u32 {
            // The box's centre at the frame's time: y = −3 + 10·t, t = frame / 10.
            let y = -3.0 + frame as f64;
            let path = root.join(format!("scan/{frame:06}.ply"));
            let points = rangesim::output::pointcloud::decode_ply(&path, &std::fs::read(&path).unwrap()).unwrap();
            let on_box: Vec<_> = points.iter().filter(|p| p.instance == 2).collect();
            // From the origin (y = 0, beside the box) the scanner sees the front face (x = 4.5,
            // y within ±0.5 of the centre) and the side facing it (y = centre + 0.5, x 4.5 to 5.5).
            assert!(on_box.len() >= 10, "{backend} frame {frame}: {} points on the box", on_box.len());
            // Each beam meets the box where it is at the beam's firing time, p.time after the
            // frame's: the scan (13 ms) sees it move by 13 cm.
            let mut front = 0;
            for p in &on_box {
                assert_eq!(p.label, 10, "{backend}: the box is a car");
                let (px, py) = (p.x as f64, p.y as f64);
                let y = y + 10.0 * p.time as f64;
                let on_front = (px - 4.5).abs() < 1e-3 && (py - y).abs() <= 0.5 + 1e-3;
                let on_side = (py - (y + 0.5)).abs() < 1e-3 && (4.5 - 1e-3..=5.5 + 1e-3).contains(&px);
                assert!(on_front || on_side, "{backend} frame {frame}: ({px}, {py}) is not on the box at y {y}");
                front += on_front as usize;
                // A still sensor: the point moves at the box's 10 m/s along y; radially 10·y/r.
                let [vx, vy, vz] = p.velocity;
                assert!(vx.abs() < 1e-5 && (vy - 10.0).abs() < 1e-5 && vz.abs() < 1e-5, "{backend}: {p:?}");
                let r = (p.x * p.x + p.y * p.y + p.z * p.z).sqrt();
                assert!((p.radial_velocity - 10.0 * p.y / r).abs() < 1e-4, "{backend}: {p:?}");
            }
            assert!(front >= 10, "{backend} frame {frame}: {front} points on the front face");
            // The rest stands still before a still sensor.
            assert!(
                points.iter().filter(|p| p.instance != 2).all(|p| p.velocity == [0.0; 3]),
                "{backend}: still points"
            );
            // The camera: the box's pixels are instance 2; they move at −10 m/s along optical
            // x (image right is body −y) and flow −fx·1 m/4.5 m = −7.11 px in 0.1 s.
            let file = |suffix: &str| root.join(format!("cam/{frame:06}_{suffix}"));
            let instance = rangesim::output::png::read_u16(&file("instance.png")).expect("instance.png");
            let velocity = rangesim::output::exr::read(&file("velocity.exr")).expect("velocity");
            let flow = rangesim::output::exr::read(&file("flow.exr")).expect("flow");
            let range = rangesim::output::exr::read(&file("range.exr")).expect("range");
            let mut face = 0;
            for i in 0..64 * 48 {
                if instance.data[i] != 2 {
                    continue;
                }
                let v = &velocity.data[3 * i..3 * i + 3];
                assert!((v[0] + 10.0).abs() < 1e-4 && v[1].abs() < 1e-4 && v[2].abs() < 1e-4, "{backend}: {v:?}");
                // Pixels on the front face (depth 4.5 m) flow exactly −32/4.5 px.
                let (x, y_px) = ((i % 64) as f64 + 0.5, (i / 64) as f64 + 0.5);
                let (ox, oy) = ((x - 32.0) / 32.0, (y_px - 24.0) / 32.0);
                let depth = range.data[i] as f64 / (1.0 + ox * ox + oy * oy).sqrt();
                if (depth - 4.5).abs() < 1e-3 {
                    assert!(
                        (flow.data[2 * i] as f64 + 32.0 / 4.5).abs() < 1e-3,
                        "{backend}: flow {}",
                        flow.data[2 * i]
                    );
                    assert!(flow.data[2 * i + 1].abs() < 1e-3, "{backend}: vertical flow {}", flow.data[2 * i + 1]);
                    face += 1;
                }
            }
            assert!(face >= 20, "{backend} frame {frame}: {face} pixels on the box's front face");
            // objects.json: the box where it is, its velocity, and what each sensor saw of it.
            let doc: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(root.join(format!("objects/{frame:06}.json"))).unwrap())
                    .unwrap();
            let car = &doc["objects"][0];
            assert_eq!(
                (car["name"].as_str(), car["instance"].as_u64(), car["class"].as_u64()),
                (Some("car"), Some(2), Some(10))
            );
            let num = |v: &serde_json::Value| v.as_f64().unwrap();
            let centre: Vec<f64> = car["box"]["centre"].as_array().unwrap().iter().map(num).collect();
            assert!(
                (centre[0] - 5.0).abs() < 1e-9 && (centre[1] - y).abs() < 1e-9 && (centre[2] - 0.5).abs() < 1e-9,
                "{centre:?}"
            );
            let size: Vec<f64> = car["box"]["size"].as_array().unwrap().iter().map(num).collect();
            assert!(size.iter().all(|s| (s - 1.0).abs() < 1e-6), "{size:?}");
            let v: Vec<f64> = car["velocity_m_s"].as_array().unwrap().iter().map(num).collect();
            assert!((v[1] - 10.0).abs() < 1e-9 && v[0].abs() < 1e-9, "{v:?}");
            let in_scan: Vec<f64> = car["sensors"]["scan"]["centre"].as_array().unwrap().iter().map(num).collect();
            assert!(
                (in_scan[0] - 5.0).abs() < 1e-9 && (in_scan[1] - y).abs() < 1e-9 && in_scan[2].abs() < 1e-9,
                "{in_scan:?}"
            );
            assert_eq!(car["sensors"]["scan"]["hits"].as_u64(), Some(on_box.len() as u64), "{backend}: scan hits");
            let pixels = instance.data.iter().filter(|&&i| i == 2).count() as u64;
            assert_eq!(car["sensors"]["cam"]["hits"].as_u64(), Some(pixels), "{backend}: camera hits");
            // KITTI label_2: one Car, unoccluded and untruncated, its 2D box the bounds of its
            // pixels, 1 × 1 × 1 m, its bottom centre at (−y, 0.5, 5) in the optical frame
            // (x right, y down, z forward), heading along the optical z: rotation_y = −π/2.
            let text = std::fs::read_to_string(file("label_2.txt")).expect("label_2.txt");
            let lines: Vec<&str> = text.lines().collect();
            assert_eq!(lines.len(), 1, "{backend}: {text}");
            let f: Vec<&str> = lines[0].split(' ').collect();
            assert_eq!((f.len(), f[0], f[1], f[2]), (15, "Car", "0.00", "0"), "{backend}: {text}");
            let n = |j: usize| f[j].parse::<f64>().unwrap();
            let cols: Vec<usize> = (0..64 * 48).filter(|&i| instance.data[i] == 2).map(|i| i % 64).collect();
            let rows: Vec<usize> = (0..64 * 48).filter(|&i| instance.data[i] == 2).map(|i| i / 64).collect();
            let bounds = [cols.iter().min(), rows.iter().min(), cols.iter().max(), rows.iter().max()];
            let bounds = bounds.map(|b| *b.unwrap() as f64);
            assert_eq!([n(4), n(5), n(6) - 1.0, n(7) - 1.0], bounds, "{backend}: 2D box {text}");
            assert_eq!([n(8), n(9), n(10)], [1.0, 1.0, 1.0], "{backend}: dimensions");
            assert!((n(11) + y).abs() < 0.006 && (n(12) - 0.5).abs() < 0.006 && (n(13) - 5.0).abs() < 0.006, "{text}");
            assert!((n(14) + std::f64::consts::FRAC_PI_2).abs() < 0.006, "{backend}: rotation_y {text}");
        }
    }
}

/// Objects given by keyframes and by a TUM file move as the rig's trajectory does: at the
/// frame times between two poses they are interpolated, and a still object's points do not
/// move.
#[test]
fn timed_poses_place_the_object_at_each_frame() {
    let dir = tempfile::tempdir().expect("temp dir");
    let keyframes = SCENE.replace(
        "translation = [5, -3, 0.5]\nvelocity = [0, 10, 0]",
        "[[object.keyframe]]\nt = 0.0\ntranslation = [5, -3, 0.5]\n\n[[object.keyframe]]\nt = 1.0\ntranslation = [5, 7, 0.5]",
    );
    std::fs::write(dir.path().join("car.txt"), "0 5 -3 0.5 0 0 0 1\n1 5 7 0.5 0 0 0 1\n").unwrap();
    let tum = SCENE.replace("translation = [5, -3, 0.5]\nvelocity = [0, 10, 0]", "file = \"car.txt\"");
    for text in [keyframes, tum] {
        let scene = write(dir.path(), &text);
        let out = dir.path().join("out");
        let _ = std::fs::remove_dir_all(&out);
        let run = render(&scene, &out, "cpu");
        assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
        for frame in 0..3u32 {
            let y = -3.0 + frame as f64;
            let path = out.join(format!("objects/scan/{frame:06}.ply"));
            let points = rangesim::output::pointcloud::decode_ply(&path, &std::fs::read(&path).unwrap()).unwrap();
            let on_box: Vec<_> = points.iter().filter(|p| p.instance == 2).collect();
            assert!(on_box.len() >= 10, "frame {frame}");
            // The front face's far edge (y − 0.5, the box where it is at that beam's firing
            // time) is where the box's points begin (0.5° steps: 4 cm apart at 4.5 m).
            let first = on_box.iter().min_by(|a, b| a.y.total_cmp(&b.y)).expect("a point");
            let (low, edge) = (first.y as f64, y + 10.0 * first.time as f64 - 0.5);
            assert!((low - edge).abs() < 0.05, "frame {frame}: the box's points begin at y {low}, want {edge}");
            assert!(on_box.iter().all(|p| (p.velocity[1] - 10.0).abs() < 1e-4), "frame {frame}: 10 m/s");
        }
    }
}

#[test]
fn bad_objects_name_the_key() {
    let dir = tempfile::tempdir().expect("temp dir");
    let cases = [
        ("name = \"car\"\n", "", "object[0].name"),
        ("velocity = [0, 10, 0]", "velocity = [0, 10, 0]\nfile = \"car.txt\"", "object[0].velocity"),
        (
            "velocity = [0, 10, 0]",
            "[[object.keyframe]]\nt = 1.0\n[[object.keyframe]]\nt = 0.5",
            "object[0].keyframe[1].t",
        ),
        ("velocity = [0, 10, 0]", "speed = 3", "speed"),
        ("path = \"box.obj\"", "path = \"nothing.obj\"", "object[0].path"),
        ("class = \"car\"", "class = \"a car\"", "object[0].class"),
    ];
    std::fs::write(dir.path().join("car.txt"), "0 5 -3 0.5 0 0 0 1\n").unwrap();
    for (from, to, key) in cases {
        let scene = write(dir.path(), &SCENE.replacen(from, to, 1));
        let run = render(&scene, &dir.path().join("out"), "cpu");
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "{to:?} was accepted");
        assert!(err.contains("objects.toml") && err.contains(key), "{to:?}: {err}");
    }
    // Two objects of one name.
    let twice = SCENE.replace(
        "[[sensor]]\nname = \"scan\"",
        "[[object]]\nname = \"car\"\npath = \"box.obj\"\n\n[[sensor]]\nname = \"scan\"",
    );
    let run = render(&write(dir.path(), &twice), &dir.path().join("out"), "cpu");
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success() && err.contains("object[1].name") && err.contains("unique"), "{err}");
}

/// A turning object: a 2 × 1 m box spinning at 90°/s about its centre, 6 m ahead. Its box's
/// yaw in objects.json is π/2·t rad, and each lidar point on it moves at ω × (p − c)
/// (the rotation part of a point's velocity), by hand.
#[test]
fn a_turning_object_turns_its_box_and_its_points_velocities() {
    let dir = tempfile::tempdir().expect("temp dir");
    let text = SCENE.replace(
        "translation = [5, -3, 0.5]\nvelocity = [0, 10, 0]",
        "translation = [6, 0, 0.5]\nscale = [2, 1, 1]\nangular_velocity_deg = [0, 0, 90]",
    );
    let scene = write(dir.path(), &text);
    let out = dir.path().join("out");
    let run = render(&scene, &out, "cpu");
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    for frame in 0..3u32 {
        let t = frame as f64 / 10.0;
        let doc: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.join(format!("objects/objects/{frame:06}.json"))).unwrap(),
        )
        .unwrap();
        let yaw = doc["objects"][0]["box"]["yaw_rad"].as_f64().unwrap();
        assert!((yaw - std::f64::consts::FRAC_PI_2 * t).abs() < 1e-9, "frame {frame}: yaw {yaw}");
        let size: Vec<f64> =
            doc["objects"][0]["box"]["size"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        assert!((size[0] - 2.0).abs() < 1e-6 && (size[1] - 1.0).abs() < 1e-6, "{size:?}");
        let path = out.join(format!("objects/scan/{frame:06}.ply"));
        let points = rangesim::output::pointcloud::decode_ply(&path, &std::fs::read(&path).unwrap()).unwrap();
        let on_box: Vec<_> = points.iter().filter(|p| p.instance == 2).collect();
        assert!(on_box.len() >= 10, "frame {frame}: {} points", on_box.len());
        let w = std::f64::consts::FRAC_PI_2;
        for p in on_box {
            // The sensor is at (0, 0, 0.5), unturned: p − c = (x − 6, y, 0); ω × that = w·(−y, x − 6, 0).
            let want = [-w * p.y as f64, w * (p.x as f64 - 6.0), 0.0];
            let got = p.velocity.map(|v| v as f64);
            assert!((0..3).all(|k| (got[k] - want[k]).abs() < 1e-4), "frame {frame}: {got:?} vs {want:?}");
        }
    }
}

/// A node of a loaded glTF as an object: the room's `chair_1` (a child of the turned
/// `dining_set`) taken out of the room mesh and made an object of its own. Without a pose it
/// stands where the file has it (its 84 triangles where the room alone has them, the room
/// keeping every other triangle); with a velocity it moves from there; an unknown node and a
/// node of an OBJ file are refused, naming the file and the node.
#[test]
fn a_gltf_node_becomes_an_object_where_it_stands() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = |object: &str| {
        let text = format!(
            "[[mesh]]\npath = \"{room}\"\nup = \"y\"\n\n[[object]]\nname = \"chair\"\npath = \"{room}\"\nup = \"y\"\n\
             class = \"chair\"\n{object}\n",
            room = root.join("room.glb").display()
        );
        let path = dir.path().join("chair.toml");
        std::fs::write(&path, text).unwrap();
        rangesim::config::load(&path).and_then(|cfg| rangesim::render::load_scene(&cfg))
    };
    let alone = {
        let path = dir.path().join("room.toml");
        std::fs::write(&path, format!("[[mesh]]\npath = \"{}\"\nup = \"y\"\n", root.join("room.glb").display()))
            .unwrap();
        rangesim::render::load_scene(&rangesim::config::load(&path).unwrap()).unwrap()
    };
    let key = |t: &[glam::Vec3; 3]| {
        t.map(|v| [(v.x * 1e4).round() as i64, (v.y * 1e4).round() as i64, (v.z * 1e4).round() as i64])
    };
    let still = scene("node = \"chair_1\"").expect("the chair as an object");
    assert_eq!(still.triangles.len(), alone.triangles.len(), "the chair moves from the room into the object");
    let object: Vec<_> = still.objects[0].range.clone().map(|i| key(&still.triangles[i])).collect();
    assert_eq!(object.len(), 84, "chair_1 has 84 triangles");
    let room: std::collections::HashSet<_> = alone.triangles.iter().map(key).collect();
    assert!(object.iter().all(|t| room.contains(t)), "the chair stands where the file has it");
    assert_eq!(still.object.iter().filter(|&&o| o == 1).count(), 84, "its triangles are instance 2's");
    // Driving at 1 m/s along x: at t = 0.5 s every vertex is 0.5 m further along x.
    let mut moving = scene("node = \"chair_1\"\nvelocity = [1, 0, 0]").expect("a moving chair");
    let at0: Vec<_> = moving.objects[0].range.clone().map(|i| moving.triangles[i]).collect();
    moving.place_at(0.5);
    let at1: Vec<_> = moving.objects[0].range.clone().map(|i| moving.triangles[i]).collect();
    for (a, b) in at0.iter().zip(&at1) {
        for k in 0..3 {
            assert!((b[k] - a[k] - glam::Vec3::new(0.5, 0.0, 0.0)).length() < 1e-5, "{a:?} → {b:?}");
        }
    }
    let e = scene("node = \"throne\"").unwrap_err().to_string();
    assert!(e.contains("room.glb") && e.contains("throne") && e.contains("chair_1"), "{e}");
    let text = format!(
        "[[mesh]]\npath = \"{room}\"\nup = \"y\"\n\n[[object]]\nname = \"car\"\npath = \"{car}\"\nnode = \"body\"\n",
        room = root.join("room.glb").display(),
        car = root.join("vehicle.obj").display()
    );
    let path = dir.path().join("obj.toml");
    std::fs::write(&path, text).unwrap();
    let e = rangesim::config::load(&path).and_then(|c| rangesim::render::load_scene(&c)).unwrap_err().to_string();
    assert!(e.contains("vehicle.obj") && e.contains("not a glTF"), "{e}");
}
