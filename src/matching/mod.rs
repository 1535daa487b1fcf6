//! Scan matching on a finished run (`rangesim match OUT/<scene> --lidar NAME [--odometry
//! NAME]`): the lectures' "lidar mapping with encoders-only" against "lidar mapping with scan
//! matching", scored against the truth.
//!
//! The lidar's scans are registered by ICP ([`icp`]), each onto the scan before it and then
//! onto a local map of the last scans ([`track`]), every match seeded by the odometry's motion
//! since the last frame (without an odometry, by the last estimated motion). With an odometry,
//! each scan's motion distortion (every return is in the sensor's frame at its own firing time)
//! is undone first by the odometry's motion over the frame. A planar scanner
//! (one ring) is matched in its plane (x, y, yaw; point to line), a multi-beam one in 3-D
//! (point to plane, its scans sub-sampled in voxels). A match that fails (too few
//! correspondences, too low a fitness, no convergence) is reported, and the pose falls back on
//! the seed: a failure is never passed off as a pose.
//!
//! Written to `OUT/<scene>/match/`:
//! - `trajectory_truth.txt`, `trajectory_odometry.txt` (with an odometry) and
//!   `trajectory_icp.txt`: the rig's (`base_link`) world poses at each frame, TUM format (`evo`
//!   reads them: `evo_ape tum trajectory_truth.txt trajectory_icp.txt -a`).
//! - `metrics.json`: per estimate, the ATE (the translation part's APE, RMSE and the rest of
//!   `evo`'s statistics, after SE(3) Umeyama alignment and unaligned) and the RPE per metre
//!   (`evo_rpe --delta 1 --delta_unit m`) and per second (`--delta <frames a second>
//!   --delta_unit f`), as `evo` defines them ([`trajectory`]); the matches' failures; and the
//!   three maps' scores against the scene's true map.
//! - `matches.csv`: per frame, the match's fitness, inlier RMSE, iterations and failure.
//! - `lines.csv` (planar scans): per scan, the lines split and merge and RANSAC find
//!   ([`crate::fit`]), each with its fit and its distance and angle to the nearest true wall (the
//!   scene cut at the scanner's height, [`walls`]); `planes.csv` (3-D scans): the planes
//!   RANSAC finds.
//! - `maps.png`: the scans fused into occupancy grids by the encoders-only poses, the
//!   scan-matched poses and the true poses, side by side ([`maps`]).

pub mod icp;
pub mod maps;
pub mod run;
pub mod track;
pub mod trajectory;
pub mod walls;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use glam::{DAffine3, DVec2, DVec3};
use serde_json::json;

use crate::engine::Engine;
use crate::error::{Error, Result};
use crate::fit;
use crate::output::atomic;
use crate::pose::Pose;
use icp::{IcpParams, Metric};
use run::{affine, pose_of, RunInfo};
use track::{Mode, Step, TrackParams};
use trajectory::{Delta, PairsFrom, Trajectory};

/// What `rangesim match` is asked.
#[derive(Debug, Clone)]
pub struct MatchOptions {
    /// The lidar whose scans are matched.
    pub lidar: String,
    /// The odometry that seeds the matches (and is the encoders-only estimate).
    pub odometry: Option<String>,
    /// Scan to scan, or scan to map after it.
    pub mode: Mode,
    /// ICP's error metric.
    pub metric: Metric,
    /// The scans' voxel sub-sampling, m (`None`: none for a planar scanner, 0.3 m for a
    /// multi-beam one).
    pub voxel_m: Option<f64>,
    /// Cell side of the maps, m.
    pub resolution_m: f64,
    /// The run's scene file (`None`: as its manifest names it).
    pub scene: Option<PathBuf>,
}

impl Default for MatchOptions {
    fn default() -> Self {
        MatchOptions {
            lidar: String::new(),
            odometry: None,
            mode: Mode::ScanToMap,
            metric: Metric::PointToPlane,
            voxel_m: None,
            resolution_m: 0.05,
            scene: None,
        }
    }
}

