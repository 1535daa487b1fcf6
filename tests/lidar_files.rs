//! Lidar input and output files.
//!
//! Bad input: every malformed lidar key or pattern file in a scene gets an error from
//! `rangesim::config::load` naming the scene file (or the pattern CSV), the key and, where
//! there is one, what is allowed.
//!
//! Files: a SICK LMS 200 and a VLP-16 at the centre of a closed 10 m cube, rendered by the
//! `rangesim` binary on the Vulkan backend (lavapipe here) with both cast backends. The point
//! clouds (PLY, PCD, KITTI) agree bit for bit, the PCD header is what PCL reads, the distances
//! match the cube analytically, firing times follow the scan, the range images have the
//! rings × columns shape and hold the point distances, rings are ranked by elevation, and the
//! manifest describes each lidar. Both paths (WGSL passes, native twins) write the same points.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

use rangesim::output::pointcloud::read::{decode_kitti, decode_labels, decode_pcd, decode_ply};
use rangesim::product::Point;
use serde_json::Value;

// ---------------------------------------------------------------------------------------------
// Bad input: fixture
// ---------------------------------------------------------------------------------------------

/// A 2 × 2 m square in the OBJ's y = 0 plane: 2 triangles.
const PLANE_OBJ: &str = "v -1 0 -1\nv 1 0 -1\nv 1 0 1\nv -1 0 1\nf 1 2 3\nf 1 3 4\n";

/// The preset names the error for an unknown preset must list.
const PRESETS: [&str; 5] = ["sick_lms200", "sick_lms200_mm", "hokuyo_utm30lx", "vlp16", "hdl64e"];

/// A temporary directory holding `plane.obj` and whatever scene and pattern files a test writes.
struct Fixture {
    dir: tempfile::TempDir,
}

impl Fixture {
    fn new() -> Fixture {
        let dir = tempfile::tempdir().expect("temporary directory");
        std::fs::write(dir.path().join("plane.obj"), PLANE_OBJ).unwrap();
        Fixture { dir }
    }

