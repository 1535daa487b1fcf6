//! Occupancy grids as a virtual sensor: a wall seen by a planar lidar from many poses converges
//! to its true cells, a sonar ring in a square room finds the walls by Murphy's model and shows
//! the specular misses as wrongly-free wall cells in the corners, the passes' WGSL and twins
//! agree bit for bit, and bad input is refused clearly.

mod common;

use std::path::{Path, PathBuf};

use rangesim::cast::Backend;
use rangesim::engine::{Engine, TwinCheck};
use rangesim::render::{self, RenderOptions};
use rangesim::rig::Rig;
use serde_json::Value;

/// A box `lo`..`hi` (z up) as 12 triangles of an OBJ, vertices offset by `base`.
fn obj_box(lo: [f64; 3], hi: [f64; 3], base: usize) -> String {
    let mut s = String::new();
    for k in 0..8 {
        let p = [0, 1, 2].map(|a| if k >> a & 1 == 0 { lo[a] } else { hi[a] });
        s += &format!("v {} {} {}\n", p[0], p[1], p[2]);
    }
    for f in [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]] {
        let v = f.map(|i| i + 1 + base);
        s += &format!("f {} {} {}\nf {} {} {}\n", v[0], v[1], v[2], v[0], v[2], v[3]);
    }
    s
}

/// A 4 m × 4 m room (interior x, y 0..4) of 10 cm walls 2 m high, as an OBJ.
fn square_room() -> String {
    let walls = [
        ([-0.1, -0.1, 0.0], [4.1, 0.0, 2.0]),
        ([-0.1, 4.0, 0.0], [4.1, 4.1, 2.0]),
        ([-0.1, 0.0, 0.0], [0.0, 4.0, 2.0]),
        ([4.0, 0.0, 0.0], [4.1, 4.0, 2.0]),
    ];
    walls.iter().enumerate().map(|(k, (lo, hi))| obj_box(*lo, *hi, 8 * k)).collect()
}

/// Writes `scene.toml` (with `text` after a mesh of `obj`) into `dir`.
fn scene(dir: &Path, obj: &str, text: &str) -> PathBuf {
    std::fs::write(dir.join("world.obj"), obj).unwrap();
    let path = dir.join("scene.toml");
    std::fs::write(&path, format!("name = \"grid\"\n\n[[mesh]]\npath = \"world.obj\"\nup = \"z\"\n\n{text}")).unwrap();
    path
}

/// Renders `path` natively; returns the run folder.
fn render_cpu(path: &Path, out: &Path) -> PathBuf {
    let cfg = rangesim::config::load(path).unwrap_or_else(|e| panic!("{e}"));
    render::render(&cfg, &RenderOptions { quiet: true, ..RenderOptions::new(out, Backend::Cpu) })
        .unwrap_or_else(|e| panic!("{e}"));
    out.join("grid")
}

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap()
}

