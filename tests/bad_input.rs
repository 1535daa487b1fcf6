//! Bad input: every malformed scene file, parameter, mesh file and rays file gets a clear error
//! naming what is wrong and where (file, key), a non-zero exit code from the binary, never a
//! panic, and never a half-written output. Fixtures are written into a temporary directory.
//!
//! Most cases go through the library (`rangesim::config::load`, `rangesim::render::render`) and
//! check the error's Display; the rest run the `rangesim` binary and check its exit code and
//! stderr.

use std::path::{Path, PathBuf};
use std::process::Command;

use rangesim::cast::Backend;
use rangesim::render::{self, RenderOptions};

// ---------------------------------------------------------------------------------------------
// Fixture helpers
// ---------------------------------------------------------------------------------------------

/// A 2 × 2 m square in the OBJ's y = 0 plane (a floor once rotated y-up → z-up): 2 triangles.
const PLANE_OBJ: &str = "v -1 0 -1\nv 1 0 -1\nv 1 0 1\nv -1 0 1\nf 1 2 3\nf 1 3 4\n";

/// The sensor table of the valid base scene.
const CAMERA: &str = "[[sensor]]\nname = \"cam\"\nkind = \"camera\"\nwidth = 8\nheight = 6\n";

/// The mesh table of the valid base scene.
const MESH: &str = "[[mesh]]\npath = \"plane.obj\"\n";

/// A temporary directory holding `plane.obj` and whatever scene files a test writes.
struct Fixture {
    dir: tempfile::TempDir,
}

impl Fixture {
    fn new() -> Fixture {
        let dir = tempfile::tempdir().expect("temporary directory");
        std::fs::write(dir.path().join("plane.obj"), PLANE_OBJ).unwrap();
        Fixture { dir }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    /// Writes `bytes` to `name` in the fixture directory; returns its path.
    fn file(&self, name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
        let p = self.path(name);
        std::fs::write(&p, bytes).unwrap();
        p
    }

    /// Writes `scene.toml` with `text`; returns its path.
    fn scene(&self, text: &str) -> PathBuf {
        self.file("scene.toml", text)
    }

    /// Loads `text` as `scene.toml`, expects an error, returns its Display.
    fn load_err(&self, text: &str) -> String {
        let path = self.scene(text);
        match rangesim::config::load(&path) {
            Ok(cfg) => panic!("expected an error for\n{text}\ngot a valid config: {cfg:?}"),
            Err(e) => e.to_string(),
        }
    }
}

/// Asserts that `msg` names the scene file and contains every one of `parts`.
fn assert_names(msg: &str, parts: &[&str]) {
    assert!(msg.contains("scene.toml"), "error does not name the file: {msg}");
    for p in parts {
        assert!(msg.contains(p), "error does not mention {p:?}: {msg}");
    }
}

/// Output of one run of the binary.
struct Run {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

/// Runs the `rangesim` binary with `args` (on lavapipe, should it get as far as the GPU).
fn rangesim(args: &[&dyn AsRef<std::ffi::OsStr>]) -> Run {
    let out = Command::new(env!("CARGO_BIN_EXE_rangesim"))
        .args(args.iter().map(|a| a.as_ref()))
        .env("WGPU_BACKEND", "vulkan")
        .env("RUST_BACKTRACE", "0")
        .output()
        .expect("the rangesim binary runs");
    Run {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// Asserts a clean failure: a non-zero exit code (not a signal), `error:` on stderr, no panic,
/// and every one of `parts` in stderr.
fn assert_fails(run: &Run, parts: &[&str]) {
    assert!(!run.stderr.contains("panicked"), "the binary panicked:\n{}", run.stderr);
    assert!(
        matches!(run.code, Some(c) if c != 0),
        "expected a non-zero exit code, got {:?}\nstdout: {}\nstderr: {}",
        run.code,
        run.stdout,
        run.stderr
    );
    assert!(run.stderr.contains("error:"), "stderr has no `error:` line:\n{}", run.stderr);
    for p in parts {
        assert!(run.stderr.contains(p), "stderr does not mention {p:?}:\n{}", run.stderr);
    }
}

/// Every regular file below `dir` (empty when `dir` does not exist).
fn files_below(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return out;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(files_below(&p));
        } else {
            out.push(p);
        }
    }
    out
}

/// Asserts that a failed run left nothing behind in `out`.
fn assert_no_output(out: &Path) {
    let files = files_below(out);
    assert!(files.is_empty(), "a failed run left files behind: {files:?}");
}

/// Base64 (standard alphabet, padded) for data URIs.
fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16 | (*c.get(1).unwrap_or(&0) as u32) << 8 | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|f| f.to_le_bytes()).collect()
}

