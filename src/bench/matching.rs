//! Scan matching's figures of `rangesim bench --matching`: one ICP match (onto a target built
//! before, and with its k-d tree and normals built in it) of a planar scan of the room (a 360° scanner at 0.5°, 720 beams, point to line) and one VLP-16 scan-to-scan
//! match of the room (`top` in room.toml, sub-sampled in 0.3 m voxels, point to plane), each
//! between the rig's first pose and one 10 cm and 3° on. With Open3D importable by the
//! benchmark's Python (`RANGESIM_BENCH_PYTHON`, else target/pytest-venv's, else `python3`), the
//! same clouds are matched by Open3D's `registration_icp` with the same settings in the same
//! run, and the ratio is given.

use std::path::Path;
use std::sync::Arc;

use glam::{DAffine3, DQuat, DVec3};

use crate::accel::Accel;
use crate::bench::workload::{best_of, Still};
use crate::cast::{Backend, Caster};
use crate::config;
use crate::engine::Engine;
use crate::error::{Error, Result};
use crate::matching::icp::{self, IcpParams, Metric};
use crate::pose::Pose;
use crate::sensor::lidar::{LidarConfig, PatternSpec};
use crate::sensor::plugin::SensorConfig;

/// One match workload.
#[derive(Debug, Clone, serde::Serialize)]
pub struct MatchFigure {
    /// Workload name.
    pub workload: String,
    /// Points of the source scan (after sub-sampling).
    pub points: usize,
    /// Best time of one match onto a target built before, ms.
    pub ms: f64,
    /// Best time with the target's k-d tree and normals built in it, ms.
    pub total_ms: f64,
    /// ICP iterations of the match.
    pub iterations: u32,
    /// The budget, ms.
    pub budget_ms: f64,
    /// Open3D's best time on the same clouds and settings, ms (when it is importable).
    pub open3d_ms: Option<f64>,
}

/// The scan of `lidar` from `pose` in the room: points in the sensor's frame.
fn scan(scene: &crate::scene::Scene, caster: &Caster, lidar: &dyn SensorConfig, pose: Pose) -> Result<Vec<DVec3>> {
    let still = Still::new(Engine::Host, scene, pose);
    let capture = lidar.build(Engine::Host)?.capture(&still.giving_ctx(caster))?;
    let readings = capture.readings.ok_or_else(|| Error::Limit("the benchmark's lidar gave no readings".into()))?;
    Ok(readings.beams.iter().filter(|b| b.range_m.is_finite()).map(|b| b.origin + b.axis * b.range_m).collect())
}