/// A 1.98 m wall 1 cm thick (x 0.01..1.99, y 2.01..2.02, z 0..1: inside the cell row y 2.00..2.05 of a
/// 5 cm grid on the origin (−0.5, 0)), seen by a SICK LMS200 (180°, 0.5° steps, 0.3 m up,
/// facing +y) from 8 poses along x 0.3..1.7 at y 0.6: every wall cell lies within 1.45 m of
/// some pose and is hit by beams 0.5° apart (1.3 cm at 1.5 m), so the true row of 40 cells
/// (x 0..2) is found within one cell (recall ≥ 0.95), and no occupied cell lies farther than
/// one cell from it (precision within one cell = 1).
#[test]
fn a_wall_seen_from_many_poses_converges_to_its_cells() {
    let dir = tempfile::tempdir().unwrap();
    let mut keyframes = String::new();
    for k in 0..8 {
        keyframes += &format!(
            "[[trajectory.keyframe]]\nt = {:.1}\ntranslation = [{:.2}, 0.6, 0.0]\nrotation_deg = [0.0, 0.0, 90.0]\n\n",
            k as f64 * 0.1,
            0.3 + 0.2 * k as f64
        );
    }
    let text = format!(
        "[[sensor]]\nname = \"laser\"\nkind = \"lidar\"\npreset = \"sick_lms200\"\ntranslation = [0.0, 0.0, 0.3]\n\n\
         [[sensor]]\nname = \"map\"\nkind = \"occupancy_grid\"\nsource = \"laser\"\nsize_m = [3.0, 3.0]\n\
         origin = [-0.5, 0.0]\nclear_range_m = 0.0\n\n[trajectory]\nrate_hz = 10.0\n\n{keyframes}"
    );
    let path = scene(dir.path(), &obj_box([0.01, 2.01, 0.0], [1.99, 2.02, 1.0], 0), &text);
    let run = render_cpu(&path, &dir.path().join("out"));
    let s = json(&run.join("map/000007_score.json"));
    assert_eq!(s["true_occupied"], 40, "{s:#}");
    assert_eq!(s["model"], "log_odds");
    let recall = s["recall_within_1"].as_f64().unwrap();
    assert!(recall >= 0.95, "recall within one cell {recall}: {s:#}");
    assert_eq!(s["precision_within_1"].as_f64().unwrap(), 1.0, "an occupied cell off the wall: {s:#}");
    // The map_server image: row r is the grid's row 59 − r; the wall's row is j = 40.
    let (w, h, px) = common::read_pgm(&run.join("map/000007_grid.pgm"));
    assert_eq!((w, h), (60, 60));
    let row = &px[(h - 1 - 40) * w..(h - 40) * w];
    let occupied = (10..50).filter(|&i| row[i] == 0).count();
    assert!(occupied >= 36, "{occupied} of the wall's 40 cells occupied: {row:?}");
    assert!(px.iter().all(|&v| v == 0 || v == 254 || v == 205));
    // The cells between the lidar and the wall are free.
    assert_eq!(px[(h - 1 - 25) * w + 30], 254);
    let yaml = std::fs::read_to_string(run.join("map/000007_grid.yaml")).unwrap();
    assert!(yaml.contains("image: 000007_grid.pgm") && yaml.contains("origin: [-0.5, 0, 0.0]"), "{yaml}");
    // The run's score.csv holds a header and every frame's row.
    let csv = std::fs::read_to_string(run.join("map/score.csv")).unwrap();
    assert_eq!(csv.lines().count(), 9, "{csv}");
}

/// The same wall seen by a time-of-flight camera (the Kinect v2 preset: 512 × 424, 70.6° wide,
/// taken every 4 px: 0.55° apart, 1.4 cm at the wall) from (1, 0.6), 0.3 m up, facing +y: the
/// wall's half-width it sees at 1.41 m is 1.41 · tan 35.3° = 1.0 m, so nearly all of it; its
/// pixels map the wall within one cell (recall ≥ 0.9) and nothing off it; the floor, below the
/// band, fills no cell.
#[test]
fn a_depth_camera_maps_the_wall_through_its_pixels() {
    let dir = tempfile::tempdir().unwrap();
    let text = "[[sensor]]\nname = \"kinect\"\nkind = \"tof\"\ntranslation = [0.0, 0.0, 0.3]\n\n\
                [[sensor]]\nname = \"map\"\nkind = \"occupancy_grid\"\nsource = \"kinect\"\nsize_m = [3.0, 3.0]\n\
                origin = [-0.5, 0.0]\nclear_range_m = 0.0\n\n[trajectory]\nrate_hz = 10.0\n\n\
                [[trajectory.keyframe]]\nt = 0.0\ntranslation = [1.0, 0.6, 0.0]\nrotation_deg = [0.0, 0.0, 90.0]\n\n\
                [[trajectory.keyframe]]\nt = 0.1\ntranslation = [1.0, 0.6, 0.0]\nrotation_deg = [0.0, 0.0, 90.0]\n";
    let mut obj = obj_box([0.01, 2.01, 0.0], [1.99, 2.02, 1.0], 0);
    obj += &obj_box([-0.5, -0.5, -0.02], [2.5, 2.5, 0.0], 8);
    let path = scene(dir.path(), &obj, text);
    let run = render_cpu(&path, &dir.path().join("out"));
    let s = json(&run.join("map/000001_score.json"));
    assert_eq!(s["true_occupied"], 40, "the floor lies below the band: {s:#}");
    let recall = s["recall_within_1"].as_f64().unwrap();
    assert!(recall >= 0.9, "recall within one cell {recall}: {s:#}");
    assert_eq!(s["precision_within_1"].as_f64().unwrap(), 1.0, "an occupied cell off the wall: {s:#}");
}

