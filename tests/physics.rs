//! Camera analytic tests: scenes whose depth, range and intensity are known per pixel.
//! Run on both paths (every pass and the cast in WGSL on the wgpu adapter; every pass native
//! with the CPU cast backend), and the camera's twins checked against its WGSL passes.

mod common;

use common::*;
use glam::{DVec3, Vec3};
use rangesim::cast::Backend;
use rangesim::pose::Pose;
use rangesim::sensor::camera::CameraConfig;

const BACKENDS: [Backend; 2] = [Backend::Gpu, Backend::Cpu];

/// Undistorted normalised coordinates of pixel (px, py): inverse of Brown–Conrady by Newton
/// iteration in f64 (independent of the shader's fixed-point inversion).
fn undistort(cfg: &CameraConfig, px: u32, py: u32) -> (f64, f64) {
    let xd = ((px as f64 + 0.5) - cfg.intrinsics.cx) / cfg.intrinsics.fx;
    let yd = ((py as f64 + 0.5) - cfg.intrinsics.cy) / cfg.intrinsics.fy;
    let [k1, k2, p1, p2] = cfg.intrinsics.distortion;
    let f = |x: f64, y: f64| {
        let r2 = x * x + y * y;
        let rad = 1.0 + k1 * r2 + k2 * r2 * r2;
        (x * rad + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x), y * rad + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y)
    };
    let (mut x, mut y) = (xd, yd);
    for _ in 0..50 {
        let h = 1e-7;
        let (fx, fy) = f(x, y);
        let (ax, ay) = f(x + h, y);
        let (bx, by) = f(x, y + h);
        let (j11, j21, j12, j22) = ((ax - fx) / h, (ay - fy) / h, (bx - fx) / h, (by - fy) / h);
        let det = j11 * j22 - j12 * j21;
        let (ex, ey) = (fx - xd, fy - yd);
        x -= (j22 * ex - j12 * ey) / det;
        y -= (-j21 * ex + j11 * ey) / det;
    }
    (x, y)
}

/// A wall at x = 3 m facing a camera at the origin looking along +x: depth is 3 m at every
/// pixel, range is 3·|(x_u, y_u, 1)|, and intensity is ρ·cos θ / r² with cos θ = 3 / r.
#[test]
fn wall_facing_camera() {
    let rho = 0.6;
    let tris = quad(Vec3::new(3.0, 0.0, 0.0), Vec3::new(0.0, 50.0, 0.0), Vec3::new(0.0, 0.0, 50.0)).to_vec();
    for backend in BACKENDS {
        let w = world(tris.clone(), vec![0, 0], vec![material("wall", rho)], backend);
        let cfg = CameraConfig::from_hfov(40, 30, 90.0);
        let f = render_camera(&w, &cfg, Pose::IDENTITY);
        for py in 0..cfg.intrinsics.height {
            for px in 0..cfg.intrinsics.width {
                let i = (py * cfg.intrinsics.width + px) as usize;
                let (x, y) = undistort(&cfg, px, py);
                let r = 3.0 * (x * x + y * y + 1.0).sqrt();
                let intensity = rho as f64 * (3.0 / r) / (r * r);
                assert!((f.depth[i] as f64 - 3.0).abs() < 3e-6, "{backend:?} depth[{px},{py}] = {}", f.depth[i]);
                assert!(
                    (f.range[i] as f64 - r).abs() < 1e-5 * r,
                    "{backend:?} range[{px},{py}] = {} vs {r}",
                    f.range[i]
                );
                assert!(
                    (f.intensity[i] as f64 - intensity).abs() < 1e-5,
                    "{backend:?} intensity {} vs {intensity}",
                    f.intensity[i]
                );
                // Optical frame: the wall's normal faces the camera, i.e. −z.
                let n = &f.normal[3 * i..3 * i + 3];
                assert!(n[0].abs() < 1e-6 && n[1].abs() < 1e-6 && (n[2] + 1.0).abs() < 1e-6, "normal {n:?}");
                assert_eq!(f.material[i], 1);
                assert_eq!(f.object[i], 1);
            }
        }
    }
}

