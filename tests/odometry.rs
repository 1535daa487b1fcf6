//! Wheel encoders and odometry (`kind = "odometry"`): without noise the odometry equals the
//! truth within what the tick quantisation allows, on a straight line, a circle and a figure
//! eight (the last two read from TUM files); with noise the end pose's spread over many seeds
//! matches the covariance the model predicts; systematic errors drift as computed by hand;
//! sideways motion warns; and the files and bag of a render hold it.

use std::f64::consts::{PI, TAU};
use std::path::{Path, PathBuf};

use glam::DVec3;
use rangesim::pose::{Pose, Trajectory};
use rangesim::sensor::odometry::{Counting, OdomFrame, Odometry, OdometryConfig, Planar};
use rangesim::sensor::plugin::SensorConfig;

/// A base with no noise (α = 0) and the generic wheels: r = 5 cm, track 0.3 m, 1024 lines.
fn exact() -> OdometryConfig {
    OdometryConfig { alpha: [0.0; 4], ..OdometryConfig::generic() }
}

/// Frames 0..=n at `rate_hz` from t = 0 along `traj`.
fn run(cfg: &OdometryConfig, traj: &Trajectory, rate_hz: f64, n: u32, seed: u64) -> Vec<OdomFrame> {
    let mut odo = Odometry::new(cfg.clone());
    (0..=n).map(|i| odo.step(traj, i, i as f64 / rate_hz, seed, 0)).collect()
}

/// Writes `poses` (t, x, y, yaw) as a TUM file and reads it back as the trajectory.
fn tum(dir: &Path, name: &str, poses: impl Iterator<Item = (f64, f64, f64, f64)>) -> Trajectory {
    let mut text = String::from("# t tx ty tz qx qy qz qw\n");
    for (t, x, y, yaw) in poses {
        let q = Pose::from_rpy([x, y, 0.0], [0.0, 0.0, yaw]).quat_xyzw();
        text.push_str(&format!("{t:.4} {x:.9} {y:.9} 0 {:.12} {:.12} {:.12} {:.12}\n", q[0], q[1], q[2], q[3]));
    }
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    Trajectory::read_tum(&path).unwrap()
}

/// A circle of radius 1 m about (0, 1) at 0.5 m/s, counter-clockwise, one lap (4π s), the
/// base facing its way; keyframes at 100 Hz.
fn circle(dir: &Path) -> Trajectory {
    let w = 0.5;
    tum(
        dir,
        "circle.txt",
        (0..=1257).map(|k| {
            let t = k as f64 / 100.0;
            let a = w * t;
            (t, a.sin(), 1.0 - a.cos(), a)
        }),
    )
}

/// A figure eight (lemniscate of Gerono, x = 2 sin ωt, y = sin ωt cos ωt · 2, ω = 2π/20 s),
/// the base facing along its velocity; keyframes at 100 Hz over one 20 s lap.
fn eight(dir: &Path) -> Trajectory {
    let w = TAU / 20.0;
    let mut yaw_prev = 0.0f64;
    tum(
        dir,
        "eight.txt",
        (0..=2000).map(move |k| {
            let t = k as f64 / 100.0;
            let (x, y) = (2.0 * (w * t).sin(), (2.0 * w * t).sin());
            let (vx, vy) = (2.0 * w * (w * t).cos(), 2.0 * w * (2.0 * w * t).cos());
            let mut yaw = vy.atan2(vx);
            while yaw - yaw_prev > PI {
                yaw -= TAU;
            }
            while yaw - yaw_prev < -PI {
                yaw += TAU;
            }
            yaw_prev = yaw;
            (t, x, y, yaw)
        }),
    )
}

/// The largest position and heading error of the odometry against the truth over the frames,
/// and the path length driven.
fn errors(frames: &[OdomFrame], traj: &Trajectory) -> (f64, f64, f64) {
    let (mut dp, mut dth, mut length) = (0.0f64, 0.0f64, 0.0);
    let mut last = traj.pose_at(frames[0].time_s).translation;
    for f in frames {
        let truth = traj.pose_at(f.time_s);
        dp = dp.max((f.world.translation - truth.translation).truncate().length());
        let (a, b) = (Planar::of(&f.world).theta, Planar::of(&truth).theta);
        dth = dth.max((a - b + PI).rem_euclid(TAU) - PI);
        length += (truth.translation - last).length();
        last = truth.translation;
    }
    (dp, dth.abs(), length)
}

