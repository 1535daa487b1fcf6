//! The rig driven pose by pose (what Python's `render_at` and `set_object_pose` do), on both
//! paths: a frame captured at the trajectory's own pose, time and velocity equals the frame
//! captured along the trajectory, byte for byte, natively and on the device (lavapipe); an
//! object the caller places is where it was put and moves as it was told.

mod common;

use std::path::Path;

use glam::DVec3;
use rangesim::cast::Backend;
use rangesim::config::RunConfig;
use rangesim::pose::{Pose, Trajectory, Twist};
use rangesim::product::point::Point;
use rangesim::product::{CloudFormat, Product};
use rangesim::render;
use rangesim::rig::{FrameAt, Rig, RigFrame};
use rangesim::scene::motion::Motion;

/// A walker on a floor of the room, a VLP-16 and a small camera on a rig that drives and turns.
const SCENE: &str = r#"
[[mesh]]
path = "room.glb"
[[object]]
name = "walker"
path = "pedestrian.obj"
up = "z"
class = "person"
translation = [3.0, 2.0, 0.0]
[[sensor]]
name = "top"
kind = "lidar"
preset = "vlp16"
subrays = 1
translation = [0.0, 0.0, 1.0]
[[sensor]]
name = "cam"
kind = "camera"
width = 32
height = 24
translation = [0.0, 0.0, 1.0]
[trajectory]
rate_hz = 10.0
[[trajectory.keyframe]]
t = 0.0
translation = [0.8, 0.8, 0.0]
[[trajectory.keyframe]]
t = 0.3
translation = [1.1, 0.9, 0.0]
rotation_deg = [0.0, 0.0, 10.0]
[run]
frames = 3
seed = 5
"#;

fn config() -> RunConfig {
    rangesim::config::from_str(SCENE, Path::new("<string>"), Path::new("scenes")).unwrap()
}

fn rig(cfg: &RunConfig, backend: Backend) -> Rig<'static> {
    Rig::placeable(common::engine(backend), cfg, render::load_scene(cfg).unwrap(), backend).unwrap()
}

/// Every product's file suffix and bytes (as encoded for its file), the flow left out.
fn encoded(frame: &RigFrame) -> Vec<(usize, String, Vec<u8>)> {
    let mut out: Vec<_> = frame
        .products
        .iter()
        .filter(|(_, p)| p.file_suffix() != "_flow.exr")
        .map(|(k, p)| {
            let suffix = p.file_suffix();
            let bytes = rangesim::output::encode_product(Path::new(&suffix), p).unwrap();
            (*k, suffix, bytes)
        })
        .collect();
    out.sort();
    out
}

fn points(frame: &RigFrame) -> Vec<Point> {
    frame
        .products
        .iter()
        .find_map(|(_, p)| match p {
            Product::Cloud { format: CloudFormat::Ply, points } => Some(points.to_vec()),
            _ => None,
        })
        .expect("the lidar's points")
}

#[test]
fn a_frame_at_the_trajectorys_pose_equals_the_trajectorys_frame_on_both_paths() {
    let cfg = config();
    for backend in [Backend::Cpu, Backend::Gpu] {
        let (mut along, mut driven) = (rig(&cfg, backend), rig(&cfg, backend));
        let mut path = Trajectory::default();
        for i in 0..cfg.frames {
            let t = cfg.frame_time(i);
            let want = along.capture(&cfg, i, cfg.seed, false).unwrap();
            path.step(t, cfg.trajectory.pose_at(t), Some(cfg.trajectory.twist_at(t))).unwrap();
            let at = FrameAt { index: i, time_s: t, trajectory: &path };
            let got = driven.capture_at(&cfg, &at, cfg.seed, false, None).unwrap();
            assert_eq!(encoded(&want), encoded(&got), "{backend:?} frame {i}");
            assert_eq!(want.objects, got.objects, "{backend:?} frame {i}");
        }
    }
}

#[test]
fn an_object_placed_by_the_caller_is_there_and_moves_on_both_paths() {
    let cfg = config();
    let still = Trajectory::new(vec![(0.0, Pose::from_rpy([0.8, 0.8, 0.0], [0.0; 3]))]);
    let mut seen = Vec::new();
    for backend in [Backend::Cpu, Backend::Gpu] {
        let mut rig = rig(&cfg, backend);
        let at = |index, time_s| FrameAt { index, time_s, trajectory: &still };
        let before = points(&rig.capture_at(&cfg, &at(0, 0.0), 1, false, None).unwrap());
        let on = |p: &[Point]| p.iter().filter(|p| p.instance == 2).map(|p| p.y as f64).collect::<Vec<_>>();
        assert!(on(&before).len() > 20, "{backend:?}: the walker is in view");
        let v = DVec3::new(0.0, 1.0, 0.0);
        let pose = Pose::from_rpy([3.0, 2.5, 0.0], [0.0; 3]);
        let twist = Twist { linear: v, angular: DVec3::ZERO };
        rig.set_object_motion("walker", Motion::Path(Trajectory { keyframes: vec![(0.1, pose)], then: twist }))
            .unwrap();
        let frame = rig.capture_at(&cfg, &at(1, 0.1), 1, false, None).unwrap();
        let after = points(&frame);
        let shift = |y: &[f64]| y.iter().sum::<f64>() / y.len() as f64;
        let moved = shift(&on(&after)) - shift(&on(&before));
        assert!((moved - 0.5).abs() < 0.1, "{backend:?}: the walker's points moved {moved} m along y");
        for p in after.iter().filter(|p| p.instance == 2) {
            let dv = DVec3::from(p.velocity.map(f64::from)) - v;
            assert!(dv.length() < 1e-4, "{backend:?}: {:?}", p.velocity);
        }
        let box_y = frame.objects.as_ref().unwrap()["objects"][0]["box"]["centre"][1].as_f64().unwrap();
        assert_eq!(box_y, 2.5);
        assert!(rig.set_object_motion("car", Motion::Still(pose)).unwrap_err().to_string().contains("\"walker\""));
        seen.push(after);
    }
    // The walker's points agree across the paths (the casts differ in the last bits only).
    let walker = |p: &[Point]| p.iter().filter(|p| p.instance == 2).copied().collect::<Vec<_>>();
    let (cpu, gpu) = (walker(&seen[0]), walker(&seen[1]));
    assert_eq!(cpu.len(), gpu.len());
    for (a, b) in cpu.iter().zip(&gpu) {
        let d = (a.x - b.x).abs().max((a.y - b.y).abs()).max((a.z - b.z).abs());
        assert!(d < 1e-3 && a.ring == b.ring, "{a:?} vs {b:?}");
    }
}