/// A 24-sonar ring (Polaroid 6500) at the middle of a 4 m × 4 m room of 10 cm walls, 0.5 m
/// up, mapped by Murphy's model over 5 frames: the walls' middles, which transducers face
/// square on, come out occupied (P > 0.5); the transducers aimed into the corners meet the walls
/// at 45°, where the pulse reflects away (the sonar issue's specular miss), so the wall cells
/// near the corners, crossed by those cones' empty region II, come out wrongly free (observed
/// and P < 0.5 though occupied), as the lectures warn.
#[test]
fn a_sonar_ring_in_a_square_room_finds_the_walls_and_misses_the_corners() {
    let dir = tempfile::tempdir().unwrap();
    let obj = square_room();
    let text = "[[sensor]]\nname = \"ring\"\nkind = \"sonar\"\npreset = \"polaroid6500\"\n\
                translation = [0.0, 0.0, 0.5]\nring = { count = 24, radius_m = 0.2 }\n\n\
                [[sensor]]\nname = \"map\"\nkind = \"occupancy_grid\"\nsource = \"ring\"\nsize_m = [4.4, 4.4]\n\
                origin = [-0.2, -0.2]\n\n[trajectory]\nrate_hz = 10.0\n\n\
                [[trajectory.keyframe]]\nt = 0.0\ntranslation = [2.0, 2.0, 0.0]\n\n\
                [[trajectory.keyframe]]\nt = 0.4\ntranslation = [2.0, 2.0, 0.0]\nrotation_deg = [0.0, 0.0, 7.5]\n";
    let path = scene(dir.path(), &obj, text);
    let run = render_cpu(&path, &dir.path().join("out"));
    let s = json(&run.join("map/000004_score.json"));
    assert_eq!(s["model"], "murphy", "every source has cones: {s:#}");
    let (w, h, px) = common::read_pgm(&run.join("map/000004_grid.pgm"));
    assert_eq!((w, h), (88, 88));
    // Cell (i, j) of world (x, y): i = ⌊(x + 0.2)/0.05⌋; the image row is h − 1 − j.
    let at = |x: f64, y: f64| px[(h - 1 - ((y + 0.2) / 0.05) as usize) * w + ((x + 0.2) / 0.05) as usize];
    for (x, y) in [(3.95, 2.0), (2.0, 3.95), (0.02, 2.0), (2.0, 0.02)] {
        assert_eq!(at(x, y), 0, "the wall's middle at ({x}, {y}) is occupied");
    }
    // The wall cells within 0.6 m of a corner: some seen wrongly free (254).
    let mut wrongly_free = 0;
    for (cx, cy) in [(0.0, 0.0), (4.0, 0.0), (0.0, 4.0), (4.0, 4.0)] {
        for k in 1..12 {
            let d = 0.05 * k as f64;
            let along_x = (cx + if cx == 0.0 { d } else { -d }, cy + if cy == 0.0 { 0.02 } else { -0.02 });
            let along_y = (cx + if cx == 0.0 { 0.02 } else { -0.02 }, cy + if cy == 0.0 { d } else { -d });
            wrongly_free += (at(along_x.0, along_x.1) == 254) as u32 + (at(along_y.0, along_y.1) == 254) as u32;
        }
    }
    eprintln!("wrongly free {wrongly_free}: {s:#}");
    assert!(wrongly_free >= 8, "{wrongly_free} wall cells near the corners seen free");
    let accuracy = s["accuracy"].as_f64().unwrap();
    assert!(accuracy > 0.7, "{s:#}");
}