/// Without noise the odometry is the truth up to the counts: each wheel's travel so far is
/// known to one count m = 2π·r/(4·lines) = 76.7 µm, so the heading, (s_r − s_l)/b summed over
/// the frames, is within m/b = 0.26 mrad at every frame (the sums telescope), and the position
/// within the heading error integrated over the path plus a few counts: L·m/b + 4·m. Measured
/// on the three paths (printed): well inside.
#[test]
fn noise_free_odometry_equals_the_truth_within_the_ticks() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = exact();
    let m = cfg.metres_per_count();
    assert!((m - TAU * 0.05 / 4096.0).abs() < 1e-15);
    let line = Trajectory::new(vec![
        (0.0, Pose::from_rpy([0.0, 0.0, 0.0], [0.0, 0.0, 0.5])),
        (10.0, Pose::from_rpy([5.0 * 0.5f64.cos(), 5.0 * 0.5f64.sin(), 0.0], [0.0, 0.0, 0.5])),
    ]);
    for (name, traj, frames) in
        [("line", line, 100), ("circle", circle(dir.path()), 125), ("eight", eight(dir.path()), 200)]
    {
        assert!(cfg.sideways(&traj, 0.0, frames as f64 / 10.0, 10.0).is_empty(), "{name} is drivable");
        let out = run(&cfg, &traj, 10.0, frames, 1);
        let (dp, dth, length) = errors(&out, &traj);
        let (p_bound, th_bound) = (length * m / cfg.track_width_m + 4.0 * m, m / cfg.track_width_m * 1.0001);
        eprintln!("{name}: {length:.3} m driven, max |Δp| {dp:.2e} m (bound {p_bound:.2e}), max |Δθ| {dth:.2e} rad (bound {th_bound:.2e})");
        assert!(dp <= p_bound, "{name}: position error {dp} beyond {p_bound}");
        assert!(dth <= th_bound, "{name}: heading error {dth} beyond {th_bound}");
        // The counts are the wheels' travel: on the line both wheels drove 5 m, 5/m counts.
        if name == "line" {
            let want = (5.0 / m).floor() as i64;
            assert!(
                out.last().unwrap().ticks.iter().all(|&c| (c - want).abs() <= 1),
                "{:?} vs {want}",
                out.last().unwrap().ticks
            );
        }
        // Twice around the circle's heading: one lap turns by 2π, (s_r − s_l)/b.
        if name == "circle" {
            let t = out.last().unwrap().ticks;
            let turned = (t[1] - t[0]) as f64 * m / cfg.track_width_m;
            assert!((turned - 0.5 * 12.5).abs() < 2.0 * m / cfg.track_width_m, "turned {turned} rad");
        }
    }
}

/// Single-channel counting (1 count per line, 4× coarser) keeps the same bound with its own m.
#[test]
fn single_channel_counting_is_coarser_but_still_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = OdometryConfig { counting: Counting::Single, ..exact() };
    let m = cfg.metres_per_count();
    assert!((m - 4.0 * exact().metres_per_count()).abs() < 1e-15);
    let traj = circle(dir.path());
    let out = run(&cfg, &traj, 10.0, 125, 1);
    let (dp, dth, length) = errors(&out, &traj);
    assert!(dp <= length * m / cfg.track_width_m + 4.0 * m, "{dp}");
    assert!(dth <= m / cfg.track_width_m * 1.0001, "{dth}");
}