/// The Python that runs Open3D, if one imports it.
fn open3d_python() -> Option<String> {
    let candidates = [
        std::env::var("RANGESIM_BENCH_PYTHON").ok(),
        Some("target/pytest-venv/bin/python".into()),
        Some("python3".into()),
    ];
    // A relative path is made absolute: Open3D runs in a scratch folder.
    let absolute = |py: String| match std::path::Path::new(&py) {
        p if p.components().count() > 1 && p.is_relative() => {
            std::env::current_dir().map(|d| d.join(p).display().to_string()).unwrap_or(py)
        }
        _ => py,
    };
    candidates.into_iter().flatten().map(absolute).find(|py| {
        std::process::Command::new(py)
            .args(["-c", "import open3d"])
            .stderr(std::process::Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    })
}

/// Open3D's best time of `repeat` matches of `source` onto `target` (normals estimated once,
/// outside the timing, as ours are), ms.
fn open3d_ms(py: &str, source: &[DVec3], target: &[DVec3], p: &IcpParams, repeat: u32) -> Result<f64> {
    let dir = std::env::temp_dir().join(format!("rangesim-bench-icp-{}", std::process::id()));
    let write = |name: &str, pts: &[DVec3]| -> Result<()> {
        let text: String = pts.iter().map(|q| format!("{} {} {}\n", q.x, q.y, q.z)).collect();
        crate::output::atomic::write(&dir.join(name), text.as_bytes())
    };
    write("source.xyz", source)?;
    write("target.xyz", target)?;
    let plane = p.metric == Metric::PointToPlane;
    let script = format!(
        "import time, numpy as np, open3d as o3d\n\
         r = o3d.pipelines.registration\n\
         s = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.loadtxt('source.xyz')))\n\
         t = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.loadtxt('target.xyz')))\n\
         plane = {}\n\
         if plane: t.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius={}, max_nn={}))\n\
         est = r.TransformationEstimationPointToPlane() if plane else r.TransformationEstimationPointToPoint()\n\
         best = 1e9\n\
         for _ in range({}):\n\
         \x20   t0 = time.perf_counter(); r.registration_icp(s, t, {}, np.eye(4), est, r.ICPConvergenceCriteria(max_iteration={})); best = min(best, time.perf_counter() - t0)\n\
         print(best * 1e3)\n",
        if plane { "True" } else { "False" },
        p.normal_radius_m,
        p.normal_max_nn,
        repeat.max(1),
        p.max_correspondence_m,
        p.max_iterations
    );
    let out =
        std::process::Command::new(py).args(["-c", &script]).current_dir(&dir).output().map_err(|e| Error::io(py, e));
    let _ = std::fs::remove_dir_all(&dir);
    let out = out?;
    let text = String::from_utf8_lossy(&out.stdout);
    text.trim().parse::<f64>().map_err(|_| {
        Error::Limit(format!(
            "Open3D's timing failed: {}",
            String::from_utf8_lossy(&out.stderr).lines().last().unwrap_or("")
        ))
    })
}

/// Times one workload: `source` onto `target` from the identity.
fn time(
    name: &str,
    target: &[DVec3],
    source: &[DVec3],
    p: &IcpParams,
    budget_ms: f64,
    repeat: u32,
    py: Option<&str>,
) -> Result<MatchFigure> {
    let fail = |f: icp::Failure| Error::Limit(format!("{name}: {f}"));
    let t = icp::Target::new(target, p)?;
    let (s, m) = best_of(repeat, || icp::align(&t, source, DAffine3::IDENTITY, p).map_err(fail))?;
    // With the target's tree and normals built in it (Open3D builds its tree in every call).
    let (total, _) =
        best_of(repeat, || icp::align(&icp::Target::new(target, p)?, source, DAffine3::IDENTITY, p).map_err(fail))?;
    let open3d_ms = py.map(|py| open3d_ms(py, source, target, p, repeat)).transpose()?;
    Ok(MatchFigure {
        workload: name.into(),
        points: source.len(),
        ms: s * 1e3,
        total_ms: total * 1e3,
        iterations: m.iterations,
        budget_ms,
        open3d_ms,
    })
}

/// Measures both workloads in the room (`dir/room.toml`).
pub fn run(dir: &Path, quick: bool) -> Result<Vec<MatchFigure>> {
    let repeat = if quick { 3 } else { 30 };
    let cfg = config::load(&dir.join("room.toml"))?;
    let scene = crate::render::load_scene(&cfg)?;
    let caster = Caster::new(None, Arc::new(Accel::build(&scene)?), &scene, Backend::Cpu)?;
    let rig = cfg.trajectory.pose_at(0.0);
    let moved = rig
        .compose(&Pose { translation: DVec3::new(0.1, 0.0, 0.0), rotation: DQuat::from_rotation_z(3f64.to_radians()) });
    let py = open3d_python();
    let mut figures = Vec::new();

    let planar = LidarConfig::new(PatternSpec::Planar { fov_deg: 360.0, step_deg: 0.5 }, 10.0, 30.0);
    let up = Pose { translation: DVec3::new(0.0, 0.0, 0.3), rotation: DQuat::IDENTITY };
    let (a, b) =
        (scan(&scene, &caster, &planar, rig.compose(&up))?, scan(&scene, &caster, &planar, moved.compose(&up))?);
    let p = IcpParams { max_correspondence_m: 0.3, ..IcpParams::PLANAR };
    figures.push(time("planar scan, 720 beams, point to line", &a, &b, &p, 1.0, repeat, py.as_deref())?);

    let top = cfg
        .sensors
        .iter()
        .find(|s| s.name == "top")
        .ok_or_else(|| Error::Limit("the room's rig has no lidar \"top\"".into()))?;
    let (a, b) = (
        scan(&scene, &caster, top.config.as_ref(), rig.compose(&top.mount))?,
        scan(&scene, &caster, top.config.as_ref(), moved.compose(&top.mount))?,
    );
    let p = IcpParams::LIDAR_3D;
    // Sub-sampled once, as a user hands Open3D its voxel-downsampled clouds.
    let (a, b) = (icp::voxel_downsample(&a, 0.3), icp::voxel_downsample(&b, 0.3));
    let p = IcpParams { voxel_m: 0.0, ..p };
    figures.push(time("VLP-16 scan to scan, 0.3 m voxels, point to plane", &a, &b, &p, 20.0, repeat, py.as_deref())?);
    Ok(figures)
}

/// The figures as text.
pub fn format(f: &[MatchFigure]) -> String {
    let mut s =
        String::from("\nscan matching: one ICP match (best of the runs), onto a target built before and with it\n");
    s += &format!(
        "  {:<52} {:>7} {:>6} {:>9} {:>8} {:>10} {:>11} {:>7}\n",
        "workload", "points", "iters", "ms", "budget", "+tree ms", "Open3D ms", "ratio"
    );
    for m in f {
        let (o3d, ratio) = match m.open3d_ms {
            Some(o) => (format!("{o:.3}"), format!("{:.2}", o / m.total_ms)),
            None => ("-".into(), "-".into()),
        };
        s += &format!(
            "  {:<52} {:>7} {:>6} {:>9.3} {:>5.0} ms {:>10.3} {:>11} {:>7}\n",
            m.workload, m.points, m.iterations, m.ms, m.budget_ms, m.total_ms, o3d, ratio
        );
    }
    s += "  ratio: Open3D's registration_icp (its tree built in it, the target's normals before) over ours with\n  \
          the tree and normals built in it, on the same clouds and settings (above 1: ours is faster)\n";
    s
}