/// glTF JSON of one non-indexed triangle; the buffer is a data URI when `uri` is given, else
/// the GLB BIN chunk.
fn gltf_json(uri: Option<String>, byte_len: usize) -> String {
    let buffer = match uri {
        Some(u) => serde_json::json!({"byteLength": byte_len, "uri": u}),
        None => serde_json::json!({"byteLength": byte_len}),
    };
    serde_json::json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "buffers": [buffer],
        "bufferViews": [{"buffer": 0, "byteLength": byte_len}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                       "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0]}],
    })
    .to_string()
}

/// A `.gltf` with one triangle whose positions are `pos` (9 floats), buffer as a data URI.
fn gltf_triangle(pos: &[f32; 9]) -> String {
    let bin = f32_bytes(pos);
    gltf_json(Some(format!("data:application/octet-stream;base64,{}", base64(&bin))), bin.len())
}

/// A complete, valid `.glb` holding one triangle.
fn glb_triangle() -> Vec<u8> {
    let bin = f32_bytes(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
    let mut json = gltf_json(None, bin.len()).into_bytes();
    while json.len() % 4 != 0 {
        json.push(b' ');
    }
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let mut glb = Vec::new();
    glb.extend_from_slice(b"glTF");
    glb.extend_from_slice(&2u32.to_le_bytes());
    glb.extend_from_slice(&(total as u32).to_le_bytes());
    glb.extend_from_slice(&(json.len() as u32).to_le_bytes());
    glb.extend_from_slice(b"JSON");
    glb.extend_from_slice(&json);
    glb.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    glb.extend_from_slice(b"BIN\0");
    glb.extend_from_slice(&bin);
    glb
}

/// Options for a library render into `out`.
fn opts(out: &Path) -> RenderOptions {
    RenderOptions::new(out, Backend::Cpu)
}

// ---------------------------------------------------------------------------------------------
// The base scene is valid (so each case below fails for the one thing it changes)
// ---------------------------------------------------------------------------------------------

#[test]
fn base_scene_is_valid() {
    let f = Fixture::new();
    let cfg = rangesim::config::load(&f.scene(&format!("{MESH}{CAMERA}"))).expect("the base scene loads");
    assert_eq!(cfg.name, "scene");
    assert_eq!(cfg.sensors.len(), 1);
    assert_eq!(cfg.sensors[0].name, "cam");
    assert_eq!(cfg.meshes.len(), 1);
    assert_eq!(cfg.frames, 1);
}

// ---------------------------------------------------------------------------------------------
// Unknown keys
// ---------------------------------------------------------------------------------------------

#[test]
fn unknown_top_level_key() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("colour = \"red\"\n{MESH}{CAMERA}"));
    assert_names(&msg, &["colour", "unknown key"]);
}

#[test]
fn unknown_mesh_key() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}sclae = 2.0\n{CAMERA}"));
    assert_names(&msg, &["mesh[0]", "sclae"]);
}

#[test]
fn unknown_sensor_key() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}{CAMERA}widht = 64\n"));
    assert_names(&msg, &["sensor[0]", "widht"]);
}

#[test]
fn unknown_sensor_key_in_second_sensor() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}{CAMERA}[[sensor]]\nname = \"b\"\nkind = \"camera\"\nhfov = 60\n"));
    assert_names(&msg, &["sensor[1]", "hfov"]);
}

#[test]
fn unknown_sensor_key_through_the_binary() {
    let f = Fixture::new();
    let scene = f.scene(&format!("{MESH}{CAMERA}widht = 64\n"));
    let out = f.path("out");
    let run = rangesim(&[&"render", &scene, &"--out", &out]);
    assert_fails(&run, &["scene.toml", "sensor[0]", "widht"]);
    assert_no_output(&out);
}

// ---------------------------------------------------------------------------------------------
// Wrong types
// ---------------------------------------------------------------------------------------------

