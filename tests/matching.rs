//! Scan matching on simulated runs: ICP recovers the motion between two scans of the room,
//! the shipped mapping loop's scan-matched trajectory beats encoders only by the issue's
//! margin (on both engine paths, which fuse the same maps), the outputs are written and read
//! back, and bad input is refused clearly.

mod common;

use std::path::{Path, PathBuf};

use glam::{DAffine3, DQuat, DVec3};
use rangesim::cast::Backend;
use rangesim::matching::icp::{self, IcpParams, Metric};
use rangesim::matching::run::{affine, RunInfo};
use rangesim::matching::{match_run, track::Mode, MatchOptions};
use rangesim::render::{self, RenderOptions};

fn scenes() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes")
}

/// Renders `text` (a scene file whose mesh paths are absolute) natively into `out`; returns
/// the run's folder.
fn render_text(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    let cfg = rangesim::config::load(&path).unwrap_or_else(|e| panic!("{e}"));
    render::render(&cfg, &RenderOptions { quiet: true, ..RenderOptions::new(dir.join("out"), Backend::Cpu) })
        .unwrap_or_else(|e| panic!("{e}"));
    dir.join("out").join(name)
}

/// The room with a SICK LMS 200 (its noise and 1 cm resolution on) at two poses, at rest at
/// each (no motion within a scan).
fn two_room_scans(dir: &Path) -> PathBuf {
    let glb = scenes().join("room.glb");
    let text = format!(
        "name = \"pair\"\n[[mesh]]\npath = {glb:?}\nup = \"y\"\n\n\
         [[sensor]]\nname = \"planar\"\nkind = \"lidar\"\npreset = \"sick_lms200\"\ntranslation = [0.1, 0.0, 0.3]\n\n\
         [trajectory]\nrate_hz = 1.0\n\
         [[trajectory.keyframe]]\nt = 0.0\ntranslation = [1.6, 1.5, 0.0]\nrotation_deg = [0.0, 0.0, 20.0]\n\
         [[trajectory.keyframe]]\nt = 0.1\ntranslation = [1.6, 1.5, 0.0]\nrotation_deg = [0.0, 0.0, 20.0]\n\
         [[trajectory.keyframe]]\nt = 0.9\ntranslation = [1.85, 1.62, 0.0]\nrotation_deg = [0.0, 0.0, 27.0]\n\
         [run]\nframes = 2\n"
    );
    render_text(dir, "pair", &text)
}

/// Rotation angle (degrees) and translation (m) of `a⁻¹ b`.
fn difference(a: DAffine3, b: DAffine3) -> (f64, f64) {
    let d = a.inverse() * b;
    let (_, q, t) = d.to_scale_rotation_translation();
    (q.angle_between(DQuat::IDENTITY).to_degrees(), t.length())
}