/// The ATE and RPE of one estimate.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Errors {
    /// APE of the translation after SE(3) alignment, m.
    pub ate_aligned: trajectory::Stats,
    /// APE of the translation as estimated, m.
    pub ate: trajectory::Stats,
    /// RPE of the translation over pose pairs 1 m apart along the estimate's path (evo's
    /// default pairs), m.
    pub rpe_per_m: Option<trajectory::Stats>,
    /// RPE of the translation over 1 s, m.
    pub rpe_per_s: Option<trajectory::Stats>,
}

/// What a match produced.
#[derive(Debug, Clone)]
pub struct MatchReport {
    /// `OUT/<scene>/match/`.
    pub dir: PathBuf,
    /// The rig's true poses, the odometry's and the scan-matched ones.
    pub truth: Trajectory,
    /// See `truth`.
    pub odometry: Option<Trajectory>,
    /// See `truth`.
    pub icp: Trajectory,
    /// The odometry's errors.
    pub odometry_errors: Option<Errors>,
    /// The scan-matched errors.
    pub icp_errors: Errors,
    /// How each frame's match went.
    pub steps: Vec<Step>,
    /// `metrics.json`'s document.
    pub metrics: serde_json::Value,
}

fn errors(truth: &Trajectory, est: &Trajectory, frames_per_s: usize) -> Result<Errors> {
    Ok(Errors {
        ate_aligned: trajectory::ape(truth, est, true)?,
        ate: trajectory::ape(truth, est, false)?,
        rpe_per_m: trajectory::rpe(truth, est, Delta::Metres(1.0), PairsFrom::Estimate).ok(),
        rpe_per_s: trajectory::rpe(truth, est, Delta::Frames(frames_per_s.max(1)), PairsFrom::Estimate).ok(),
    })
}

fn trajectory_of(times: &[f64], rig: &[Pose]) -> Trajectory {
    Trajectory { stamps: times.to_vec(), poses: rig.iter().map(affine).collect(), source: None }
}

/// The ICP settings for a scanner (`planar` or not) under `opts`.
fn params(opts: &MatchOptions, planar: bool) -> TrackParams {
    let voxel_m = opts.voxel_m.unwrap_or(if planar { 0.0 } else { 0.3 });
    let preset = if planar { IcpParams::PLANAR } else { IcpParams::LIDAR_3D };
    let scan =
        IcpParams { metric: opts.metric, max_correspondence_m: if planar { 0.3 } else { 1.0 }, voxel_m, ..preset };
    let map = IcpParams { max_correspondence_m: if planar { 0.1 } else { 0.3 }, ..scan };
    TrackParams {
        mode: opts.mode,
        scan,
        map,
        map_scans: if planar { 20 } else { 10 },
        map_voxel_m: if planar { 0.02 } else { 0.1 },
    }
}

