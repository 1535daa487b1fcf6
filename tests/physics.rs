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
    let xd = ((px as f64 + 0.5) - cfg.cx) / cfg.fx;
    let yd = ((py as f64 + 0.5) - cfg.cy) / cfg.fy;
    let [k1, k2, p1, p2] = cfg.distortion;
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
        for py in 0..cfg.height {
            for px in 0..cfg.width {
                let i = (py * cfg.width + px) as usize;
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
        for py in 0..cfg.height {
            for px in 0..cfg.width {
                let i = (py * cfg.width + px) as usize;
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
    cfg.distortion = [-0.25, 0.06, 0.002, -0.001];
    let f = render_camera(&w, &cfg, Pose::IDENTITY);
    let mut max_shift = 0.0f64;
    for py in 0..cfg.height {
        for px in 0..cfg.width {
            let i = (py * cfg.width + px) as usize;
            let (x, y) = undistort(&cfg, px, py);
            let r = 3.0 * (x * x + y * y + 1.0).sqrt();
            assert!((f.depth[i] as f64 - 3.0).abs() < 1e-5);
            assert!((f.range[i] as f64 - r).abs() < 5e-5 * r, "range[{px},{py}] {} vs {r}", f.range[i]);
            let xd = ((px as f64 + 0.5) - cfg.cx) / cfg.fx;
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
    cam.distortion = [-0.3, 0.08, 0.001, -0.002];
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
    cam.distortion = [-0.2, 0.05, 0.0, 0.0];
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