#[test]
fn width_is_a_string() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}[[sensor]]\nkind = \"camera\"\nwidth = \"big\"\n"));
    assert_names(&msg, &["sensor[0].width"]);
}

#[test]
fn negative_frames() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}{CAMERA}[run]\nframes = -1\n"));
    assert_names(&msg, &["run.frames", "-1"]);
}

#[test]
fn translation_with_two_components() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}{CAMERA}translation = [1, 2]\n"));
    assert_names(&msg, &["sensor[0].translation", "3"]);
}

#[test]
fn mesh_translation_with_two_components() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}translation = [1, 2]\n{CAMERA}"));
    assert_names(&msg, &["mesh[0].translation"]);
}

#[test]
fn up_axis_not_y_or_z() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}up = \"x\"\n{CAMERA}"));
    assert_names(&msg, &["mesh[0].up", "x"]);
}

// ---------------------------------------------------------------------------------------------
// Out-of-range values
// ---------------------------------------------------------------------------------------------

#[test]
fn width_zero() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}[[sensor]]\nkind = \"camera\"\nwidth = 0\n"));
    assert_names(&msg, &["sensor[0].width", "16384"]);
}

#[test]
fn width_too_large() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}[[sensor]]\nkind = \"camera\"\nwidth = 100000\n"));
    assert_names(&msg, &["sensor[0].width", "100000", "16384"]);
}

#[test]
fn hfov_zero() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}{CAMERA}hfov_deg = 0\n"));
    assert_names(&msg, &["sensor[0].hfov_deg", "180"]);
}

#[test]
fn hfov_180() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}{CAMERA}hfov_deg = 180\n"));
    assert_names(&msg, &["sensor[0].hfov_deg", "180"]);
}

#[test]
fn max_range_equal_to_min_range() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}{CAMERA}min_range_m = 5\nmax_range_m = 5\n"));
    assert_names(&msg, &["sensor[0].max_range_m", "min_range_m"]);
}

#[test]
fn max_range_below_min_range() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}{CAMERA}min_range_m = 5\nmax_range_m = 2\n"));
    assert_names(&msg, &["sensor[0].max_range_m", "min_range_m"]);
}

#[test]
fn frames_zero() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}{CAMERA}[run]\nframes = 0\n"));
    assert_names(&msg, &["run.frames", "allowed 1"]);
}

#[test]
fn rate_zero() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}{CAMERA}[trajectory]\nrate_hz = 0\n"));
    assert_names(&msg, &["trajectory.rate_hz", "> 0"]);
}

#[test]
fn material_reflectivity_above_one() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}{CAMERA}[material.\"Glass\"]\nreflectivity = 1.5\n"));
    assert_names(&msg, &["Glass", "reflectivity", "0 to 1"]);
}

#[test]
fn material_color_out_of_range_or_short() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}{CAMERA}[material.\"Glass\"]\ncolor = [1.5, 0.0, 0.0]\n"));
    assert_names(&msg, &["Glass", "color", "0 to 1"]);
    let msg = f.load_err(&format!("{MESH}{CAMERA}[material.\"Glass\"]\ncolor = [0.5, 0.5]\n"));
    assert_names(&msg, &["Glass", "color", "3"]);
}

#[test]
fn material_texture_unknown() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}{CAMERA}[material.\"Wall\"]\ntexture = \"marble\"\n"));
    assert_names(&msg, &["Wall", "texture", "marble", "image", "noise", "none"]);
}

#[test]
fn material_texture_scale_zero() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}{CAMERA}[material.\"Wall\"]\ntexture = \"noise\"\ntexture_scale_m = 0\n"));
    assert_names(&msg, &["Wall", "texture_scale_m", "> 0"]);
}

#[test]
fn material_texture_contrast_above_one() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}{CAMERA}[material.\"Wall\"]\ntexture = \"noise\"\ntexture_contrast = 1.5\n"));
    assert_names(&msg, &["Wall", "texture_contrast", "0 to 1"]);
}

#[test]
fn material_texture_scale_without_noise() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}{CAMERA}[material.\"Wall\"]\ntexture_scale_m = 0.02\n"));
    assert_names(&msg, &["Wall", "texture_scale_m", "texture = \"noise\""]);
}

#[test]
fn scale_zero() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}scale = 0\n{CAMERA}"));
    assert_names(&msg, &["mesh[0].scale", "> 0"]);
}