/// ICP (trimmed to the best 80 % of its correspondences) recovers the true motion between two
/// noisy scans of the room to 5 mm and 0.1° point to line (0.2° point to point), from the
/// identity (0.28 m and 7° off) and from 20 cm and 10° off the truth; from 2 m and 90° off it
/// reports a failure rather than a wrong pose.
#[test]
fn icp_recovers_the_motion_between_two_room_scans() {
    let dir = tempfile::tempdir().unwrap();
    let run = two_room_scans(dir.path());
    let info = RunInfo::read(&run).unwrap();
    let mount = affine(&info.sensors[0].mount);
    let (s0, s1) = (affine(&info.rig[0]) * mount, affine(&info.rig[1]) * mount);
    let truth = s0.inverse() * s1;
    let (target, source) = (info.scan("planar", 0).unwrap().0, info.scan("planar", 1).unwrap().0);
    assert!(source.len() > 300, "{} returns", source.len());
    let off =
        DAffine3::from_rotation_translation(DQuat::from_rotation_z(10f64.to_radians()), DVec3::new(0.16, -0.12, 0.0));
    for metric in [Metric::PointToPlane, Metric::PointToPoint] {
        // Trimmed: the worst fifth of the correspondences (what one pose sees and the other
        // does not) are left out; point to point converges slowly along walls: 100 steps.
        let p = IcpParams {
            metric,
            planar: true,
            max_correspondence_m: 0.5,
            trim: 0.8,
            max_iterations: 100,
            ..IcpParams::default()
        };
        let t = icp::Target::new(&target, &p).unwrap();
        for init in [DAffine3::IDENTITY, truth * off] {
            let m = icp::align(&t, &source, init, &p).unwrap_or_else(|f| panic!("{metric:?}: {f}"));
            let (deg, m_err) = difference(truth, m.pose);
            eprintln!("{metric:?}: {m_err} m, {deg}°, {} iterations", m.iterations);
            // Point to point matches samples, not surfaces: the two scans' different sampling of
            // the walls biases it, so it is held to 5 mm and 0.2°.
            let max_deg = if metric == Metric::PointToPlane { 0.1 } else { 0.2 };
            assert!(m_err <= 0.005 && deg <= max_deg, "{metric:?} from {init:?}: {m_err} m, {deg}°");
            assert!(m.fitness > 0.9, "{metric:?}: fitness {}", m.fitness);
        }
        let far =
            DAffine3::from_rotation_translation(DQuat::from_rotation_z(90f64.to_radians()), DVec3::new(2.0, 0.0, 0.0));
        let p = IcpParams { max_correspondence_m: 0.2, ..p };
        let t = icp::Target::new(&target, &p).unwrap();
        match icp::align(&t, &source, truth * far, &p) {
            Err(f) => assert!(!f.to_string().is_empty()),
            Ok(m) => {
                let (deg, m_err) = difference(truth, m.pose);
                panic!("{metric:?} from far off returned a pose {m_err} m and {deg}° off, fitness {}", m.fitness);
            }
        }
    }
}

/// The shipped scan-matching loop (scenes/room_matching.toml: the room, a planar lidar and
/// the TurtleBot3 odometry), rendered natively.
fn mapping_loop(dir: &Path) -> PathBuf {
    let cfg = rangesim::config::load(&scenes().join("room_matching.toml")).unwrap_or_else(|e| panic!("{e}"));
    render::render(&cfg, &RenderOptions { quiet: true, ..RenderOptions::new(dir.join("out"), Backend::Cpu) })
        .unwrap_or_else(|e| panic!("{e}"));
    dir.join("out").join("room_matching")
}