/// Two sources in one grid: the sonar ring (cones) and a SICK LMS200 (rays) in the square room
/// under log-odds; the cones mark their regions, the rays their cells, and the map holds the
/// walls seen by either: the lidar's plane (0.3 m) and the ring's cones (0.5 m) both lie in the
/// default band. The lidar, facing +x, sees the east wall's middle; the ring all four walls.
#[test]
fn one_grid_fuses_a_sonar_ring_and_a_lidar() {
    let dir = tempfile::tempdir().unwrap();
    let obj = square_room();
    let text = "[[sensor]]\nname = \"ring\"\nkind = \"sonar\"\npreset = \"polaroid6500\"\n\
                translation = [0.0, 0.0, 0.5]\nring = { count = 24, radius_m = 0.2 }\n\n\
                [[sensor]]\nname = \"laser\"\nkind = \"lidar\"\npreset = \"sick_lms200\"\ntranslation = [0.0, 0.0, 0.3]\n\n\
                [[sensor]]\nname = \"map\"\nkind = \"occupancy_grid\"\nsource = [\"ring\", \"laser\"]\n\
                size_m = [4.4, 4.4]\norigin = [-0.2, -0.2]\n\n[trajectory]\nrate_hz = 10.0\n\n\
                [[trajectory.keyframe]]\nt = 0.0\ntranslation = [2.0, 2.0, 0.0]\n\n\
                [[trajectory.keyframe]]\nt = 0.4\ntranslation = [2.0, 2.0, 0.0]\n";
    let run = render_cpu(&scene(dir.path(), &obj, text), &dir.path().join("out"));
    let s = json(&run.join("map/000004_score.json"));
    assert_eq!(s["model"], "log_odds", "a source with rays: {s:#}");
    let (w, h, px) = common::read_pgm(&run.join("map/000004_grid.pgm"));
    let at = |x: f64, y: f64| px[(h - 1 - ((y + 0.2) / 0.05) as usize) * w + ((x + 0.2) / 0.05) as usize];
    assert_eq!(at(4.02, 2.0), 0, "the east wall's middle, seen by both");
    assert_eq!(at(0.02, 2.0), 0, "the west wall's middle, behind the lidar: the ring's");
    assert_eq!(at(3.0, 2.0), 254, "free before the east wall");
    assert!(s["precision_within_1"].as_f64().unwrap() > 0.5, "{s:#}");
}

/// A grid fuses every frame since the run's start, so a shard that starts mid-run replays the
/// frames before it, its sources' included, writing nothing: two shards write the same files as
/// one process (the sonar's three-reading average and the odometry's state replayed with them).
#[test]
fn shards_of_a_grid_equal_one_process() {
    let dir = tempfile::tempdir().unwrap();
    let text = "[[sensor]]\nname = \"ring\"\nkind = \"sonar\"\npreset = \"polaroid6500\"\naverage3 = true\n\
                translation = [0.0, 0.0, 0.5]\nring = { count = 8, radius_m = 0.2 }\n\n\
                [[sensor]]\nname = \"odom\"\nkind = \"odometry\"\n\n\
                [[sensor]]\nname = \"map\"\nkind = \"occupancy_grid\"\nsource = \"ring\"\nposes = \"odometry:odom\"\n\
                size_m = [4.4, 4.4]\norigin = [-0.2, -0.2]\n\n[trajectory]\nrate_hz = 10.0\n\n\
                [[trajectory.keyframe]]\nt = 0.0\ntranslation = [1.5, 2.0, 0.0]\n\n\
                [[trajectory.keyframe]]\nt = 0.5\ntranslation = [2.5, 2.0, 0.0]\n";
    let path = scene(dir.path(), &obj_box([3.5, 0.5, 0.0], [3.6, 3.5, 1.0], 0), text);
    let cfg = rangesim::config::load(&path).unwrap();
    let one = dir.path().join("one");
    render::render(&cfg, &RenderOptions { quiet: true, ..RenderOptions::new(&one, Backend::Cpu) }).unwrap();
    let two = dir.path().join("two");
    for k in [1, 0] {
        let shard = Some(rangesim::shard::Shard { index: k, count: 2 });
        render::render(&cfg, &RenderOptions { quiet: true, shard, ..RenderOptions::new(&two, Backend::Cpu) }).unwrap();
    }
    for i in 0..6 {
        for file in ["grid.pgm", "probability.exr", "score.json"] {
            let name = format!("grid/map/{i:06}_{file}");
            let (a, b) = (std::fs::read(one.join(&name)).unwrap(), std::fs::read(two.join(&name)).unwrap());
            assert!(a == b, "{name} differs between one process and two shards");
        }
    }
}