#[test]
fn scale_negative_on_one_axis() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}scale = [1, -1, 1]\n{CAMERA}"));
    assert_names(&msg, &["mesh[0].scale", "> 0"]);
}

/// `rotation_deg = [0, nan, 0]` is not finite: the error must name `rotation_deg`, not some
/// other key of the pose.
#[test]
fn non_finite_rotation_names_rotation() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}{CAMERA}rotation_deg = [0, nan, 0]\n"));
    assert_names(&msg, &["sensor[0].rotation_deg", "finite"]);
}

/// A mesh translation of 1e300 m is a finite f64 but overflows the f32 world transform to
/// infinity: the scene file must be rejected at `mesh[0].translation`.
#[test]
fn mesh_translation_beyond_f32() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}translation = [1e300, 0, 0]\n{CAMERA}"));
    assert_names(&msg, &["mesh[0].translation"]);
}

/// The same scene through the binary: the overflowed transform must be a clean error, not a
/// panic in the BVH builder (CPU backend) or a "successful" render of infinite geometry.
#[test]
fn mesh_translation_beyond_f32_through_the_binary() {
    let f = Fixture::new();
    let scene = f.scene(&format!("{MESH}translation = [1e300, 0, 0]\n{CAMERA}"));
    let out = f.path("out");
    let run = rangesim(&[&"render", &scene, &"--out", &out, &"--backend", &"cpu"]);
    assert_fails(&run, &["scene.toml", "mesh[0].translation"]);
    assert_no_output(&out);
}

/// `scale = [1, 2]` is neither a number nor three numbers: the message must say what is
/// allowed, not leak serde's "untagged enum" wording.
#[test]
fn scale_with_two_components() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}scale = [1, 2]\n{CAMERA}"));
    assert_names(&msg, &["mesh[0].scale", "3"]);
    assert!(!msg.contains("untagged enum"), "unclear error: {msg}");
}

// ---------------------------------------------------------------------------------------------
// Conflicting keys
// ---------------------------------------------------------------------------------------------

#[test]
fn hfov_and_fx() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}{CAMERA}hfov_deg = 60\nfx = 100\n"));
    assert_names(&msg, &["sensor[0]", "hfov_deg", "fx", "not both"]);
}

#[test]
fn rotation_deg_and_rotation() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}{CAMERA}rotation_deg = [0, 0, 90]\nrotation = [0, 0, 1.57]\n"));
    assert_names(&msg, &["sensor[0]", "rotation_deg", "rotation", "not both"]);
}

#[test]
fn rotation_deg_and_rotation_on_keyframe() {
    let f = Fixture::new();
    let msg = f.load_err(&format!(
        "{MESH}{CAMERA}[[trajectory.keyframe]]\nt = 0\nrotation_deg = [0, 0, 0]\nrotation = [0, 0, 0]\n"
    ));
    assert_names(&msg, &["trajectory.keyframe[0]", "rotation_deg", "not both"]);
}

// ---------------------------------------------------------------------------------------------
// Trajectory, sensor names and kinds
// ---------------------------------------------------------------------------------------------

#[test]
fn keyframe_times_not_increasing() {
    let f = Fixture::new();
    let msg = f.load_err(&format!(
        "{MESH}{CAMERA}[[trajectory.keyframe]]\nt = 1.0\n[[trajectory.keyframe]]\nt = 2.0\n\
         [[trajectory.keyframe]]\nt = 2.0\n"
    ));
    assert_names(&msg, &["trajectory.keyframe[2].t", "increasing"]);
}

#[test]
fn keyframe_times_decreasing() {
    let f = Fixture::new();
    let msg =
        f.load_err(&format!("{MESH}{CAMERA}[[trajectory.keyframe]]\nt = 1.0\n[[trajectory.keyframe]]\nt = 0.5\n"));
    assert_names(&msg, &["trajectory.keyframe[1].t", "increasing"]);
}

#[test]
fn keyframe_without_time() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}{CAMERA}[[trajectory.keyframe]]\ntranslation = [0, 0, 0]\n"));
    assert_names(&msg, &["trajectory.keyframe[0]", "`t`"]);
}

#[test]
fn duplicate_sensor_names() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}{CAMERA}{CAMERA}"));
    assert_names(&msg, &["sensor[1].name", "\"cam\"", "unique"]);
}

