//! A rolling shutter exposes each image row at its own time: row r of a frame at t is what a
//! global-shutter camera sees at t + r·T/height, from the rig's pose then and with the moving
//! objects where they are then. A panning camera before a static pole and a box driving at
//! 10 m/s, on both paths: chosen rows of the rolling frame equal global frames rendered at
//! their rows' times, and the pole slants across the image by the pan over the readout.

mod common;

use common::*;
use glam::{DVec3, Vec3};
use rangesim::cast::Caster;
use rangesim::pose::{Pose, Trajectory, Twist};
use rangesim::scene::motion::Motion;
use rangesim::scene::{Scene, SceneObject};
use rangesim::sensor::camera::{Camera, CameraConfig, CameraFrame};

const READOUT_S: f64 = 0.03;
const YAW_RATE: f64 = 2.0;

/// A wall 6 m ahead, a thin pole 4 m ahead, and a 0.6 m box 3 m ahead driving along +y.
fn scene() -> Scene {
    let (x, y, z) = (Vec3::X, Vec3::Y, Vec3::Z);
    let mut tris: Vec<[Vec3; 3]> = quad(Vec3::new(6.0, 0.0, 0.0), 10.0 * y, 3.0 * z).to_vec();
    for q in [
        quad(Vec3::new(3.95, 0.0, 0.0), 0.05 * y, 3.0 * z),
        quad(Vec3::new(4.0, -0.05, 0.0), 0.05 * x, 3.0 * z),
        quad(Vec3::new(4.0, 0.05, 0.0), 0.05 * x, 3.0 * z),
    ] {
        tris.extend(q);
    }
    let h = 0.3;
    let local: Vec<[Vec3; 3]> = [
        quad(-h * x, h * y, h * z),
        quad(h * x, h * y, h * z),
        quad(-h * y, h * x, h * z),
        quad(h * y, h * x, h * z),
        quad(-h * z, h * x, h * y),
        quad(h * z, h * x, h * y),
    ]
    .into_iter()
    .flatten()
    .collect();
    let start = Pose::from_rpy([3.0, -1.0, -0.5], [0.0; 3]);
    let first = tris.len();
    tris.extend(local.iter().map(|t| t.map(|p| p + start.translation.as_vec3())));
    let n = tris.len();
    let mut s = Scene { triangles: tris, materials: vec![material("paint", 0.6)], ..Default::default() };
    s.material = vec![0; n];
    s.object = (0..n)
        .map(|i| {
            if i < 2 {
                0
            } else if i < first {
                1
            } else {
                2
            }
        })
        .collect();
    s.labels.object_class = vec![50, 80, 10];
    s.objects.push(SceneObject {
        name: "car".into(),
        entry: 2,
        range: first..n,
        local,
        motion: Motion::Constant { start, twist: Twist { linear: DVec3::new(0.0, 10.0, 0.0), angular: DVec3::ZERO } },
        driven: false,
    });
    s
}

/// The rig turning about z at YAW_RATE from t = 0.
fn panning() -> Trajectory {
    Trajectory::new(vec![(0.0, Pose::IDENTITY), (1.0, Pose::from_rpy([0.0; 3], [0.0, 0.0, YAW_RATE]))])
}

/// One frame of `cfg` at scene time `t` (objects swept over 0.1 s from `t`).
fn frame(w: &mut World, cfg: &CameraConfig, t: f64, traj: &Trajectory) -> CameraFrame {
    let backend = match w.engine {
        rangesim::engine::Engine::Gpu(_) => rangesim::cast::Backend::Gpu,
        _ => rangesim::cast::Backend::Cpu,
    };
    let mut scene = w.scene.clone();
    scene.place_at(t);
    w.caster = Caster::for_scene(w.engine.gpu(), &scene, t, 0.1, backend).expect("caster");
    let mut ctx = frame_ctx(w, traj.pose_at(t), traj);
    ctx.time_s = t;
    Camera::new(w.engine, cfg.clone()).render(&ctx).expect("render")
}

#[test]
fn each_row_is_the_global_frame_at_its_time() {
    let traj = panning();
    let global = CameraConfig::from_hfov(128, 96, 90.0);
    let rolling = CameraConfig { rolling_shutter_s: READOUT_S, ..global.clone() };
    let (width, height) = (128usize, 96usize);
    for backend in PATHS {
        let mut w = world_of(scene(), backend);
        let roll = frame(&mut w, &rolling, 0.0, &traj);
        for row in [0usize, 31, 60, 95] {
            let t = row as f64 * READOUT_S / height as f64;
            let want = frame(&mut w, &global, t, &traj);
            let span = row * width..(row + 1) * width;
            for (i, (a, b)) in roll.depth[span.clone()].iter().zip(&want.depth[span.clone()]).enumerate() {
                let same = (a.is_nan() && b.is_nan()) || (a - b).abs() <= 1e-4 * b.abs().max(1.0);
                assert!(same, "{backend:?} row {row} col {i}: rolling {a} against global at {t} s {b}");
            }
            assert_eq!(roll.object[span.clone()], want.object[span], "{backend:?} row {row}: what each pixel sees");
        }
        // The pole (instance 2) slants: its column at the last row is the pan's
        // fx·tan(ω·T·95/96) ≈ 3.8 px right of the first row's.
        let column = |f: &CameraFrame, row: usize| {
            let cols: Vec<f64> = (0..width).filter(|&x| f.object[row * width + x] == 2).map(|x| x as f64).collect();
            cols.iter().sum::<f64>() / cols.len().max(1) as f64
        };
        let fx = 64.0;
        let want = fx * (YAW_RATE * READOUT_S * 95.0 / 96.0).tan();
        let got = column(&roll, 95) - column(&roll, 0);
        assert!((got - want).abs() < 0.75, "{backend:?}: the pole moves {got} px over the frame, want {want}");
        let still = frame(&mut w, &global, 0.0, &traj);
        assert!((column(&still, 95) - column(&still, 0)).abs() < 0.5, "{backend:?}: a global shutter keeps it upright");
    }
}

/// The rolling shutter's passes (each row's pose in the ray and image passes) against their
/// twins, on the checked engine.
#[test]
fn rolling_rows_pin_the_passes_to_their_twins() {
    let (mut w, check) = checked_world_of(scene());
    let rolling = CameraConfig { rolling_shutter_s: READOUT_S, ..CameraConfig::from_hfov(128, 96, 90.0) };
    let f = frame(&mut w, &rolling, 0.0, &panning());
    assert!(f.object.contains(&3), "the car is in view");
    assert_twins(check, &[("rangesim.camera.rays", 1e-6, 1e-5, 0), ("rangesim.camera.image", 1e-6, 1e-5, 0)]);
}