/// A wall through (4, 0, 0) whose normal is turned 30° about z, seen by a camera yawed by
/// 20°: along unit ray d the hit is at t = n·p₀ / n·d and intensity ρ·|n·d| / t².
#[test]
fn tilted_wall_range_and_cosine() {
    let rho = 0.8f64;
    let a = 30f64.to_radians();
    let n = DVec3::new(a.cos(), a.sin(), 0.0);
    let p0 = DVec3::new(4.0, 0.0, 0.0);
    let along = DVec3::new(-a.sin(), a.cos(), 0.0) * 40.0;
    let up = DVec3::Z * 40.0;
    let tris = quad(p0.as_vec3(), along.as_vec3(), up.as_vec3()).to_vec();
    let pose = Pose::from_rpy([0.0, 0.0, 0.0], [0.0, 0.0, 20f64.to_radians()]);
    for backend in BACKENDS {
        let w = world(tris.clone(), vec![0, 0], vec![material("wall", rho as f32)], backend);
        let cfg = CameraConfig::from_hfov(32, 24, 70.0);
        let f = render_camera(&w, &cfg, pose);
        for py in 0..cfg.intrinsics.height {
            for px in 0..cfg.intrinsics.width {
                let i = (py * cfg.intrinsics.width + px) as usize;
                let (x, y) = undistort(&cfg, px, py);
                // Optical (x right, y down, z forward) → body (x fwd, y left, z up) → world.
                let d = pose.rotation * DVec3::new(1.0, -x, -y).normalize();
                let t = n.dot(p0) / n.dot(d);
                let depth = t * (pose.rotation * DVec3::X).dot(d);
                let intensity = rho * n.dot(d).abs() / (t * t);
                assert!((f.range[i] as f64 - t).abs() < 2e-5 * t, "{backend:?} range {} vs {t}", f.range[i]);
                assert!((f.depth[i] as f64 - depth).abs() < 2e-5 * t, "{backend:?} depth {} vs {depth}", f.depth[i]);
                assert!(
                    (f.intensity[i] as f64 - intensity).abs() < 1e-5,
                    "{backend:?} intensity {} vs {intensity}",
                    f.intensity[i]
                );
            }
        }
    }
}

/// Brown–Conrady distortion: through a lens with k1 = −0.25, k2 = 0.06, p1 = 0.002,
/// p2 = −0.001 the wall at 3 m still has depth 3 everywhere, and range follows the
/// undistorted ray of each pixel.
#[test]
fn distortion_follows_brown_conrady() {
    let tris = quad(Vec3::new(3.0, 0.0, 0.0), Vec3::new(0.0, 50.0, 0.0), Vec3::new(0.0, 0.0, 50.0)).to_vec();
    let w = world(tris, vec![0, 0], vec![material("wall", 0.5)], Backend::Gpu);
    let mut cfg = CameraConfig::from_hfov(48, 36, 100.0);
    cfg.intrinsics.distortion = [-0.25, 0.06, 0.002, -0.001];
    let f = render_camera(&w, &cfg, Pose::IDENTITY);
    let mut max_shift = 0.0f64;
    for py in 0..cfg.intrinsics.height {
        for px in 0..cfg.intrinsics.width {
            let i = (py * cfg.intrinsics.width + px) as usize;
            let (x, y) = undistort(&cfg, px, py);
            let r = 3.0 * (x * x + y * y + 1.0).sqrt();
            assert!((f.depth[i] as f64 - 3.0).abs() < 1e-5);
            assert!((f.range[i] as f64 - r).abs() < 5e-5 * r, "range[{px},{py}] {} vs {r}", f.range[i]);
            let xd = ((px as f64 + 0.5) - cfg.intrinsics.cx) / cfg.intrinsics.fx;
            max_shift = max_shift.max((x - xd).abs());
        }
    }
    // The lens really bends rays (barrel: corners pushed outward by several percent).
    assert!(max_shift > 0.05, "distortion had no effect: {max_shift}");
}