/// The grid's passes on the device and their twins on the same inputs agree bit for bit (the
/// integer geometry and fixed-point log-odds leave no rounding to differ): the shipped
/// room_mapping rig, its three grids (Murphy's, log-odds on the truth and on the odometry),
/// three frames on the checked engine.
#[test]
fn grid_twins_match_wgsl_bit_for_bit() {
    let cfg = rangesim::config::load(Path::new("scenes/room_mapping.toml")).unwrap();
    let scene = render::load_scene(&cfg).unwrap();
    let check: &'static TwinCheck = Box::leak(Box::default());
    let engine = Engine::Checked(common::gpu(), check);
    let mut rig = Rig::new(engine, &cfg, scene, Backend::Gpu).unwrap();
    for i in 0..3 {
        rig.capture(&cfg, i, 1, false).unwrap();
    }
    for label in
        ["rangesim.occupancy_grid.mark_rays", "rangesim.occupancy_grid.cone_cells", "rangesim.occupancy_grid.apply"]
    {
        let diffs = check.of(label);
        assert!(!diffs.is_empty(), "{label} never ran");
        for d in diffs {
            assert_eq!(
                d.differing, 0,
                "{label} binding {}: {} of {} words differ: {:?}",
                d.binding, d.differing, d.words, d.samples
            );
        }
    }
}

/// Bad input: each names the file, the key and what is allowed.
#[test]
fn bad_grids_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let lidar = "[[sensor]]\nname = \"laser\"\nkind = \"lidar\"\npreset = \"sick_lms200\"\n\n";
    let odom = "[[sensor]]\nname = \"odom\"\nkind = \"odometry\"\n\n";
    let cases = [
        ("[[sensor]]\nname = \"map\"\nkind = \"occupancy_grid\"\nsource = \"laser\"\n\n".to_string() + lidar,
         "sensor[0].source", "\"laser\" is not a sensor listed before this one"),
        (format!("{odom}[[sensor]]\nname = \"map\"\nkind = \"occupancy_grid\"\nsource = \"odom\"\n"),
         "sensor[1].source", "\"odom\" is a odometry; expected a range sensor with rays"),
        (format!("{lidar}[[sensor]]\nname = \"map\"\nkind = \"occupancy_grid\"\nsource = \"laser\"\nmodel = \"murphy\"\n"),
         "sensor[1].source", "expected a range sensor with cones"),
        (format!("{lidar}[[sensor]]\nname = \"map\"\nkind = \"occupancy_grid\"\nsource = \"laser\"\nz_min_m = 1.0\nz_max_m = 0.5\n"),
         "sensor[1].z_max_m", "must be above z_min_m"),
        (format!("{lidar}[[sensor]]\nname = \"map\"\nkind = \"occupancy_grid\"\nsource = \"laser\"\nsize_m = [1000.0, 1000.0]\norigin = [0.0, 0.0]\nresolution_m = 0.01\n"),
         "sensor[1].size_m", "at most 67108864"),
        (format!("{lidar}[[sensor]]\nname = \"map\"\nkind = \"occupancy_grid\"\nsource = \"laser\"\nposes = \"odometry:odom\"\n"),
         "sensor[1].poses", "\"odom\" is not a sensor listed before this one"),
        (format!("{lidar}[[sensor]]\nname = \"map\"\nkind = \"occupancy_grid\"\n"),
         "sensor[1].source", "missing"),
    ];
    for (text, key, want) in cases {
        let path = scene(dir.path(), &obj_box([0.0; 3], [1.0; 3], 0), &text);
        let e = rangesim::config::load(&path).map(|_| ()).unwrap_err().to_string();
        assert!(e.contains("scene.toml") && e.contains(key) && e.contains(want), "{text}\ngave: {e}");
    }
}