/// Matches the scans of run `dir` as `opts` asks, on `engine` (the maps' fusion), and writes
/// `dir/match/`. Refuses a run without that lidar or odometry, and a lidar with too few points.
pub fn match_run(engine: Engine, dir: &Path, opts: &MatchOptions) -> Result<MatchReport> {
    let info = RunInfo::read(dir)?;
    let lidar = info.sensor(&opts.lidar, "lidar", "--lidar")?.clone();
    let odometry = match &opts.odometry {
        Some(name) => Some(info.odometry(&info.sensor(name, "odometry", "--odometry")?.name)?),
        None => None,
    };
    let planar = lidar.rings == Some(1);
    let cfg = crate::config::load(&resolve_scene(dir, &info.scene_file, opts.scene.as_deref())?)?;
    let timed: Vec<(Vec<DVec3>, Vec<f64>)> =
        (0..info.times.len()).map(|i| info.scan(&lidar.name, i)).collect::<Result<_>>()?;
    for (i, (s, _)) in timed.iter().enumerate() {
        if s.len() < 10 {
            let path = dir.join(&lidar.name).join(format!("{i:06}.pcd"));
            return Err(Error::format(path, format!("{} returns: too few points to match (at least 10)", s.len())));
        }
    }
    if info.times.len() < 3 {
        return Err(Error::format(
            dir.join("manifest.json"),
            format!("the run has {} frames: matching needs at least 3 (the aligned ATE does)", info.times.len()),
        ));
    }
    let mount = affine(&lidar.mount);
    let start = affine(&info.rig[0]) * mount;
    let seeds: Option<Vec<DAffine3>> = odometry.as_ref().map(|o| o.iter().map(|p| affine(p) * mount).collect());
    // Each scan's motion distortion undone by the odometry's motion over its frame.
    let period = 1.0 / info.rate_hz;
    let scans: Vec<Vec<DVec3>> = timed
        .iter()
        .enumerate()
        .map(|(k, (points, times))| match &seeds {
            Some(s) => {
                let (a, b) = if k + 1 < s.len() { (k, k + 1) } else { (k - 1, k) };
                run::deskew(points, times, s[a].inverse() * s[b], period)
            }
            None => points.clone(),
        })
        .collect();
    let p = params(opts, planar);
    p.scan.check()?;
    let (sensor_poses, steps) = track::track(&scans, start, seeds.as_deref(), &p);
    let icp_rig: Vec<Pose> = sensor_poses.iter().map(|s| pose_of(&(*s * mount.inverse()))).collect();

    let frames_per_s = info.rate_hz.round() as usize;
    let truth = trajectory_of(&info.times, &info.rig);
    let icp = trajectory_of(&info.times, &icp_rig);
    let odom = odometry.as_ref().map(|o| trajectory_of(&info.times, o));
    let icp_errors = errors(&truth, &icp, frames_per_s)?;
    let odometry_errors = odom.as_ref().map(|o| errors(&truth, o, frames_per_s)).transpose()?;

    // The maps: the scene cut in a band about the scanner (planar) or above the floor.
    let scene = crate::render::load_scene(&cfg)?;
    let triangles: Vec<[glam::Vec3; 3]> = scene.triangles.clone();
    let height = lidar.mount.translation.z;
    let band = if planar { [height - 0.05, height + 0.05] } else { [0.05, 2.0] };
    let ground = info.rig[0].translation.z;
    let (spec, true_map) = maps::grid(&triangles, ground, band, opts.resolution_m)?;
    let max_range = lidar.max_range_m.unwrap_or(100.0);
    let readings: Vec<_> = scans.iter().map(|s| maps::readings(s, max_range)).collect();
    let mut built = Vec::new();
    if let Some(o) = &odometry {
        built.push(maps::fuse(engine, "encoders only", (&spec, &true_map), band, &lidar.mount, &readings, o.clone())?);
    }
    built.push(maps::fuse(
        engine,
        "scan matching (ICP)",
        (&spec, &true_map),
        band,
        &lidar.mount,
        &readings,
        icp_rig.clone(),
    )?);
    built.push(maps::fuse(engine, "true poses", (&spec, &true_map), band, &lidar.mount, &readings, info.rig.clone())?);
    let mut captions: Vec<String> = Vec::new();
    if let Some(e) = &odometry_errors {
        captions.push(format!("ATE {:.3} m (aligned {:.3})", e.ate.rmse, e.ate_aligned.rmse));
    }
    captions.push(format!("ATE {:.3} m (aligned {:.3})", icp_errors.ate.rmse, icp_errors.ate_aligned.rmse));
    captions.push("ATE 0".into());
    let panels: Vec<_> = built.iter().zip(captions).collect();
    let picture = maps::picture(&spec, &true_map, &panels, &info.rig);

    // Lines (planar) or planes (3-D), against the true walls.
    let features = if planar {
        lines_csv(&scans, &info, &lidar.mount, &triangles)?
    } else {
        planes_csv(&scans, &info, &lidar.mount)?
    };

    let failures = steps.iter().filter(|s| s.failure.is_some()).count();
    let map_scores: serde_json::Map<String, serde_json::Value> =
        built.iter().map(|m| (m.name.clone(), serde_json::to_value(&m.score).unwrap_or_default())).collect();
    let metrics = json!({
        "run": dir, "lidar": lidar.name, "odometry": opts.odometry, "planar": planar, "mode": opts.mode,
        "deskewed": seeds.is_some(),
        "metric": opts.metric, "frames": info.times.len(),
        "path_length_m": truth.path_length(),
        "definitions": {
            "ate": "APE of the translation part (evo_ape tum trajectory_truth.txt <estimate> [-a]): -a aligns by SE(3) Umeyama without scale",
            "rpe_per_m": "RPE of the translation part over pose pairs 1 m apart along the estimate's path, evo's default (evo_rpe tum trajectory_truth.txt <estimate> --delta 1 --delta_unit m)",
            "rpe_per_s": format!("RPE of the translation part over pose pairs 1 s apart (evo_rpe ... --delta {frames_per_s} --delta_unit f)"),
        },
        "icp": icp_errors, "odometry_errors": odometry_errors,
        "ate_ratio_odometry_to_icp": odometry_errors.as_ref().map(|o| o.ate_aligned.rmse / icp_errors.ate_aligned.rmse.max(1e-12)),
        "match_failures": failures,
        "maps": map_scores,
    });

    let out = dir.join("match");
    truth.write_tum(&out.join("trajectory_truth.txt"))?;
    if let Some(o) = &odom {
        o.write_tum(&out.join("trajectory_odometry.txt"))?;
    }
    icp.write_tum(&out.join("trajectory_icp.txt"))?;
    atomic::write(&out.join("matches.csv"), matches_csv(&info.times, &steps).as_bytes())?;
    atomic::write(&out.join(if planar { "lines.csv" } else { "planes.csv" }), features.as_bytes())?;
    crate::output::png::write_rgb8(&out.join("maps.png"), &picture)?;
    crate::output::manifest::write_json(&out.join("metrics.json"), &metrics)?;
    Ok(MatchReport { dir: out, truth, odometry: odom, icp, odometry_errors, icp_errors, steps, metrics })
}