#[test]
fn sensor_name_with_a_slash() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}[[sensor]]\nname = \"front/left\"\nkind = \"camera\"\n"));
    assert_names(&msg, &["sensor[0].name", "front/left"]);
}

#[test]
fn scene_name_with_parent_dir() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("name = \"../escape\"\n{MESH}{CAMERA}"));
    assert_names(&msg, &["`name`", "../escape"]);
}

#[test]
fn unknown_sensor_kind() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}[[sensor]]\nname = \"r\"\nkind = \"radar\"\n"));
    assert_names(&msg, &["sensor[0].kind", "radar", "camera"]);
}

#[test]
fn missing_sensor_kind() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}[[sensor]]\nname = \"r\"\nwidth = 8\n"));
    assert_names(&msg, &["sensor[0].kind", "camera"]);
}

// ---------------------------------------------------------------------------------------------
// Meshes and the file itself
// ---------------------------------------------------------------------------------------------

#[test]
fn missing_mesh_file() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("[[mesh]]\npath = \"nope.obj\"\n{CAMERA}"));
    assert_names(&msg, &["mesh[0].path", "nope.obj"]);
}

#[test]
fn missing_second_mesh_file() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("{MESH}[[mesh]]\npath = \"sub/gone.glb\"\n{CAMERA}"));
    assert_names(&msg, &["mesh[1].path", "gone.glb"]);
}

#[test]
fn mesh_without_path() {
    let f = Fixture::new();
    let msg = f.load_err(&format!("[[mesh]]\nscale = 2.0\n{CAMERA}"));
    assert_names(&msg, &["mesh[0]", "path"]);
}

#[test]
fn no_mesh_at_all() {
    let f = Fixture::new();
    let msg = f.load_err(CAMERA);
    assert_names(&msg, &["`mesh`", "[[mesh]]"]);
}

#[test]
fn toml_syntax_error_names_file_and_line() {
    let f = Fixture::new();
    // Line 4 has an unterminated string.
    let msg = f.load_err(&format!("{MESH}[[sensor]]\nkind = \"camera\n"));
    assert_names(&msg, &["line 4"]);
}

#[test]
fn toml_syntax_error_through_the_binary() {
    let f = Fixture::new();
    let scene = f.scene(&format!("{MESH}[[sensor]]\nkind = = \"camera\"\n"));
    let run = rangesim(&[&"info", &scene]);
    assert_fails(&run, &["scene.toml", "line 4"]);
}

#[test]
fn missing_scene_file() {
    let f = Fixture::new();
    let err = rangesim::config::load(&f.path("absent.toml")).unwrap_err().to_string();
    assert!(err.contains("absent.toml"), "{err}");
}

/// A scene whose only mesh is an empty OBJ loads (the file exists) but cannot be rendered: the
/// error names the scene file as having no triangles, and nothing is written.
#[test]
fn scene_with_only_an_empty_obj() {
    let f = Fixture::new();
    f.file("empty.obj", "# nothing here\n");
    let cfg = rangesim::config::load(&f.scene(&format!("[[mesh]]\npath = \"empty.obj\"\n{CAMERA}")))
        .expect("an empty mesh file is a valid scene file");
    let out = f.path("out");
    let err = render::render(&cfg, &opts(&out)).expect_err("rendering an empty scene must fail");
    assert!(matches!(err, rangesim::Error::EmptyScene(_)), "{err:?}");
    let msg = err.to_string();
    assert_names(&msg, &["no triangles"]);
    assert_no_output(&out);
}

#[test]
fn scene_with_only_an_empty_obj_through_the_binary() {
    let f = Fixture::new();
    f.file("empty.obj", "");
    let scene = f.scene(&format!("[[mesh]]\npath = \"empty.obj\"\n{CAMERA}"));
    let out = f.path("out");
    let run = rangesim(&[&"render", &scene, &"--out", &out]);
    assert_fails(&run, &["scene.toml", "no triangles"]);
    assert_no_output(&out);
}

#[test]
fn render_without_sensors() {
    let f = Fixture::new();
    let cfg = rangesim::config::load(&f.scene(MESH)).expect("a scene without sensors loads");
    let out = f.path("out");
    let msg = render::render(&cfg, &opts(&out)).unwrap_err().to_string();
    assert_names(&msg, &["sensor"]);
    assert_no_output(&out);
}