    /// Writes `text` to `name` in the fixture directory; returns its path.
    fn file(&self, name: &str, text: &str) -> PathBuf {
        let p = self.dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    /// Writes `scene.toml`: the plane and one lidar with the extra `keys`.
    fn scene(&self, keys: &str) -> PathBuf {
        self.file(
            "scene.toml",
            &format!("[[mesh]]\npath = \"plane.obj\"\n\n[[sensor]]\nname = \"lidar\"\nkind = \"lidar\"\n{keys}\n"),
        )
    }

    /// Loads the scene with `keys`, expects success.
    fn load_ok(&self, keys: &str) -> rangesim::config::RunConfig {
        let path = self.scene(keys);
        rangesim::config::load(&path).unwrap_or_else(|e| panic!("expected a valid scene with\n{keys}\ngot: {e}"))
    }

    /// Loads the scene with `keys`, expects an error, returns its Display.
    fn load_err(&self, keys: &str) -> String {
        let path = self.scene(keys);
        match rangesim::config::load(&path) {
            Ok(cfg) => panic!("expected an error for\n{keys}\ngot a valid config: {cfg:?}"),
            Err(e) => e.to_string(),
        }
    }
}

/// Asserts that `msg` contains every one of `parts`.
fn assert_mentions(msg: &str, parts: &[&str]) {
    for p in parts {
        assert!(msg.contains(p), "error does not mention {p:?}: {msg}");
    }
}

/// Asserts that `msg` names the scene file, the key `sensor[0].<key>` and every one of `parts`;
/// and that it is not a panic or debug dump.
fn assert_names(msg: &str, key: &str, parts: &[&str]) {
    assert!(msg.contains("scene.toml"), "error does not name the scene file: {msg}");
    let key = format!("sensor[0].{key}");
    assert!(msg.contains(&key), "error does not name the key {key:?}: {msg}");
    assert_mentions(msg, parts);
}

/// The sensor's validated lidar parameters and what they imply, as the manifest lists them
/// (`parameters` and `derived`), in one object.
fn describe(cfg: &rangesim::config::RunConfig) -> Value {
    assert_eq!(cfg.sensors.len(), 1);
    assert_eq!(cfg.sensors[0].config.kind(), "lidar");
    let mut p = cfg.sensors[0].config.keys();
    p.extend(cfg.sensors[0].config.derived().as_object().cloned().unwrap_or_default());
    Value::Object(p)
}

// ---------------------------------------------------------------------------------------------
// Bad input: the tests
// ---------------------------------------------------------------------------------------------

/// The fixture is valid as given, so every error below comes from the one bad key.
#[test]
fn base_scenes_load() {
    let f = Fixture::new();
    let p = describe(&f.load_ok(""));
    assert_eq!(p["rings"], 1);
    assert_eq!(p["columns"], 1800, "default rotating pattern at 0.2°: {p}");
    for preset in PRESETS {
        let p = describe(&f.load_ok(&format!("preset = {preset:?}")));
        assert_eq!(p["preset"], preset);
    }
    f.file("pattern.csv", "azimuth_deg,elevation_deg,time_s\n0,0,0\n10,0,0.001\n0,5,0.0005\n");
    let p = describe(&f.load_ok("pattern = \"pattern.csv\""));
    assert_eq!((p["beams"].as_u64(), p["rings"].as_u64(), p["columns"].as_u64()), (Some(3), Some(2), Some(2)), "{p}");
    let p =
        describe(&f.load_ok("ranging = \"phase\"\nmodulation_hz = 5e6\nmodulation2_hz = 4.5e6\nreturns = \"first\""));
    assert_eq!(p["ranging"], "phase");
    assert_eq!(p["modulation2_hz"], 4.5e6);
    let p = describe(&f.load_ok("elevations_deg = [-1, 0, 1]\nfiring_offsets_s = [0, 1e-6, 2e-6]\nstep_deg = 1"));
    assert_eq!((p["rings"].as_u64(), p["columns"].as_u64()), (Some(3), Some(360)), "{p}");
    describe(&f.load_ok("subrays = 32\nlayers = 3\ndivergence_mrad = 0\nmin_range_m = 0\nmax_range_m = 0.5"));
    describe(&f.load_ok("pattern = \"planar\"\nfov_deg = 360\nstep_deg = 1"));
}

#[test]
fn unknown_preset() {
    let msg = Fixture::new().load_err("preset = \"vlp32\"");
    assert_names(&msg, "preset", &["vlp32"]);
    assert_mentions(&msg, &PRESETS);
}

#[test]
fn pattern_csv_with_a_bad_row() {
    let f = Fixture::new();
    f.file("beams.csv", "azimuth_deg,elevation_deg,time_s\n0,0,0\n1,x,0.001\n2,0,0.002\n");
    let msg = f.load_err("pattern = \"beams.csv\"");
    assert_mentions(&msg, &["beams.csv", "line 3", "azimuth_deg, elevation_deg, time_s", "1,x,0.001"]);
    // A row with two fields is as bad.
    f.file("beams.csv", "0,0,0\n1,0,0.001\n\n2,0\n");
    let msg = f.load_err("pattern = \"beams.csv\"");
    assert_mentions(&msg, &["beams.csv", "line 4"]);
}

#[test]
fn pattern_csv_with_elevation_120() {
    let f = Fixture::new();
    f.file("beams.csv", "# az, el, t\n0,0,0\n0,120,0.001\n");
    let msg = f.load_err("pattern = \"beams.csv\"");
    assert_mentions(&msg, &["beams.csv", "line 3", "±90", "0,120,0.001"]);
}

#[test]
fn pattern_file_that_does_not_exist() {
    let msg = Fixture::new().load_err("pattern = \"missing.csv\"");
    assert_names(&msg, "pattern", &["missing.csv", "planar", "rotating", "CSV"]);
}

#[test]
fn negative_modulation_hz() {
    let msg = Fixture::new().load_err("ranging = \"phase\"\nmodulation_hz = -10e6");
    assert_names(&msg, "modulation_hz", &["-1e7", "allowed"]);
}

#[test]
fn modulation2_hz_zero() {
    let msg = Fixture::new().load_err("ranging = \"phase\"\nmodulation2_hz = 0");
    assert_names(&msg, "modulation2_hz", &["allowed"]);
}

#[test]
fn subrays_out_of_range() {
    let f = Fixture::new();
    for n in [0, 33] {
        let msg = f.load_err(&format!("subrays = {n}"));
        assert_names(&msg, "subrays", &[&n.to_string(), "allowed 1 to 32"]);
    }
}

#[test]
fn layers_zero() {
    let msg = Fixture::new().load_err("layers = 0");
    assert_names(&msg, "layers", &["allowed 1 to 3"]);
}

#[test]
fn negative_divergence() {
    let msg = Fixture::new().load_err("divergence_mrad = -1");
    assert_names(&msg, "divergence_mrad", &["-1", "allowed 0 to 100"]);
}

#[test]
fn max_range_not_above_min_range() {
    let f = Fixture::new();
    let msg = f.load_err("min_range_m = 10\nmax_range_m = 5");
    assert_names(&msg, "max_range_m", &["min_range_m", "10"]);
    let msg = f.load_err("min_range_m = 5\nmax_range_m = 5");
    assert_names(&msg, "max_range_m", &["min_range_m"]);
    // Against a preset's minimum (VLP-16: 0.4 m).
    let msg = f.load_err("preset = \"vlp16\"\nmax_range_m = 0.3");
    assert_names(&msg, "max_range_m", &["min_range_m", "0.4"]);
}

#[test]
fn empty_elevations() {
    let msg = Fixture::new().load_err("elevations_deg = []");
    assert_names(&msg, "elevations_deg", &["1 to 256", "-90 to 90"]);
}

#[test]
fn firing_offsets_of_the_wrong_length() {
    let f = Fixture::new();
    let msg = f.load_err("elevations_deg = [-1, 0, 1]\nfiring_offsets_s = [0, 1e-6]");
    assert_names(&msg, "firing_offsets_s", &["(3)"]);
    // Against a preset's 16 lasers.
    let msg = f.load_err("preset = \"vlp16\"\nfiring_offsets_s = [0, 1e-6, 2e-6]");
    assert_names(&msg, "firing_offsets_s", &["(16)"]);
}

#[test]
fn phase_ranging_with_dual_returns() {
    let msg = Fixture::new().load_err("ranging = \"phase\"\nreturns = \"dual\"");
    assert_names(&msg, "returns", &["dual", "pulsed", "phase-shift"]);
}

#[test]
fn unknown_ranging() {
    let msg = Fixture::new().load_err("ranging = \"fmcw\"");
    assert_names(&msg, "ranging", &["fmcw", "pulsed", "phase"]);
}

#[test]
fn misspelt_key() {
    let msg = Fixture::new().load_err("rnage_noise_m = 0.01");
    assert!(msg.contains("scene.toml"), "error does not name the scene file: {msg}");
    assert_mentions(&msg, &["sensor[0]", "rnage_noise_m", "range_noise_m"]);
}

#[test]
fn step_deg_zero() {
    let f = Fixture::new();
    for keys in ["step_deg = 0", "pattern = \"planar\"\nstep_deg = 0", "preset = \"vlp16\"\nstep_deg = 0"] {
        let msg = f.load_err(keys);
        assert_names(&msg, "step_deg", &["> 0"]);
    }
}

#[test]
fn fov_deg_400() {
    let f = Fixture::new();
    for keys in ["pattern = \"planar\"\nfov_deg = 400", "preset = \"sick_lms200\"\nfov_deg = 400"] {
        let msg = f.load_err(keys);
        assert_names(&msg, "fov_deg", &["400", "≤ 360"]);
    }
}

/// Keys of another kind of pattern are errors, not silently ignored.
#[test]
fn keys_of_another_pattern() {
    let f = Fixture::new();
    assert_names(&f.load_err("preset = \"vlp16\"\nfov_deg = 90"), "fov_deg", &["does not apply", "rotating"]);
    assert_names(&f.load_err("preset = \"sick_lms200\"\nelevations_deg = [0, 1]"), "elevations_deg", &["planar"]);
}

/// The beam count is checked before the pattern is built, and names the key that makes it.
#[test]
fn too_many_beams() {
    let f = Fixture::new();
    let msg = f.load_err("preset = \"hdl64e\"\nstep_deg = 0.001");
    assert_names(&msg, "step_deg", &["beams", "16 777 216"]);
}

/// The scene hash keys resumed runs (frames are skipped when it matches), so it must change
/// when a file the scene reads changes: the pattern CSV as much as a mesh.
#[test]
fn scene_hash_covers_the_pattern_csv() {
    let f = Fixture::new();
    f.file("beams.csv", "0,0,0\n10,0,0.001\n");
    let before = f.load_ok("pattern = \"beams.csv\"").scene_hash;
    f.file("beams.csv", "0,0,0\n20,0,0.001\n");
    let after = f.load_ok("pattern = \"beams.csv\"").scene_hash;
    assert_ne!(before, after, "the scene hash does not change when the pattern CSV does (stale frames get reused)");
}

// ---------------------------------------------------------------------------------------------
// Files: the room
//
// `room.obj` is a closed cube of side 10 m centred on the origin, already z-up (`up = "z"`).
// Both lidars are mounted at the origin with no rotation, the rig does not move. A beam at
// azimuth a and elevation e from the centre leaves through the wall at distance
// 5 / max(|cos a| cos e, |sin a| cos e, |sin e|); for the planar SICK (e = 0) that is
// 5 / max(|cos a|, |sin a|): 5 m straight ahead and to the sides, 5√2 m at the corners.
// ---------------------------------------------------------------------------------------------

const ROOM_OBJ: &str = "\
v -5 -5 -5\nv 5 -5 -5\nv 5 5 -5\nv -5 5 -5\nv -5 -5 5\nv 5 -5 5\nv 5 5 5\nv -5 5 5\n\
f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n";

const ROOM_SCENE: &str = r#"name = "room"

[[mesh]]
path = "room.obj"
up = "z"

[[sensor]]
name = "sick"
kind = "lidar"
preset = "sick_lms200"

[[sensor]]
name = "vlp"
kind = "lidar"
preset = "vlp16"

[run]
frames = 1
seed = 11
"#;

const HALF_SIDE_M: f64 = 5.0;

/// The per-frame files of a lidar (single return).
const LIDAR_FILES: [&str; 8] = [
    "000000.ply",
    "000000.pcd",
    "000000.bin",
    "000000.label",
    "000000_range.exr",
    "000000_range.png",
    "000000_intensity.exr",
    "000000_intensity.png",
];

/// Bytes of one PLY/PCD record: x y z intensity (f32) ring (u16) time (f32) return (u8)
/// label instance (u16) vx vy vz radial_velocity (f32).
const RECORD_BYTES: usize = 43;

/// The VLP-16's firing order (elevations, °) and spacing, as its datasheet gives them.
const VLP16_ORDER: [f64; 16] = [-15., 1., -13., 3., -11., 5., -9., 7., -7., 9., -5., 11., -3., 13., -1., 15.];
const VLP16_FIRING_S: f64 = 2.304e-6;
const VLP16_COLUMNS: usize = 1800;
const VLP16_COLUMN_S: f64 = 1.0 / (10.0 * VLP16_COLUMNS as f64);

const BACKENDS: [&str; 2] = ["gpu", "cpu"];

/// Renders the room with `backend`; returns the temporary directory and the run folder.
fn render_room(backend: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("room.obj"), ROOM_OBJ).unwrap();
    let scene = dir.path().join("room.toml");
    std::fs::write(&scene, ROOM_SCENE).unwrap();
    let out = dir.path().join("out");
    let run = Command::new(env!("CARGO_BIN_EXE_rangesim"))
        .arg("render")
        .arg(&scene)
        .args(["--out".as_ref(), out.as_os_str()])
        .args(["--backend", backend])
        .env("WGPU_BACKEND", "vulkan")
        .output()
        .expect("the rangesim binary runs");
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        run.status.success() && !stderr.contains("panicked"),
        "rangesim render --backend {backend} failed ({:?})\nstdout: {}\nstderr: {stderr}",
        run.status,
        String::from_utf8_lossy(&run.stdout)
    );
    (dir, out.join("room"))
}

