//! The lidar's ground truth per point: the class and instance of the surface each return came
//! from, and that surface point's velocity relative to the sensor with its radial part, on both
//! paths, against the geometry and the trajectory worked out independently of the code.

mod common;

use common::*;
use glam::{DVec3, Vec3};
use rangesim::pose::{Pose, Trajectory};
use rangesim::product::Point;
use rangesim::scene::Scene;
use rangesim::sensor::lidar::{LidarConfig, PatternSpec};

/// A closed box room, 10 × 8 × 2 m around the origin, each face its own object with its own
/// class: floor road (40), ceiling other-structure (52), walls building (50), fence (51),
/// vegetation (70), terrain (72).
const CLASSES: [u16; 6] = [40, 52, 50, 51, 70, 72];

/// The faces as (axis, coordinate): the plane each object lies in.
const FACES: [(usize, f64); 6] = [(2, 0.0), (2, 2.0), (0, 5.0), (0, -5.0), (1, 4.0), (1, -4.0)];

fn room() -> Scene {
    let (x, y, z) = (Vec3::X, Vec3::Y, Vec3::Z);
    let quads = [
        quad(Vec3::new(0.0, 0.0, 0.0), 5.0 * x, 4.0 * y),
        quad(Vec3::new(0.0, 0.0, 2.0), 5.0 * x, 4.0 * y),
        quad(Vec3::new(5.0, 0.0, 1.0), 4.0 * y, 1.0 * z),
        quad(Vec3::new(-5.0, 0.0, 1.0), 4.0 * y, 1.0 * z),
        quad(Vec3::new(0.0, 4.0, 1.0), 5.0 * x, 1.0 * z),
        quad(Vec3::new(0.0, -4.0, 1.0), 5.0 * x, 1.0 * z),
    ];
    let triangles: Vec<[Vec3; 3]> = quads.iter().flatten().copied().collect();
    let n = triangles.len();
    let mut scene = Scene {
        triangles,
        material: vec![0; n],
        object: (0..n as u32).map(|i| i / 2).collect(),
        materials: vec![material("paint", 0.6)],
        ..Default::default()
    };
    scene.labels.object_class = CLASSES.to_vec();
    scene
}

/// A VLP-16 at 2° steps with one sub-ray, no noise and no quantisation: a point is exactly
/// where its beam met the surface.
fn lidar() -> LidarConfig {
    let mut c = LidarConfig::vlp16();
    if let PatternSpec::Rotating { step_deg, .. } = &mut c.pattern {
        *step_deg = 2.0;
    }
    c.subrays = 1;
    c.range_noise_m = 0.0;
    c.range_resolution_m = 0.0;
    c
}

/// The sensor's world pose at a point's firing time (rig at `t`, composed with `mount`).
fn sensor_at(traj: &Trajectory, mount: &Pose, t: f64) -> Pose {
    traj.pose_at(t).compose(mount)
}

fn world_point(traj: &Trajectory, mount: &Pose, p: &Point) -> DVec3 {
    sensor_at(traj, mount, p.time as f64).transform_point(DVec3::new(p.x as f64, p.y as f64, p.z as f64))
}

/// Every point's label and instance are those of the face it lies on (found from its world
/// position: within 1 cm of one face's plane), on both paths; every face is seen.
#[test]
fn every_point_is_labelled_with_the_face_it_hit() {
    let mount = Pose::from_rpy([0.2, -0.1, 1.1], [0.0, 0.0, 0.3]);
    let traj = still(Pose::from_rpy([0.5, 0.5, 0.0], [0.0, 0.0, 0.4]));
    for backend in PATHS {
        let w = world_of(room(), backend);
        let scan = scan_lidar(&w, &lidar(), &traj, mount, 3);
        assert!(scan.points.len() > 2000, "{backend:?}: {} points", scan.points.len());
        let mut seen = [0usize; 6];
        for p in &scan.points {
            let q = world_point(&traj, &mount, p);
            let on: Vec<usize> = (0..6).filter(|&f| (q[FACES[f].0] - FACES[f].1).abs() < 0.01).collect();
            if on.len() != 1 {
                continue; // a corner: two faces within 1 cm
            }
            let f = on[0];
            assert_eq!(
                (p.label, p.instance),
                (CLASSES[f], f as u16 + 1),
                "{backend:?}: point {p:?} at {q} on face {f}"
            );
            seen[f] += 1;
        }
        assert!(seen.iter().all(|&n| n > 20), "{backend:?}: points per face {seen:?}");
    }
}

/// Velocities of the static room relative to a moving, turning sensor. While the rig drives
/// straight at 2 m/s along x (no turn), a point in direction d (sensor frame, mounted without
/// rotation) moves at −2·x̂ and its radial velocity is −2·d_x, by hand. While it also turns at
/// 0.4 rad/s with the sensor mounted off-centre and yawed, each point's velocity equals the
/// derivative of the fixed world point's sensor-frame position (central differences over the
/// trajectory), and the radial velocity its projection on the beam. The scan (0 to 0.1 s) lies
/// inside one segment of each trajectory.
#[test]
fn velocities_are_the_derivative_of_the_static_world_in_the_sensor_frame() {
    let straight = Trajectory::new(vec![
        (-1.0, Pose::from_rpy([-2.0, 0.0, 0.0], [0.0; 3])),
        (1.0, Pose::from_rpy([2.0, 0.0, 0.0], [0.0; 3])),
    ]);
    let turning = Trajectory::new(vec![
        (-1.0, Pose::from_rpy([-1.0, -0.5, 0.0], [0.0, 0.0, -0.2])),
        (1.0, Pose::from_rpy([2.0, 1.0, 0.2], [0.0, 0.0, 0.6])),
    ]);
    let up = Pose::from_rpy([0.0, 0.0, 1.0], [0.0; 3]);
    let offset = Pose::from_rpy([0.3, 0.2, 0.9], [0.0, 0.05, 0.7]);
    for backend in PATHS {
        let w = world_of(room(), backend);
        for (traj, mount, by_hand) in [(&straight, up, true), (&turning, offset, false)] {
            let scan = scan_lidar(&w, &lidar(), traj, mount, 3);
            assert!(scan.points.len() > 2000, "{backend:?}");
            let mut worst = 0.0f64;
            for p in &scan.points {
                let q = DVec3::new(p.x as f64, p.y as f64, p.z as f64);
                let v = DVec3::new(p.velocity[0] as f64, p.velocity[1] as f64, p.velocity[2] as f64);
                let want = if by_hand {
                    DVec3::new(-2.0, 0.0, 0.0)
                } else {
                    let pw = world_point(traj, &mount, p);
                    let (t, h) = (p.time as f64, 1e-5);
                    let at = |t: f64| sensor_at(traj, &mount, t).inverse().transform_point(pw);
                    (at(t + h) - at(t - h)) / (2.0 * h)
                };
                worst = worst.max((v - want).length());
                let radial = want.dot(q.normalize());
                assert!((p.radial_velocity as f64 - radial).abs() < 1e-5, "{backend:?}: {p:?} radial vs {radial}");
            }
            // f32 points and velocities (a few 1e-7 m/s), the numeric derivative in f64.
            assert!(worst < 1e-5, "{backend:?} by hand {by_hand}: worst velocity error {worst} m/s");
        }
    }
}