/// `--frames 0` on the command line must be rejected like `[run] frames = 0`, not write a run
/// with no frames.
#[test]
fn frames_zero_on_the_command_line() {
    let f = Fixture::new();
    let scene = f.scene(&format!("{MESH}{CAMERA}"));
    let out = f.path("out");
    let run = rangesim(&[&"render", &scene, &"--out", &out, &"--frames", &"0", &"--backend", &"cpu"]);
    assert_fails(&run, &["frames"]);
    assert_no_output(&out);
}

// ---------------------------------------------------------------------------------------------
// Malformed mesh files, through `rangesim info FILE` and `rangesim render`
// ---------------------------------------------------------------------------------------------

/// Runs `info FILE` and `render` of a scene using FILE: both fail naming FILE (and `parts`),
/// and the render leaves no output.
fn assert_bad_mesh(f: &Fixture, name: &str, parts: &[&str]) {
    let mesh = f.path(name);
    let mut want = vec![name];
    want.extend_from_slice(parts);
    let run = rangesim(&[&"info", &mesh]);
    assert_fails(&run, &want);

    let scene = f.scene(&format!("[[mesh]]\npath = \"{name}\"\n{CAMERA}"));
    let out = f.path("out");
    let run = rangesim(&[&"render", &scene, &"--out", &out, &"--backend", &"cpu"]);
    assert_fails(&run, &want);
    assert_no_output(&out);

    // The library names the mesh file too.
    let cfg = rangesim::config::load(&scene).expect("the scene file itself is valid");
    let msg = render::render(&cfg, &opts(&out)).unwrap_err().to_string();
    for p in &want {
        assert!(msg.contains(p), "render error does not mention {p:?}: {msg}");
    }
    assert_no_output(&out);
}

#[test]
fn valid_glb_fixture_loads() {
    let f = Fixture::new();
    let glb = f.file("tri.glb", glb_triangle());
    let mesh = rangesim::scene::load_mesh_file(&glb).expect("the untruncated GLB is valid");
    assert_eq!(mesh.triangles.len(), 1);
    let gltf = f.file("tri.gltf", gltf_triangle(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]));
    let mesh = rangesim::scene::load_mesh_file(&gltf).expect("the finite glTF is valid");
    assert_eq!(mesh.triangles.len(), 1);
}

#[test]
fn truncated_glb() {
    let f = Fixture::new();
    let glb = glb_triangle();
    f.file("cut.glb", &glb[..glb.len() / 2]);
    assert_bad_mesh(&f, "cut.glb", &["GLB"]);
}

#[test]
fn glb_shorter_than_its_header() {
    let f = Fixture::new();
    f.file("stub.glb", b"glTF\x02\x00");
    assert_bad_mesh(&f, "stub.glb", &["GLB"]);
}

#[test]
fn garbage_named_gltf() {
    let f = Fixture::new();
    let garbage: Vec<u8> = (0..512u32).map(|i| (i.wrapping_mul(2654435761) >> 13) as u8).collect();
    f.file("junk.gltf", garbage);
    assert_bad_mesh(&f, "junk.gltf", &["glTF"]);
}

#[test]
fn obj_face_index_out_of_range() {
    let f = Fixture::new();
    f.file("bad_face.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n");
    assert_bad_mesh(&f, "bad_face.obj", &["line 5", "9"]);
}

#[test]
fn obj_with_nan_coordinates() {
    let f = Fixture::new();
    f.file("nan.obj", "v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n");
    assert_bad_mesh(&f, "nan.obj", &["line 2", "finite"]);
}

#[test]
fn gltf_with_nan_coordinates() {
    let f = Fixture::new();
    f.file("nan.gltf", gltf_triangle(&[0.0, 0.0, 0.0, 1.0, f32::NAN, 0.0, 0.0, 1.0, 0.0]));
    assert_bad_mesh(&f, "nan.gltf", &["finite"]);
}

#[test]
fn unknown_mesh_extension() {
    let f = Fixture::new();
    f.file("part.stl", "solid x\nendsolid x\n");
    let run = rangesim(&[&"info", &f.path("part.stl")]);
    assert_fails(&run, &["part.stl", ".obj"]);
}

// ---------------------------------------------------------------------------------------------
// `rangesim cast` with bad rays files
// ---------------------------------------------------------------------------------------------