/// One lidar's frame 0 as read back from its files.
struct LidarFrame {
    ply: Vec<Point>,
    pcd_bytes: Vec<u8>,
    range: rangesim::product::ImageF32,
    intensity: rangesim::product::ImageF32,
}

fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Reads frame 0 of `sensor`, checking on the way that every file exists and that the three
/// point-cloud formats hold the same points.
fn read_frame(root: &Path, sensor: &str, backend: &str) -> LidarFrame {
    let dir = root.join(sensor);
    for name in LIDAR_FILES {
        let f = dir.join(name);
        assert!(f.is_file(), "{backend}: missing {}", f.display());
        assert!(std::fs::metadata(&f).unwrap().len() > 0, "{backend}: empty {}", f.display());
    }
    let (ply_path, pcd_path, bin_path) = (dir.join("000000.ply"), dir.join("000000.pcd"), dir.join("000000.bin"));
    let ply = decode_ply(&ply_path, &read(&ply_path)).unwrap_or_else(|e| panic!("{backend}: {e}"));
    let pcd_bytes = read(&pcd_path);
    let pcd = decode_pcd(&pcd_path, &pcd_bytes).unwrap_or_else(|e| panic!("{backend}: {e}"));
    let bin_bytes = read(&bin_path);
    let kitti = decode_kitti(&bin_path, &bin_bytes).unwrap_or_else(|e| panic!("{backend}: {e}"));
    assert_eq!(pcd.len(), ply.len(), "{backend} {sensor}: PCD and PLY point counts");
    assert_eq!(kitti.len(), ply.len(), "{backend} {sensor}: KITTI and PLY point counts");
    assert_eq!(bin_bytes.len(), 16 * ply.len(), "{backend} {sensor}: KITTI is 16 bytes a point");
    let bits = |p: &Point| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits(), p.intensity.to_bits()];
    for (i, ((a, b), c)) in ply.iter().zip(&pcd).zip(&kitti).enumerate() {
        assert_eq!(bits(a), bits(b), "{backend} {sensor} point {i}: PLY {a:?} vs PCD {b:?}");
        assert_eq!(bits(a), bits(c), "{backend} {sensor} point {i}: PLY {a:?} vs KITTI {c:?}");
        assert_eq!(
            (a.ring, a.time.to_bits(), a.ret),
            (b.ring, b.time.to_bits(), b.ret),
            "{backend} {sensor} point {i}"
        );
        let truth = |p: &Point| (p.label, p.instance, p.velocity.map(f32::to_bits), p.radial_velocity.to_bits());
        assert_eq!(truth(a), truth(b), "{backend} {sensor} point {i}: PLY {a:?} vs PCD {b:?}");
    }
    // The SemanticKITTI labels beside the KITTI cloud: one u32 a point, class low, instance high.
    let label_path = dir.join("000000.label");
    let labels = decode_labels(&label_path, &read(&label_path)).unwrap_or_else(|e| panic!("{backend}: {e}"));
    let from_ply: Vec<(u16, u16)> = ply.iter().map(|p| (p.label, p.instance)).collect();
    assert_eq!(labels, from_ply, "{backend} {sensor}: the .label file holds the PLY's labels");
    let range = rangesim::output::exr::read(&dir.join("000000_range.exr")).unwrap_or_else(|e| panic!("{backend}: {e}"));
    let intensity =
        rangesim::output::exr::read(&dir.join("000000_intensity.exr")).unwrap_or_else(|e| panic!("{backend}: {e}"));
    LidarFrame { ply, pcd_bytes, range, intensity }
}