/// The end pose over 2000 seeds on the circle: its sample covariance against the model's
/// linearised one (the sensor's own, which is the same for every seed to first order). With
/// small α the model is linear enough; a sample variance of N draws has a standard error of
/// σ²·√(2/(N − 1)) (3.2 %), a correlation one of (1 − ρ²)/√N: allowed 4 of each.
#[test]
fn noisy_end_pose_spread_matches_the_predicted_covariance() {
    let dir = tempfile::tempdir().unwrap();
    let traj = circle(dir.path());
    let cfg = OdometryConfig { alpha: [2e-4, 5e-5, 5e-5, 1e-5], ..OdometryConfig::generic() };
    let n = 2000;
    let ends: Vec<OdomFrame> = (0..n).map(|seed| run(&cfg, &traj, 10.0, 125, seed).pop().unwrap()).collect();
    let predicted = ends[0].covariance;
    let xs: Vec<[f64; 3]> = ends.iter().map(|f| [f.pose.x, f.pose.y, f.pose.theta]).collect();
    let mean: Vec<f64> = (0..3).map(|k| xs.iter().map(|x| x[k]).sum::<f64>() / n as f64).collect();
    let cov = |a: usize, b: usize| xs.iter().map(|x| (x[a] - mean[a]) * (x[b] - mean[b])).sum::<f64>() / (n - 1) as f64;
    let se = (2.0 / (n - 1) as f64).sqrt();
    for k in 0..3 {
        let (s2, p2) = (cov(k, k), predicted[k][k]);
        eprintln!("var[{k}]: sample {s2:.4e}, predicted {p2:.4e} (ratio {:.3})", s2 / p2);
        assert!(p2 > 0.0 && (s2 / p2 - 1.0).abs() <= 4.0 * se, "variance {k}: sample {s2:e} vs predicted {p2:e}");
    }
    for (a, b) in [(0, 1), (0, 2), (1, 2)] {
        let r = cov(a, b) / (cov(a, a) * cov(b, b)).sqrt();
        let rp = predicted[a][b] / (predicted[a][a] * predicted[b][b]).sqrt();
        eprintln!("corr[{a}{b}]: sample {r:.3}, predicted {rp:.3}");
        assert!((r - rp).abs() <= 4.0 * (1.0 - rp * rp).max(0.05) / (n as f64).sqrt(), "corr {a}{b}: {r} vs {rp}");
    }
    // The draws are seeded: one seed twice is one path.
    assert_eq!(run(&cfg, &traj, 10.0, 125, 7), run(&cfg, &traj, 10.0, 125, 7));
}

/// Systematic drift by hand: a left wheel 1 % larger than nominal turns 1/1.01 as many lines per
/// metre, so after 5 m straight the odometry reads the left wheel at 5/1.01 m and turns left
/// (the right wheel seems to have gone farther) by (s_r − s_l)/b = 5·(1 − 1/1.01)/0.3 =
/// 0.16502 rad. A 2 % slip on both wheels reads 2 % too
/// far and no turn; an effective track 10 % wider turns the odometry 1/1.1 as far on the spot.
#[test]
fn systematic_errors_drift_as_computed() {
    let line = Trajectory::new(vec![(0.0, Pose::IDENTITY), (10.0, Pose::from_rpy([5.0, 0.0, 0.0], [0.0; 3]))]);
    let end = |cfg: OdometryConfig, traj: &Trajectory| run(&cfg, traj, 10.0, 100, 0).pop().unwrap();
    let f = end(OdometryConfig { radius_error: [0.01, 0.0], ..exact() }, &line);
    let want = 5.0 * (1.0 - 1.0 / 1.01) / 0.3;
    assert!((f.pose.theta - want).abs() < 1e-3, "heading {} vs {want}", f.pose.theta);
    let f = end(OdometryConfig { slip: [0.02, 0.02], ..exact() }, &line);
    assert!((f.pose.x - 5.1).abs() < 1e-3 && f.pose.theta.abs() < 1e-3, "{:?}", f.pose);
    let spin = Trajectory::new(vec![(0.0, Pose::IDENTITY), (10.0, Pose::from_rpy([0.0; 3], [0.0, 0.0, 2.0]))]);
    let f = end(OdometryConfig { track_error: 0.1, ..exact() }, &spin);
    assert!(
        (f.pose.theta - 2.0 * 1.1).abs() < 1e-3,
        "wider track: the wheels roll 1.1× farther, read as {}",
        f.pose.theta
    );
}

/// A base asked to slide: the room's old trajectory (0.5 m east while turning 10° in 1 s) has a
/// sideways speed of 0.5·sin θ, over 0.01 m/s from θ = 1.15°, i.e. from t ≈ 0.115 s on, and
/// up to 0.087 m/s; the warning names those times. A base that drives forward does not warn.
#[test]
fn sideways_motion_warns_with_the_times() {
    let cfg = exact();
    let slide = Trajectory::new(vec![
        (0.0, Pose::IDENTITY),
        (1.0, Pose::from_rpy([0.5, 0.0, 0.0], [0.0, 0.0, 10f64.to_radians()])),
    ]);
    let s = cfg.sideways(&slide, 0.0, 1.0, 10.0);
    assert_eq!(s.len(), 1, "{s:?}");
    let (a, b, v) = s[0];
    assert!((a - 0.115).abs() < 0.01 && (b - 1.0).abs() < 1e-9, "{s:?}");
    assert!((v - 0.5 * 10f64.to_radians().sin()).abs() < 0.002, "{v}");
    let w = cfg.warnings("odom", &slide, 0.0, 1.0, 10.0);
    assert!(w.len() == 1 && w[0].contains("sideways") && w[0].contains("0.1"), "{w:?}");
    let forward = Trajectory::new(vec![(0.0, Pose::IDENTITY), (1.0, Pose::from_rpy([0.5, 0.0, 0.0], [0.0; 3]))]);
    assert!(cfg.warnings("odom", &forward, 0.0, 1.0, 10.0).is_empty());
}