/// Writes `bytes` to `rays.bin`, runs `cast` against `plane.obj`, expects a failure naming
/// `rays.bin` and `parts`, and neither an output file nor a temporary left behind.
fn assert_bad_rays(bytes: &[u8], parts: &[&str]) {
    let f = Fixture::new();
    let rays = f.file("rays.bin", bytes);
    let out = f.path("t.bin");
    let run = rangesim(&[&"cast", &f.path("plane.obj"), &"--rays", &rays, &"--out", &out, &"--backend", &"cpu"]);
    let mut want = vec!["rays.bin"];
    want.extend_from_slice(parts);
    assert_fails(&run, &want);
    assert!(!out.exists(), "a failed cast wrote {}", out.display());
    let leftovers: Vec<_> = files_below(f.dir.path())
        .into_iter()
        .filter(|p| p.file_name().is_some_and(|n| n.to_string_lossy().starts_with('.')))
        .collect();
    assert!(leftovers.is_empty(), "a failed cast left temporary files: {leftovers:?}");
}

#[test]
fn rays_file_not_a_multiple_of_24() {
    let mut bytes = f32_bytes(&[0.0, 0.0, 1.0, 0.0, -1.0, 0.0]);
    bytes.extend_from_slice(&[0u8; 10]);
    assert_bad_rays(&bytes, &["34", "multiple of 24"]);
}

#[test]
fn rays_file_with_nan() {
    let bytes = f32_bytes(&[0.0, 0.0, 1.0, 0.0, -1.0, 0.0, 0.0, f32::NAN, 1.0, 0.0, -1.0, 0.0]);
    assert_bad_rays(&bytes, &["ray 1", "finite"]);
}

#[test]
fn rays_file_with_non_unit_direction() {
    let bytes = f32_bytes(&[0.0, 0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0, 0.0, -2.0, 0.0]);
    assert_bad_rays(&bytes, &["ray 1", "unit"]);
}

/// A zero image width cannot shape a batch: the error names the option.
#[test]
fn cast_rejects_a_zero_image_width() {
    let f = Fixture::new();
    let rays = f.file("rays.bin", f32_bytes(&[0.0, 0.5, 0.0, 0.0, -1.0, 0.0]));
    let out = f.path("t.bin");
    let run = rangesim(&[&"cast", &f.path("plane.obj"), &"--rays", &rays, &"--out", &out, &"--image-width", &"0"]);
    assert_fails(&run, &["--image-width", "at least 1"]);
    assert!(!out.exists(), "a failed cast wrote {}", out.display());
    for bad in ["0", "65"] {
        let run = rangesim(&[
            &"cast",
            &f.path("plane.obj"),
            &"--rays",
            &rays,
            &"--out",
            &out,
            &"--image-width",
            &"8",
            &"--tile-width",
            &bad,
        ]);
        assert_fails(&run, &["--tile-width", bad, "1 to 64"]);
        assert!(!out.exists(), "a failed cast wrote {}", out.display());
    }
}

/// An OBJ with no faces has nothing to cast against: the error names the OBJ.
#[test]
fn cast_against_an_empty_mesh() {
    let f = Fixture::new();
    let mesh = f.file("empty.obj", "");
    let rays = f.file("rays.bin", f32_bytes(&[0.0, 0.0, 1.0, 0.0, -1.0, 0.0]));
    let out = f.path("t.bin");
    let run = rangesim(&[&"cast", &mesh, &"--rays", &rays, &"--out", &out, &"--backend", &"cpu"]);
    assert_fails(&run, &["empty.obj", "no triangles"]);
    assert!(!out.exists());
    // The file is the only path in the message: no placeholder "scene" standing in as a path.
    assert!(!run.stderr.contains(": scene: "), "misleading error: {}", run.stderr);
}

// ---------------------------------------------------------------------------------------------
// A failing render leaves nothing in --out
// ---------------------------------------------------------------------------------------------

#[test]
fn failed_render_writes_nothing_into_a_new_out_dir() {
    let f = Fixture::new();
    let scene = f.scene(&format!("{MESH}[[sensor]]\nkind = \"camera\"\nwidth = 0\n"));
    let out = f.path("out");
    let run = rangesim(&[&"render", &scene, &"--out", &out]);
    assert_fails(&run, &["scene.toml", "sensor[0].width"]);
    assert_no_output(&out);
}