/// The scene file of a run: `given`, else as the manifest names it (relative to the current
/// folder, as `rangesim render` was given it); refused clearly when it is not there.
fn resolve_scene(dir: &Path, scene: &Path, given: Option<&Path>) -> Result<PathBuf> {
    if let Some(g) = given {
        return Ok(g.to_path_buf());
    }
    if scene.is_file() {
        return Ok(scene.to_path_buf());
    }
    Err(Error::config(
        dir.join("manifest.json"),
        "scene_file",
        format!(
            "the run's scene file {} is not found from {}: run from the folder the run was rendered in, or give \
             the scene file (--scene)",
            scene.display(),
            std::env::current_dir().map(|d| d.display().to_string()).unwrap_or_default()
        ),
    ))
}

fn matches_csv(times: &[f64], steps: &[Step]) -> String {
    let mut s = String::from("frame,time_s,fitness,inlier_rmse_m,iterations,failure\n");
    for (i, (t, st)) in times.iter().zip(steps).enumerate() {
        let why = st.failure.as_deref().unwrap_or("").replace(['"', ','], ";");
        let _ = writeln!(s, "{i},{t:.6},{:.6},{:.6},{},{why}", st.fitness, st.inlier_rmse, st.iterations);
    }
    s
}

/// Each planar scan's lines (split and merge, then RANSAC), placed by the true pose and held
/// against the nearest true wall.
fn lines_csv(scans: &[Vec<DVec3>], info: &RunInfo, mount: &Pose, triangles: &[[glam::Vec3; 3]]) -> Result<String> {
    let mut s =
        String::from("frame,method,line,alpha_deg,r_m,points,rms_m,x0,y0,x1,y1,wall_distance_m,wall_angle_deg\n");
    let split = fit::SplitMergeParams { closed: false, ..Default::default() };
    // The scene's cut at the scanner's height, made again only when that height changes (a
    // planar rig keeps it the whole run).
    let mut cut: Option<(f64, Vec<[DVec2; 2]>)> = None;
    for (i, scan) in scans.iter().enumerate() {
        let sensor = affine(&info.rig[i].compose(mount));
        let z = sensor.translation.z;
        if cut.as_ref().is_none_or(|(h, _)| (h - z).abs() > 1e-9) {
            cut = Some((z, walls::section(triangles, z)));
        }
        let walls = &cut.as_ref().expect("made above").1;
        let pts: Vec<DVec2> = scan.iter().map(|p| p.truncate()).collect();
        let found: [(&str, Vec<fit::LineFit>); 2] = [
            ("split_merge", fit::split_and_merge(&pts, &split)?.into_iter().map(|l| l.fit).collect()),
            (
                "ransac",
                fit::ransac_lines(&pts, &fit::RansacParams::LINES, i as u32)?.into_iter().map(|l| l.fit).collect(),
            ),
        ];
        for (method, ls) in found {
            for (n, l) in ls.iter().enumerate() {
                let w = |q: DVec2| sensor.transform_point3(q.extend(0.0)).truncate();
                let (a, b) = (w(l.start), w(l.end));
                let e = walls::nearest_wall(walls, a, b);
                let _ = writeln!(
                    s,
                    "{i},{method},{n},{:.4},{:.5},{},{:.5},{:.4},{:.4},{:.4},{:.4},{},{}",
                    l.alpha_rad.to_degrees(),
                    l.r_m,
                    l.count,
                    l.rms_m,
                    a.x,
                    a.y,
                    b.x,
                    b.y,
                    e.map_or(String::new(), |e| format!("{:.5}", e.distance_m)),
                    e.map_or(String::new(), |e| format!("{:.4}", e.angle_deg)),
                );
            }
        }
    }
    Ok(s)
}