/// REP 118: NaN where nothing is hit, +inf beyond max range, −inf nearer than min range.
#[test]
fn invalid_values_follow_rep118() {
    // A 1 m × 1 m patch at 3 m covers the image centre only.
    let tris = quad(Vec3::new(3.0, 0.0, 0.0), Vec3::new(0.0, 0.5, 0.0), Vec3::new(0.0, 0.0, 0.5)).to_vec();
    let w = world(tris, vec![0, 0], vec![material("patch", 0.5)], Backend::Gpu);
    let mut cfg = CameraConfig::from_hfov(16, 12, 90.0);
    let centre = (6 * 16 + 8) as usize;
    let f = render_camera(&w, &cfg, Pose::IDENTITY);
    assert!(f.depth[0].is_nan() && f.range[0].is_nan(), "corner sees sky: {}", f.depth[0]);
    assert_eq!(f.intensity[0], 0.0);
    assert_eq!(f.material[0], 0);
    assert!((f.depth[centre] - 3.0).abs() < 1e-5);
    cfg.max_range_m = 2.5;
    let f = render_camera(&w, &cfg, Pose::IDENTITY);
    assert_eq!(f.depth[centre], f32::INFINITY);
    assert_eq!(f.range[centre], f32::INFINITY);
    assert_eq!(f.intensity[centre], 0.0);
    cfg.max_range_m = 10.0;
    cfg.min_range_m = 3.5;
    let f = render_camera(&w, &cfg, Pose::IDENTITY);
    assert_eq!(f.depth[centre], f32::NEG_INFINITY);
    assert!(f.depth[0].is_nan());
}

/// Pose convention: yaw +90° turns the camera from +x to +y (left); pitch +90° tips it down.
#[test]
fn pose_convention_yaw_left_pitch_down() {
    let left = quad(Vec3::new(0.0, 2.0, 0.0), Vec3::new(50.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 50.0));
    let floor = quad(Vec3::new(0.0, 0.0, -1.5), Vec3::new(50.0, 0.0, 0.0), Vec3::new(0.0, 50.0, 0.0));
    // A marker on the wall at world x = +1: image right must be world +x when looking along +y.
    let marker = quad(Vec3::new(1.0, 1.99, 0.0), Vec3::new(0.3, 0.0, 0.0), Vec3::new(0.0, 0.0, 0.3));
    let tris = [left, floor, marker].concat();
    let mats = vec![material("wall", 0.5), material("floor", 0.5), material("marker", 0.9)];
    let w = world(tris, vec![0, 0, 1, 1, 2, 2], mats, Backend::Gpu);
    let cfg = CameraConfig::from_hfov(9, 9, 60.0);
    let c = 4 * 9 + 4;
    let yaw = render_camera(&w, &cfg, Pose::from_rpy([0.0; 3], [0.0, 0.0, 90f64.to_radians()]));
    assert!((yaw.depth[c] - 2.0).abs() < 1e-5 && yaw.material[c] == 1, "yaw {}", yaw.depth[c]);
    let pitch = render_camera(&w, &cfg, Pose::from_rpy([0.0; 3], [0.0, 90f64.to_radians(), 0.0]));
    assert!((pitch.depth[c] - 1.5).abs() < 1e-5 && pitch.material[c] == 2, "pitch {}", pitch.depth[c]);
    // Optical x is image right = −body y: the marker at world x = +1 (26.7° right of the axis,
    // column 4.5 + 7.79·tan 26.7° ≈ 8.4) shows in column 8, not column 0.
    assert_eq!(yaw.material[4 * 9 + 8], 3);
    assert_eq!(yaw.material[4 * 9], 1);
    // Looking straight down, rows equally far above and below the centre see the floor at the
    // same range.
    let top = pitch.range[4];
    let bottom = pitch.range[8 * 9 + 4];
    assert!((top - bottom).abs() < 1e-5, "symmetric about the nadir: {top} vs {bottom}");
}