#[test]
fn failed_render_writes_nothing_into_an_existing_out_dir() {
    let f = Fixture::new();
    let scene = f.scene(&format!("{MESH}{CAMERA}[run]\nframes = 0\n"));
    let out = f.path("out");
    std::fs::create_dir(&out).unwrap();
    let run = rangesim(&[&"render", &scene, &"--out", &out]);
    assert_fails(&run, &["scene.toml", "run.frames"]);
    assert_no_output(&out);
    let entries: Vec<_> = std::fs::read_dir(&out).unwrap().collect();
    assert!(entries.is_empty(), "a failed run created {entries:?}");
}

/// A frame file that cannot be written (its folder is taken by a file) stops the run with an
/// error naming that file: the writer thread's failure reaches the caller, the render neither
/// hangs nor panics, and the frame is not counted as rendered by a rerun.
#[test]
fn unwritable_frame_file_is_an_error_naming_it() {
    let f = Fixture::new();
    let scene = f.scene(&format!("{MESH}{CAMERA}[run]\nframes = 3\n"));
    let out = f.path("out");
    std::fs::create_dir_all(out.join("scene")).unwrap();
    std::fs::write(out.join("scene").join("cam"), b"a file where the sensor folder goes").unwrap();
    let run = rangesim(&[&"render", &scene, &"--out", &out, &"--backend", &"cpu"]);
    assert_fails(&run, &["cam"]);
    let partial: Vec<_> = files_below(&out).into_iter().filter(|p| p.extension().is_some_and(|e| e == "exr")).collect();
    assert!(partial.is_empty(), "no frame file can exist: {partial:?}");
}

// ---------------------------------------------------------------------------------------------
// Scenes given as text or JSON (Python's Scene.from_toml / from_dict)
// ---------------------------------------------------------------------------------------------

/// Asserts that `msg` holds every one of `parts` (a scene without a file names what stands for it).
fn names(msg: &str, parts: &[&str]) {
    for p in parts {
        assert!(msg.contains(p), "error does not mention {p:?}: {msg}");
    }
}

/// A scene given as text resolves its relative paths against the folder given, is named
/// `scene` unless it says otherwise, and names `<string>` in its errors; one given as JSON
/// reads as its TOML form does, and refuses what TOML cannot hold (a null) by name.
#[test]
fn scenes_from_text_and_json() {
    let fx = Fixture::new();
    let text = format!("{MESH}{CAMERA}");
    let cfg = rangesim::config::from_str(&text, Path::new("<string>"), fx.dir.path()).unwrap();
    assert_eq!((cfg.name.as_str(), cfg.meshes[0].path.clone()), ("scene", fx.path("plane.obj")));
    let from_file = rangesim::config::load(&fx.file("s.toml", &text)).unwrap();
    assert_eq!(cfg.scene_hash, from_file.scene_hash, "the same text and files hash alike");
    let elsewhere = rangesim::config::from_str(&text, Path::new("<string>"), Path::new("/nonexistent")).unwrap_err();
    names(&elsewhere.to_string(), &["<string>", "mesh[0].path", "/nonexistent/plane.obj"]);
    let bad = rangesim::config::from_str("[[sensor]\n", Path::new("<string>"), fx.dir.path()).unwrap_err();
    names(&bad.to_string(), &["<string>"]);

    let json = serde_json::json!({
        "name": "from_json",
        "mesh": [{ "path": "plane.obj" }],
        "sensor": [{ "name": "cam", "kind": "camera", "width": 8, "height": 6 }],
    });
    let cfg = rangesim::config::from_json(&json, Path::new("<dict>"), fx.dir.path()).unwrap();
    assert_eq!((cfg.name.as_str(), cfg.sensors[0].name.as_str()), ("from_json", "cam"));
    let null = serde_json::json!({ "mesh": [{ "path": "plane.obj", "scale": null }] });
    let e = rangesim::config::from_json(&null, Path::new("<dict>"), fx.dir.path()).unwrap_err();
    names(&e.to_string(), &["<dict>"]);
    let list = serde_json::json!([1, 2]);
    let e = rangesim::config::from_json(&list, Path::new("<dict>"), fx.dir.path()).unwrap_err();
    names(&e.to_string(), &["<dict>", "a table"]);
}