fn scene_file(dir: &Path, traj: &str, odom: &str) -> PathBuf {
    let glb = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/room.glb");
    let text = format!(
        "name = \"odo\"\n[[mesh]]\npath = {glb:?}\nup = \"y\"\n\
         [[sensor]]\nname = \"odom\"\nkind = \"odometry\"\n{odom}\n\
         [trajectory]\nrate_hz = 10.0\n{traj}\n[run]\nframes = 12\nseed = 3\n"
    );
    let path = dir.join("odo.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// A render of a TUM trajectory: per-frame files, and the run's `ticks.csv` and `odometry.txt`
/// holding every frame's row; the bag's `/odom` and `/tf` compose to the ground truth.
#[test]
fn render_writes_the_series_and_the_bag_chain() {
    let dir = tempfile::tempdir().unwrap();
    circle(dir.path());
    let path = scene_file(dir.path(), "file = \"circle.txt\"", "preset = \"turtlebot3_burger\"");
    let cfg = rangesim::config::load(&path).unwrap_or_else(|e| panic!("{e}"));
    assert!(cfg.warnings().is_empty(), "{:?}", cfg.warnings());
    let out = dir.path().join("out");
    let opts = rangesim::render::RenderOptions {
        bag: true,
        ..rangesim::render::RenderOptions::new(&out, rangesim::cast::Backend::Cpu)
    };
    rangesim::render::render(&cfg, &opts).unwrap();
    let run = out.join("odo/odom");
    let ticks = std::fs::read_to_string(run.join("ticks.csv")).unwrap();
    let lines: Vec<&str> = ticks.lines().collect();
    assert_eq!(lines[0], "time_s,left,right");
    assert_eq!(lines.len(), 13, "a header and 12 frames");
    assert_eq!(lines[1], "0.000000,0,0");
    for i in 0..12 {
        let one = std::fs::read_to_string(run.join(format!("{i:06}_ticks.csv"))).unwrap();
        assert_eq!(one.lines().nth(1).unwrap(), lines[i + 1]);
    }
    let tum = std::fs::read_to_string(run.join("odometry.txt")).unwrap();
    let odo = Trajectory::parse_tum(&tum).unwrap();
    assert_eq!(odo.keyframes.len(), 12);
    // Frame 0 is the truth; the noise keeps the rest near it (0.55 m of driving: σ ≈ 1.7 cm).
    assert!((odo.keyframes[0].1.translation - cfg.trajectory.pose_at(0.0).translation).length() < 1e-6);
    for (t, p) in &odo.keyframes {
        let truth = cfg.trajectory.pose_at(*t);
        assert!((p.translation - truth.translation).length() < 0.1, "t = {t}");
    }
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("000011_odometry.json")).unwrap()).unwrap();
    assert!(json["covariance_x_y_yaw"][0][0].as_f64().unwrap() > 0.0);
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("odo/manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["sensors"][0]["series"][0]["file"], "ticks.csv");

    // The bag: world → odom → base_link is the ground truth, and nothing else parents base_link.
    let bag = std::fs::read(out.join("odo/bag/bag_0.mcap")).unwrap();
    let mut parents = std::collections::BTreeMap::<String, usize>::new();
    let mut odom_msgs = 0;
    let (mut world_odom, mut odom_base) = (None, None);
    for m in mcap::MessageStream::new(&bag).unwrap() {
        let m = m.unwrap();
        match m.channel.topic.as_str() {
            "/tf" => {
                let tf: rangesim::bag::msgs::TfMessage = rangesim::bag::decode(&m.data).unwrap();
                for t in tf.transforms {
                    if t.child_frame_id == "base_link" {
                        *parents.entry(t.header.frame_id.clone()).or_default() += 1;
                    }
                    let p = pose_of(&t.transform);
                    match (t.header.frame_id.as_str(), t.child_frame_id.as_str()) {
                        ("world", "odom") => world_odom = Some((m.log_time, p)),
                        ("odom", "base_link") => odom_base = Some((m.log_time, p)),
                        _ => {}
                    }
                }
            }
            "/odom" => {
                let o: rangesim::bag::msgs::Odometry = rangesim::bag::decode(&m.data).unwrap();
                assert_eq!((o.header.frame_id.as_str(), o.child_frame_id.as_str()), ("odom", "base_link"));
                assert_eq!(o.pose.covariance.0[14], 1e6, "z is not measured");
                odom_msgs += 1;
            }
            _ => {}
        }
    }
    assert_eq!(odom_msgs, 12);
    assert_eq!(parents.keys().collect::<Vec<_>>(), vec!["odom"], "{parents:?}");
    let ((t1, a), (t2, b)) = (world_odom.unwrap(), odom_base.unwrap());
    assert_eq!(t1, t2);
    let truth = cfg.trajectory.pose_at(1.1);
    let chain = a.compose(&b);
    assert!((chain.translation - truth.translation).length() < 1e-6, "{chain:?} vs {truth:?}");
    assert!(chain.rotation.angle_between(truth.rotation) < 1e-6);
}

fn pose_of(t: &rangesim::bag::msgs::Transform) -> Pose {
    Pose {
        translation: DVec3::new(t.translation.x, t.translation.y, t.translation.z),
        rotation: glam::DQuat::from_xyzw(t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w),
    }
}

/// Bad input names the file and the key.
#[test]
fn bad_odometry_input() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, &str, &str); 6] = [
        ("preset = \"roomba\"", "sensor[0].preset", "turtlebot3_burger"),
        ("wheel_radius_m = 0", "sensor[0].wheel_radius_m", "allowed"),
        ("alpha = [0.1, -1, 0, 0]", "sensor[0].alpha[1]", "0 to 10"),
        ("slip = [0.1, 2]", "sensor[0].slip[1]", "0 to 1"),
        ("counting = \"double\"", "sensor[0].counting", "quadrature"),
        ("translation = [0.1, 0, 0]", "sensor[0].translation", "base_link"),
    ];
    for (keys, key, says) in cases {
        let path = scene_file(dir.path(), "", keys);
        let e = rangesim::config::load(&path).unwrap_err().to_string();
        assert!(e.contains("odo.toml") && e.contains(key) && e.contains(says), "{keys}: {e}");
    }
    // One odometry per rig.
    let path = scene_file(dir.path(), "", "\n[[sensor]]\nname = \"odom2\"\nkind = \"odometry\"");
    let e = rangesim::config::load(&path).unwrap_err().to_string();
    assert!(e.contains("sensor[1].kind") && e.contains("one odometry"), "{e}");
    // TUM files: the line and what is wrong.
    for (text, says) in [
        ("0 0 0 0 0 0 0 1\n0 1 0 0 0 0 0 1\n", "line 2: time 0 does not increase"),
        ("0 0 0 0 0 0 0\n", "line 1: expected 8 numbers"),
        ("0 0 0 0 0 0 0 2\n", "unit quaternion"),
        ("# nothing\n", "no poses"),
        ("0 0 0 x 0 0 0 1\n", "finite number"),
    ] {
        std::fs::write(dir.path().join("bad.txt"), text).unwrap();
        let path = scene_file(dir.path(), "file = \"bad.txt\"", "");
        let e = rangesim::config::load(&path).unwrap_err().to_string();
        assert!(e.contains("bad.txt") && e.contains(says), "{text:?}: {e}");
    }
    let path = scene_file(dir.path(), "file = \"missing.txt\"", "");
    let e = rangesim::config::load(&path).unwrap_err().to_string();
    assert!(e.contains("trajectory.file") && e.contains("does not exist"), "{e}");
    let path = scene_file(dir.path(), "file = \"bad.txt\"\n[[trajectory.keyframe]]\nt = 0.0", "");
    let e = rangesim::config::load(&path).unwrap_err().to_string();
    assert!(e.contains("trajectory.file") && e.contains("not both"), "{e}");
}

/// The preset's counts: 1024 lines in quadrature, 4096 per turn of a 33 mm wheel.
#[test]
fn turtlebot3_counts() {
    let c = OdometryConfig::turtlebot3_burger();
    assert_eq!(c.counts_per_rev(), 4096.0);
    assert!((c.metres_per_count() - TAU * 0.033 / 4096.0).abs() < 1e-15);
    assert_eq!(c.kind(), "odometry");
}