/// The header lines of a PCD file (up to and including `DATA`) and the header's length.
fn pcd_header(bytes: &[u8]) -> (Vec<String>, usize) {
    let mut lines = Vec::new();
    let mut start = 0;
    while let Some(n) = bytes[start..].iter().position(|&b| b == b'\n') {
        let line = String::from_utf8(bytes[start..start + n].to_vec()).expect("the PCD header is text");
        start += n + 1;
        let data = line.starts_with("DATA");
        lines.push(line);
        if data {
            return (lines, start);
        }
        assert!(lines.len() < 20, "no DATA line in the PCD header: {lines:?}");
    }
    panic!("no DATA line in the PCD header: {lines:?}");
}

fn dist(p: &Point) -> f64 {
    let (x, y, z) = (p.x as f64, p.y as f64, p.z as f64);
    (x * x + y * y + z * z).sqrt()
}

fn azimuth_deg(p: &Point) -> f64 {
    (p.y as f64).atan2(p.x as f64).to_degrees()
}

fn elevation_deg(p: &Point) -> f64 {
    (p.z as f64).atan2((p.x as f64).hypot(p.y as f64)).to_degrees()
}

/// `a − b` wrapped into (−180, 180].
fn angle_diff_deg(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(360.0);
    if d > 180.0 {
        d - 360.0
    } else {
        d
    }
}