/// On the shipped loop, scan matching seeded by the odometry keeps the trajectory: its aligned
/// ATE is at least 5 times smaller than the encoders-only one; the files are written (the TUM
/// trajectories read back, a picture, the lines against the walls: split and merge finds the
/// room's walls within 2 cm and 1° of the truth in most scans); the maps fused natively and on
/// the GPU score the same, and the scan-matched map is closer to the truth than the
/// encoders-only one.
#[test]
fn shipped_loop_scan_matching_beats_encoders_only() {
    let dir = tempfile::tempdir().unwrap();
    let run = mapping_loop(dir.path());
    let opts = MatchOptions { lidar: "planar".into(), odometry: Some("odom".into()), ..Default::default() };
    let cpu = match_run(common::engine(Backend::Cpu), &run, &opts).unwrap_or_else(|e| panic!("{e}"));
    let odo = cpu.odometry_errors.as_ref().unwrap();
    let (e_odo, e_icp) = (odo.ate_aligned.rmse, cpu.icp_errors.ate_aligned.rmse);
    eprintln!("ATE encoders only {e_odo:.4} m, scan matching {e_icp:.4} m ({:.1}×)", e_odo / e_icp);
    assert!(e_odo > 0.02, "the odometry should drift visibly: ATE {e_odo} m");
    assert!(e_odo >= 5.0 * e_icp, "ICP's ATE {e_icp} m is not 5× below encoders only {e_odo} m");
    assert_eq!(cpu.steps.iter().filter(|s| s.failure.is_some()).count(), 0, "a match failed: {:?}", cpu.steps);

    let out = run.join("match");
    for f in [
        "trajectory_truth.txt",
        "trajectory_odometry.txt",
        "trajectory_icp.txt",
        "metrics.json",
        "matches.csv",
        "lines.csv",
        "maps.png",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let icp = rangesim::pose::Trajectory::read_tum(&out.join("trajectory_icp.txt")).unwrap();
    assert_eq!(icp.keyframes.len(), cpu.icp.poses.len());
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert!((metrics["icp"]["ate_aligned"]["rmse"].as_f64().unwrap() - e_icp).abs() < 1e-12);
    let png = image::open(out.join("maps.png")).unwrap();
    assert!(png.width() > 3 * 200, "three panels side by side: {} px", png.width());

    // The walls: split and merge's lines against the true walls.
    let csv = std::fs::read_to_string(out.join("lines.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (method, dist, angle, points) = (col("method"), col("wall_distance_m"), col("wall_angle_deg"), col("points"));
    let long: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|r| r[method] == "split_merge" && r[points].parse::<usize>().unwrap() >= 30)
        .collect();
    assert!(long.len() > 200, "{} long split-and-merge lines", long.len());
    let good = long
        .iter()
        .filter(|r| r[dist].parse::<f64>().unwrap() <= 0.02 && r[angle].parse::<f64>().unwrap() <= 1.0)
        .count();
    assert!(good as f64 >= 0.9 * long.len() as f64, "{good} of {} long lines within 2 cm and 1° of a wall", long.len());

    // Without an odometry, scan to scan seeded by the last motion, the loop still holds.
    let alone = MatchOptions { odometry: None, mode: Mode::ScanToScan, ..opts.clone() };
    let blind = match_run(common::engine(Backend::Cpu), &run, &alone).unwrap_or_else(|e| panic!("{e}"));
    let e_blind = blind.icp_errors.ate_aligned.rmse;
    eprintln!("ATE scan to scan without odometry {e_blind:.4} m");
    assert!(e_blind < e_odo / 2.0, "scan to scan alone: ATE {e_blind} m against encoders only {e_odo} m");

    // Both engine paths fuse the same maps.
    let gpu = match_run(common::engine(Backend::Gpu), &run, &opts).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(cpu.metrics["maps"], gpu.metrics["maps"], "the maps differ between the engine paths");
    let score = |name: &str, key: &str| cpu.metrics["maps"][name][key].as_f64().unwrap();
    assert!(
        score("scan matching (ICP)", "precision_within_1") > score("encoders only", "precision_within_1"),
        "{}",
        cpu.metrics["maps"]
    );
}

/// Bad input is refused, naming what is wrong: a lidar or odometry the run lacks, a missing
/// run, a scan with too few returns, a run too short.
#[test]
fn bad_input_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let run = two_room_scans(dir.path());
    let engine = common::engine(Backend::Cpu);
    let ask = |lidar: &str, odometry: Option<&str>| {
        let opts = MatchOptions {
            lidar: lidar.into(),
            odometry: odometry.map(Into::into),
            mode: Mode::ScanToScan,
            ..Default::default()
        };
        match_run(engine, &run, &opts).err().map(|e| e.to_string()).unwrap_or_default()
    };
    let e = ask("front", None);
    assert!(e.contains("--lidar") && e.contains("\"front\"") && e.contains("planar"), "{e}");
    let e = ask("planar", Some("odom"));
    assert!(e.contains("--odometry") && e.contains("\"odom\""), "{e}");
    let e =
        match_run(engine, &dir.path().join("nowhere"), &MatchOptions { lidar: "planar".into(), ..Default::default() })
            .err()
            .unwrap()
            .to_string();
    assert!(e.contains("manifest.json"), "{e}");
    // A scene file that is not there.
    let opts =
        MatchOptions { lidar: "planar".into(), scene: Some(dir.path().join("nowhere.toml")), ..Default::default() };
    let e = match_run(engine, &run, &opts).err().unwrap().to_string();
    assert!(e.contains("nowhere.toml"), "{e}");
    // A scan with too few returns.
    let pcd = run.join("planar").join("000001.pcd");
    let bytes = std::fs::read(&pcd).unwrap();
    let points = rangesim::output::pointcloud::decode_pcd(&pcd, &bytes).unwrap();
    std::fs::write(&pcd, rangesim::output::pointcloud::encode_pcd(&points[..5])).unwrap();
    let e = ask("planar", None);
    assert!(e.contains("000001.pcd") && e.contains("too few points"), "{e}");
    // Two frames are too few.
    std::fs::write(&pcd, rangesim::output::pointcloud::encode_pcd(&points)).unwrap();
    let e = ask("planar", None);
    assert!(e.contains("manifest.json") && e.contains("at least 3"), "{e}");
}