/// An image rendered in bands of 5 rows equals the same image in one band.
#[test]
fn banded_render_equals_single_band() {
    use rangesim::pose::Trajectory;
    use rangesim::sensor::camera::Camera;
    let tris = [
        quad(Vec3::new(3.0, 0.0, 0.0), Vec3::new(0.0, 50.0, 0.0), Vec3::new(0.0, 0.0, 50.0)),
        quad(Vec3::new(2.0, 0.3, 0.2), Vec3::new(0.0, 0.4, 0.0), Vec3::new(0.0, 0.0, 0.3)),
    ]
    .concat();
    let w = world(tris, vec![0, 0, 1, 1], vec![material("wall", 0.5), material("box", 0.9)], Backend::Gpu);
    let cfg = CameraConfig::from_hfov(33, 23, 80.0);
    let trajectory = Trajectory::default();
    let ctx = frame_ctx(&w, Pose::IDENTITY, &trajectory);
    let whole = Camera::new(w.engine, cfg.clone());
    assert_eq!(whole.band_rows(), 23);
    let mut banded = Camera::new(w.engine, cfg);
    banded.set_band_rows(5);
    let a = whole.render(&ctx).expect("render");
    let b = banded.render(&ctx).expect("render");
    assert_eq!(
        a.depth.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        b.depth.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
    assert_eq!(a.material, b.material);
    assert!(a.material.contains(&2), "the box is in view");
}

/// The camera's twins against its WGSL passes on the same inputs, pass by pass, in the room
/// with a distorted lens (Newton inversion of Brown–Conrady in both): ray directions and
/// pixels agree to float rounding (a few ULP: lavapipe fuses multiply-adds), labels exactly.
#[test]
fn camera_twins_match_wgsl() {
    let cfg =
        rangesim::config::load(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/room.toml").as_path())
            .expect("room");
    let (w, check) = checked_world_of(rangesim::render::load_scene(&cfg).expect("scene"));
    let mut cam = CameraConfig::from_hfov(64, 48, 100.0);
    cam.intrinsics.distortion = [-0.3, 0.08, 0.001, -0.002];
    cam.max_range_m = 6.0;
    let pose = cfg.trajectory.pose_at(0.0).compose(&cfg.sensors[0].mount);
    let f = render_camera(&w, &cam, pose);
    assert!(f.depth.iter().filter(|d| d.is_finite()).count() > 1000, "the camera sees the room");
    assert_twins(check, &[("rangesim.camera.rays", 1e-6, 1e-5, 0), ("rangesim.camera.image", 1e-6, 1e-5, 0)]);
}

/// The same frame on both paths: the native frame equals the WGSL one to float rounding, with
/// labels equal except where a ray grazing an edge (a few ULP apart) hits the other triangle.
#[test]
fn camera_paths_agree_in_room() {
    let cfg =
        rangesim::config::load(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/room.toml").as_path())
            .expect("room");
    let scene = rangesim::render::load_scene(&cfg).expect("scene");
    let pose = cfg.trajectory.pose_at(0.0).compose(&cfg.sensors[0].mount);
    let mut cam = CameraConfig::from_hfov(96, 72, 90.0);
    cam.intrinsics.distortion = [-0.2, 0.05, 0.0, 0.0];
    let frames: Vec<_> = BACKENDS.iter().map(|&b| render_camera(&world_of(scene.clone(), b), &cam, pose)).collect();
    let (g, c) = (&frames[0], &frames[1]);
    let n = g.depth.len();
    let differ = (0..n)
        .filter(|&i| {
            let close = |a: f32, b: f32| a.to_bits() == b.to_bits() || (a - b).abs() <= 1e-6 + 1e-4 * a.abs();
            !(close(g.depth[i], c.depth[i]) && close(g.range[i], c.range[i]) && close(g.intensity[i], c.intensity[i]))
                || g.material[i] != c.material[i]
                || g.object[i] != c.object[i]
        })
        .count();
    assert!(differ <= n / 500, "{differ} of {n} pixels differ between the paths");
}

/// Linear value of an 8-bit sRGB component.
fn srgb(c: u8) -> f64 {
    let c = c as f64 / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// A 3 × 2 RGB texture (rows from the top) with distinct texels and its Rec. 709 linear
/// luminance per texel.
const TEXTURE_RGB: [u8; 18] = [255, 0, 0, 0, 255, 0, 40, 80, 200, 255, 255, 255, 128, 128, 128, 10, 20, 30];

fn texture_luminance() -> Vec<f64> {
    TEXTURE_RGB.chunks(3).map(|p| 0.2126 * srgb(p[0]) + 0.7152 * srgb(p[1]) + 0.0722 * srgb(p[2])).collect()
}

/// Texel index `i` of an axis of `n` texels under glTF wrap mode `mode`, on the unbounded
/// lattice (no reduction of the coordinate first, unlike the shader).
fn wrap_ref(i: i64, n: i64, mode: u32) -> usize {
    (match mode {
        33071 => i.clamp(0, n - 1),
        33648 => {
            let k = i.rem_euclid(2 * n);
            if k < n {
                k
            } else {
                2 * n - 1 - k
            }
        }
        _ => i.rem_euclid(n),
    }) as usize
}

/// Bilinear sample of texels `t` (w × h, rows from the top) at (u, v): texel centres at
/// ((i + 0.5)/w, (j + 0.5)/h).
fn bilinear_ref(t: &[f64], w: i64, h: i64, u: f64, v: f64, wrap: [u32; 2]) -> f64 {
    let (x, y) = (u * w as f64 - 0.5, v * h as f64 - 0.5);
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let at = |i: i64, j: i64| t[wrap_ref(j, h, wrap[1]) * w as usize + wrap_ref(i, w, wrap[0])];
    let (i, j) = (x0 as i64, y0 as i64);
    (at(i, j) * (1.0 - fx) + at(i + 1, j) * fx) * (1.0 - fy) + (at(i, j + 1) * (1.0 - fx) + at(i + 1, j + 1) * fx) * fy
}

/// A glTF square at x = 2 m that exactly fills a 96 × 64 camera of 20° horizontal field of view
/// looking along +x, with the 3 × 2 texture spanning `uv_lo`..`uv_hi` (u left to right, v top
/// to bottom in the image). Pixel (px, py) then sees u = u_lo + (u_hi − u_lo)·(px + 0.5)/96 and
/// likewise v; with s = |(x_u, y_u, 1)|, r = 2·s and cos θ = 1/s, its intensity is
/// ρ·tex(u, v)·cos θ/r², where tex is the bilinear sample of the texels' linear luminance
/// ÷ their mean and ρ = lum(base colour) × that mean.
fn textured_quad(
    dir: &std::path::Path,
    uv_lo: [f32; 2],
    uv_hi: [f32; 2],
    wrap: [u32; 2],
) -> (rangesim::scene::Scene, CameraConfig) {
    let cfg = CameraConfig::from_hfov(96, 64, 20.0);
    let d = 2.0f64;
    let (ay, az) = ((d * 48.0 / cfg.intrinsics.fx) as f32, (d * 32.0 / cfg.intrinsics.fy) as f32);
    let corners = [[2.0, ay, az], [2.0, -ay, az], [2.0, -ay, -az], [2.0, ay, -az]];
    let uv = [uv_lo, [uv_hi[0], uv_lo[1]], uv_hi, [uv_lo[0], uv_hi[1]]];
    let path = write_textured_quad(dir, "poster", corners, uv, [0.8, 0.9, 0.7, 1.0], (3, 2, &TEXTURE_RGB), wrap);
    (scene_of(&[path], &Default::default()), cfg)
}

/// Checks every pixel of `f` against ρ·tex(u, v)·cos θ/r² (see [`textured_quad`]) within
/// 1e-4 relative; returns the mean over the image of intensity ÷ (cos θ/r²), i.e. of ρ·tex.
fn check_textured_pixels(
    f: &rangesim::sensor::camera::CameraFrame,
    cfg: &CameraConfig,
    uv_lo: [f32; 2],
    uv_hi: [f32; 2],
    wrap: [u32; 2],
    what: &str,
) -> f64 {
    let lum = texture_luminance();
    let mean = lum.iter().sum::<f64>() / lum.len() as f64;
    let t: Vec<f64> = lum.iter().map(|l| l / mean).collect();
    let rho = (0.2126 * 0.8 + 0.7152 * 0.9 + 0.0722 * 0.7) * mean;
    let (w, h) = (cfg.intrinsics.width as f64, cfg.intrinsics.height as f64);
    let mut sum = 0.0;
    for py in 0..cfg.intrinsics.height {
        for px in 0..cfg.intrinsics.width {
            let i = (py * cfg.intrinsics.width + px) as usize;
            let u = uv_lo[0] as f64 + (uv_hi[0] - uv_lo[0]) as f64 * (px as f64 + 0.5) / w;
            let v = uv_lo[1] as f64 + (uv_hi[1] - uv_lo[1]) as f64 * (py as f64 + 0.5) / h;
            let (x, y) = (
                (px as f64 + 0.5 - cfg.intrinsics.cx) / cfg.intrinsics.fx,
                (py as f64 + 0.5 - cfg.intrinsics.cy) / cfg.intrinsics.fy,
            );
            let s = (1.0 + x * x + y * y).sqrt();
            let (r, cos) = (2.0 * s, 1.0 / s);
            let want = rho * bilinear_ref(&t, 3, 2, u, v, wrap) * cos / (r * r);
            let got = f.intensity[i] as f64;
            assert!((got - want).abs() <= 1e-4 * want, "{what}: pixel ({px}, {py}) at uv ({u}, {v}): {got} vs {want}");
            sum += got / (cos / (r * r));
        }
    }
    sum / (w * h) / rho
}

/// The camera samples a glTF base-colour texture at the hit's UV: a tiled (REPEAT) 3 × 2
/// texture, two periods each way, on both paths; the image's mean of ρ·tex is ρ (the texture
/// is normalised to a mean of 1) within 0.5 %.
#[test]
fn camera_samples_base_colour_texture() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (lo, hi, wrap) = ([0.0, 0.0], [2.0, 2.0], [10497, 10497]);
    let (scene, cfg) = textured_quad(dir.path(), lo, hi, wrap);
    assert_eq!(scene.uv.len(), 2, "one uv triple per triangle");
    for backend in BACKENDS {
        let f = render_camera(&world_of(scene.clone(), backend), &cfg, Pose::IDENTITY);
        let mean = check_textured_pixels(&f, &cfg, lo, hi, wrap, &format!("{backend:?} repeat"));
        assert!((mean - 1.0).abs() < 5e-3, "{backend:?}: mean of ρ·tex / ρ = {mean}");
    }
}

/// Mirrored repeat along u and clamp to edge along v, with UVs from (−1, −0.5) to (1.5, 1.5),
/// on both paths and with the twin checked against the WGSL pass.
#[test]
fn camera_texture_wrap_modes_and_twin() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (lo, hi, wrap) = ([-1.0, -0.5], [1.5, 1.5], [33648, 33071]);
    let (scene, cfg) = textured_quad(dir.path(), lo, hi, wrap);
    for backend in BACKENDS {
        let f = render_camera(&world_of(scene.clone(), backend), &cfg, Pose::IDENTITY);
        check_textured_pixels(&f, &cfg, lo, hi, wrap, &format!("{backend:?} mirror/clamp"));
    }
    let (w, check) = checked_world_of(scene);
    let f = render_camera(&w, &cfg, Pose::IDENTITY);
    check_textured_pixels(&f, &cfg, lo, hi, wrap, "checked");
    assert_twins(check, &[("rangesim.camera.rays", 1e-6, 1e-5, 0), ("rangesim.camera.image", 1e-6, 1e-5, 0)]);
}

/// A wall at x = 1 m with value noise of 1 cm cells and contrast 0.5, seen head-on over 60°
/// (about 115 × 115 cells). Per pixel tex = intensity·r²/(ρ·cos θ), cos θ = depth/range.
///
/// Expected statistics: n = Σ w_c(f)·X_c over the cell's 8 corners, X_c uniform on [0, 1)
/// (variance 1/12), weights the products of (1 − s, s) per axis with s = 3f² − 2f³. Then
/// E[n] = 1/2 and Var[n | f] = (1/12)·Π_axes((1 − s)² + s²). On the wall x/scale is a lattice
/// plane (s_x ∈ {0, 1}: factor 1); along y and z f is uniform, E[(1 − s)² + s²] = 1 − 2·E[s]
/// + 2·E[s²] = 1 − 1 + 2·13/35 = 26/35. So σ_n = (26/35)/√12 = 0.2144 and, with
/// tex = 1 + c·(2n − 1), mean tex = 1 and σ_tex = 2c·σ_n = 0.2144 at c = 0.5.
/// Checked: mean within 2 % of 1, σ within 10 % of 0.2144; both paths; the twin against WGSL.
/// Without a texture the same wall is ρ·cos θ/r² exactly (σ = 0 after removing cos θ/r²).
#[test]
fn camera_noise_texture_statistics() {
    use rangesim::scene::SurfaceTexture;
    let rho = 0.6f32;
    let tris = quad(Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 3.0, 0.0), Vec3::new(0.0, 0.0, 3.0)).to_vec();
    let mut noisy = material("wall", rho);
    noisy.texture = SurfaceTexture::Noise { scale_m: 0.01, contrast: 0.5 };
    let cfg = CameraConfig::from_hfov(400, 400, 60.0);
    let sigma_expected = (26.0 / 35.0) / 12f64.sqrt();
    for backend in BACKENDS {
        let f = render_camera(&world(tris.clone(), vec![0, 0], vec![noisy.clone()], backend), &cfg, Pose::IDENTITY);
        let tex: Vec<f64> = (0..f.intensity.len())
            .map(|i| {
                let (r, cos) = (f.range[i] as f64, (f.depth[i] / f.range[i]) as f64);
                f.intensity[i] as f64 * r * r / (rho as f64 * cos)
            })
            .collect();
        let n = tex.len() as f64;
        let mean = tex.iter().sum::<f64>() / n;
        let sigma = (tex.iter().map(|t| (t - mean).powi(2)).sum::<f64>() / n).sqrt();
        eprintln!("{backend:?}: noise tex mean {mean:.4}, σ {sigma:.4} (expected 1, {sigma_expected:.4})");
        assert!((mean - 1.0).abs() < 0.02, "{backend:?}: mean tex {mean}");
        assert!(
            sigma > 0.1 && (sigma / sigma_expected - 1.0).abs() < 0.1,
            "{backend:?}: σ {sigma} vs {sigma_expected}"
        );

        let plain =
            render_camera(&world(tris.clone(), vec![0, 0], vec![material("wall", rho)], backend), &cfg, Pose::IDENTITY);
        for i in 0..plain.intensity.len() {
            let (r, cos) = (plain.range[i], plain.depth[i] / plain.range[i]);
            let want = rho * cos / (r * r);
            assert!((plain.intensity[i] - want).abs() <= 1e-5 * want, "{backend:?} untextured pixel {i}");
        }
    }
    let (w, check) = checked_world_of(rangesim::scene::Scene {
        triangles: tris,
        material: vec![0, 0],
        object: vec![0, 0],
        materials: vec![noisy],
        ..Default::default()
    });
    render_camera(&w, &CameraConfig::from_hfov(128, 96, 60.0), Pose::IDENTITY);
    assert_twins(check, &[("rangesim.camera.rays", 1e-6, 1e-5, 0), ("rangesim.camera.image", 1e-6, 1e-5, 0)]);
}