/// Checks that pixel `index` of the range and intensity images holds point `p`.
fn assert_pixel_holds(frame: &LidarFrame, index: usize, p: &Point, what: &str) {
    let r = frame.range.data[index] as f64;
    assert!((r - dist(p)).abs() < 1e-4, "{what}: range image {r}, point distance {}", dist(p));
    let i = frame.intensity.data[index];
    assert_eq!(i.to_bits(), p.intensity.to_bits(), "{what}: intensity image {i}, point {}", p.intensity);
}

// ---------------------------------------------------------------------------------------------
// Files: the tests
// ---------------------------------------------------------------------------------------------

/// Both lidars write every file; PLY, PCD and KITTI hold the same points; the PCD header is
/// the one PCL writes and reads; the previews have the range image's shape.
#[test]
fn room_files_and_point_clouds() {
    for backend in BACKENDS {
        let (_dir, root) = render_room(backend);
        for (sensor, want_points, shape) in
            [("sick", 361, (361, 1)), ("vlp", 16 * VLP16_COLUMNS, (VLP16_COLUMNS as u32, 16))]
        {
            let f = read_frame(&root, sensor, backend);
            let n = f.ply.len();
            assert_eq!(n, want_points, "{backend} {sensor}: every beam hits the closed room");
            let (header, len) = pcd_header(&f.pcd_bytes);
            let fields: Vec<&str> = header.iter().map(String::as_str).filter(|l| !l.starts_with('#')).collect();
            let (w, p) = (format!("WIDTH {n}"), format!("POINTS {n}"));
            let want = [
                "VERSION 0.7",
                "FIELDS x y z intensity ring time return label instance vx vy vz radial_velocity",
                "SIZE 4 4 4 4 2 4 1 2 2 4 4 4 4",
                "TYPE F F F F U F U U U F F F F",
                "COUNT 1 1 1 1 1 1 1 1 1 1 1 1 1",
                w.as_str(),
                "HEIGHT 1",
                "VIEWPOINT 0 0 0 1 0 0 0",
                p.as_str(),
                "DATA binary",
            ];
            assert_eq!(fields, want, "{backend} {sensor}: PCD header");
            assert_eq!(f.pcd_bytes.len(), len + RECORD_BYTES * n, "{backend} {sensor}: PCD data size");

            let dir = root.join(sensor);
            // The preview repeats each ring to be less flat and adds a margin naming the rings
            // and a colour bar below, so it is wider and taller than the image.
            let (pw, ph) = image::image_dimensions(dir.join("000000_range.png")).unwrap();
            assert!(pw > shape.0 && ph > shape.1, "{backend} {sensor}: range preview {pw} × {ph}");
            let png = rangesim::output::png::read_u16(&dir.join("000000_intensity.png")).unwrap();
            assert_eq!((png.width, png.height), shape, "{backend} {sensor}: intensity PNG size");
            assert_eq!(png.data.iter().max(), Some(&65535), "{backend} {sensor}: the brightest return is white");
            assert!(png.data.iter().all(|&v| v > 0), "{backend} {sensor}: every beam returned, none is black");
            let files: BTreeSet<String> = std::fs::read_dir(&dir)
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect();
            let want: BTreeSet<String> = LIDAR_FILES.iter().map(|s| s.to_string()).collect();
            assert_eq!(files, want, "{backend} {sensor}: the files of frame 0, and nothing else");
        }
    }
}