/// Each 3-D scan's planes (RANSAC), in the world by the true pose.
fn planes_csv(scans: &[Vec<DVec3>], info: &RunInfo, mount: &Pose) -> Result<String> {
    let mut s = String::from("frame,plane,nx,ny,nz,d_m,inliers,rms_m\n");
    for (i, scan) in scans.iter().enumerate() {
        let sensor = affine(&info.rig[i].compose(mount));
        for (n, p) in fit::ransac_planes(scan, &fit::RansacParams::PLANES, i as u32)?.iter().enumerate() {
            let normal = sensor.transform_vector3(p.fit.normal);
            let d = p.fit.d_m + normal.dot(sensor.translation);
            let _ = writeln!(
                s,
                "{i},{n},{:.5},{:.5},{:.5},{:.5},{},{:.5}",
                normal.x, normal.y, normal.z, d, p.fit.count, p.fit.rms_m
            );
        }
    }
    Ok(s)
}

/// A few lines on what a match found, for the command line.
pub fn summary(r: &MatchReport) -> String {
    let mut s = String::new();
    let line = |s: &mut String, name: &str, e: &Errors| {
        let _ = writeln!(
            s,
            "{name:<14} ATE {:.4} m (aligned {:.4} m), RPE {} m per m, {} m per s",
            e.ate.rmse,
            e.ate_aligned.rmse,
            e.rpe_per_m.as_ref().map_or("-".into(), |x| format!("{:.4}", x.rmse)),
            e.rpe_per_s.as_ref().map_or("-".into(), |x| format!("{:.4}", x.rmse)),
        );
    };
    if let Some(e) = &r.odometry_errors {
        line(&mut s, "encoders only", e);
    }
    line(&mut s, "scan matching", &r.icp_errors);
    let failures = r.steps.iter().filter(|x| x.failure.is_some()).count();
    let _ = writeln!(s, "{} scans, {failures} matches refused: {}", r.steps.len(), r.dir.display());
    s
}