/// SICK LMS 200 at the centre: 361 points from −90° to +90° in 0.5° steps, each at the
/// analytic wall distance within 5 cm, in the horizontal plane, fired 1/(720·75) s apart; the
/// range image is 1 × 361 and holds the point distances.
#[test]
fn sick_sees_the_room() {
    for backend in BACKENDS {
        let (_dir, root) = render_room(backend);
        let f = read_frame(&root, "sick", backend);
        assert_eq!(f.ply.len(), 361, "{backend}");
        assert_eq!((f.range.width, f.range.height, f.range.channels), (361, 1, 1), "{backend}: range image shape");
        assert_eq!((f.intensity.width, f.intensity.height), (361, 1), "{backend}: intensity image shape");
        let step_s = 0.5 / 360.0 / 75.0;
        let mut worst: f64 = 0.0;
        for (i, p) in f.ply.iter().enumerate() {
            let what = format!("{backend} point {i}");
            let az = -90.0 + 0.5 * i as f64;
            assert!(angle_diff_deg(azimuth_deg(p), az).abs() < 0.01, "{what}: azimuth {}, want {az}", azimuth_deg(p));
            assert!(p.z.abs() < 1e-4, "{what}: z = {} off the scan plane", p.z);
            let (s, c) = az.to_radians().sin_cos();
            let want = HALF_SIDE_M / c.abs().max(s.abs());
            let err = (dist(p) - want).abs();
            worst = worst.max(err);
            assert!(err < 0.05, "{what} at {az}°: distance {}, want {want}", dist(p));
            assert_eq!((p.ring, p.ret), (0, 0), "{what}");
            assert!(
                ((p.time as f64) - i as f64 * step_s).abs() < 1e-8,
                "{what}: time {}, want {}",
                p.time,
                i as f64 * step_s
            );
            if i > 0 {
                assert!(p.time > f.ply[i - 1].time, "{what}: time {} not after {}", p.time, f.ply[i - 1].time);
            }
            assert!(p.intensity > 0.0 && p.intensity.is_finite(), "{what}: intensity {}", p.intensity);
            assert_pixel_holds(&f, i, p, &what);
        }
        assert!(worst > 0.0, "{backend}: every distance exact to the bit; was the noise applied?");
        let last = f.ply[360].time as f64;
        assert!((last - 180.0 / 360.0 / 75.0).abs() < 1e-8, "{backend}: last point at {last} s, want 1/150 s");
        assert!(f.range.data.iter().all(|v| v.is_finite()), "{backend}: a range pixel without a return");
    }
}

/// VLP-16 at the centre: rings 0..=15 ranked by elevation (ring r at −15° + 2r), 1800 per
/// ring, each beam at its laser's elevation and where the head is at its firing time, every
/// point on a wall, and the 16 × 1800 range image (highest ring on top) holds the distances.
#[test]
fn vlp16_rings_and_range_image() {
    let mut ring_of_laser = [0u16; 16];
    for (l, e) in VLP16_ORDER.iter().enumerate() {
        ring_of_laser[l] = ((e + 15.0) / 2.0).round() as u16;
    }
    for backend in BACKENDS {
        let (_dir, root) = render_room(backend);
        let f = read_frame(&root, "vlp", backend);
        assert_eq!((f.range.width, f.range.height, f.range.channels), (VLP16_COLUMNS as u32, 16, 1), "{backend}");
        assert_eq!((f.intensity.width, f.intensity.height), (VLP16_COLUMNS as u32, 16), "{backend}");
        let rings: BTreeSet<u16> = f.ply.iter().map(|p| p.ring).collect();
        assert_eq!(rings, (0..=15).collect::<BTreeSet<u16>>(), "{backend}: rings");
        let mut per_ring = [0usize; 16];
        let mut seen = vec![false; 16 * VLP16_COLUMNS];
        for (i, p) in f.ply.iter().enumerate() {
            let what = format!("{backend} point {i} (ring {})", p.ring);
            let r = p.ring as usize;
            per_ring[r] += 1;
            let want_el = -15.0 + 2.0 * r as f64;
            assert!(
                (elevation_deg(p) - want_el).abs() < 0.01,
                "{what}: elevation {}, want {want_el}",
                elevation_deg(p)
            );
            // Which laser fired it, and so which column: t = column·Δc + laser·Δf.
            let laser = ring_of_laser.iter().position(|&x| x as usize == r).unwrap();
            let t = p.time as f64;
            let col_f = (t - laser as f64 * VLP16_FIRING_S) / VLP16_COLUMN_S;
            let col = col_f.round();
            assert!((col_f - col).abs() < 1e-3 && (0.0..VLP16_COLUMNS as f64).contains(&col), "{what}: time {t}");
            let col = col as usize;
            let want_az = 360.0 * 10.0 * t;
            assert!(
                angle_diff_deg(azimuth_deg(p), want_az).abs() < 0.01,
                "{what}: azimuth {}, want {want_az}",
                azimuth_deg(p)
            );
            let (az, el) = (want_az.to_radians(), want_el.to_radians());
            let want_d = HALF_SIDE_M / (az.cos().abs() * el.cos()).max(az.sin().abs() * el.cos()).max(el.sin().abs());
            assert!((dist(p) - want_d).abs() < 0.1, "{what}: distance {}, want {want_d}", dist(p));
            let index = (15 - r) * VLP16_COLUMNS + col;
            assert!(!seen[index], "{what}: two points in pixel ({}, {col})", 15 - r);
            seen[index] = true;
            assert_pixel_holds(&f, index, p, &what);
        }
        assert_eq!(per_ring, [VLP16_COLUMNS; 16], "{backend}: points per ring");
        let finite = f.range.data.iter().filter(|v| v.is_finite()).count();
        assert_eq!(finite, f.ply.len(), "{backend}: finite range pixels vs points");
        // Points come in firing order.
        assert!(f.ply.windows(2).all(|w| w[0].time < w[1].time), "{backend}: points not in firing order");
    }
}

/// The manifest lists each lidar with its kind and range-image shape.
#[test]
fn manifest_describes_the_lidars() {
    for backend in BACKENDS {
        let (_dir, root) = render_room(backend);
        let path = root.join("manifest.json");
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let m: Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("not JSON: {e}\n{text}"));
        let sensors = m["sensors"].as_array().expect("sensors is an array");
        assert_eq!(sensors.len(), 2, "{backend}: {text}");
        for (name, preset, rings, columns) in [("sick", "sick_lms200", 1, 361), ("vlp", "vlp16", 16, VLP16_COLUMNS)] {
            let s =
                sensors.iter().find(|s| s["name"] == name).unwrap_or_else(|| panic!("{backend}: no {name}: {text}"));
            assert_eq!(s["kind"], "lidar", "{backend} {name}");
            let (p, d) = (&s["parameters"], &s["derived"]);
            assert_eq!(p["preset"], preset, "{backend} {name}: {p}");
            assert_eq!(d["rings"].as_u64(), Some(rings), "{backend} {name}: derived.rings in {d}");
            assert_eq!(d["columns"].as_u64(), Some(columns as u64), "{backend} {name}: derived.columns in {d}");
            assert_eq!(p["ranging"], "pulsed", "{backend} {name}: parameters.ranging in {p}");
            assert_eq!(d["beams"].as_u64(), Some(rings * columns as u64), "{backend} {name}: derived.beams in {d}");
        }
        let sick = &sensors.iter().find(|s| s["name"] == "sick").unwrap()["derived"];
        let duration = sick["scan_duration_s"].as_f64().expect("scan_duration_s");
        assert!((duration - 1.0 / 150.0).abs() < 1e-8, "{backend}: SICK scan duration {duration}");
        let vlp = &sensors.iter().find(|s| s["name"] == "vlp").unwrap()["derived"];
        let want: Vec<f64> = (0..16).map(|r| -15.0 + 2.0 * r as f64).collect();
        let got: Vec<f64> =
            vlp["ring_elevations_deg"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        assert_eq!(got, want, "{backend}: VLP-16 ring elevations");
    }
}

/// The two paths write the same point clouds: the WGSL passes (`--backend gpu`) and the native
/// twins (`--backend cpu`) give every lidar the same points in the same order, with equal ring,
/// firing time and return index, positions within one 2 mm range quantum plus rounding (a range
/// a few ULP from a quantum's midpoint may round either way) and intensities within 1e-5
/// relative; at most 1 point in 200 off by a quantum.
#[test]
fn paths_write_the_same_point_clouds() {
    let runs: Vec<_> = BACKENDS.iter().map(|b| render_room(b)).collect();
    for sensor in ["sick", "vlp"] {
        let frames: Vec<LidarFrame> =
            runs.iter().zip(BACKENDS).map(|((_, root), b)| read_frame(root, sensor, b)).collect();
        let (g, c) = (&frames[0].ply, &frames[1].ply);
        assert_eq!(g.len(), c.len(), "{sensor}: point counts");
        let mut off = 0;
        for (i, (a, b)) in g.iter().zip(c).enumerate() {
            assert_eq!((a.ring, a.time.to_bits(), a.ret), (b.ring, b.time.to_bits(), b.ret), "{sensor} point {i}");
            let d = ((a.x - b.x).powi(2) + (a.y - b.y).powi(2) + (a.z - b.z).powi(2)).sqrt();
            assert!(d <= 2.1e-3, "{sensor} point {i}: {a:?} vs {b:?}");
            off += (d > 1e-4) as usize;
            let rel = (a.intensity - b.intensity).abs() / a.intensity.abs().max(b.intensity.abs());
            assert!(rel <= 1e-5, "{sensor} point {i}: intensity {} vs {}", a.intensity, b.intensity);
        }
        assert!(off <= g.len() / 200, "{sensor}: {off} of {} points a range quantum apart", g.len());
    }
}
