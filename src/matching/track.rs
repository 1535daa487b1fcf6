//! The scan-matched trajectory of a lidar: each scan registered by ICP onto the scan before it
//! (scan to scan), then onto a local map of the scans before it placed where they were
//! estimated (scan to map), each match seeded by the odometry's motion since the last frame
//! or, without an odometry, by the last estimated motion (a constant velocity).

use glam::{DAffine3, DVec3};

use super::icp::{self, IcpParams, Target};

/// How each scan is registered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Onto the scan before it only.
    ScanToScan,
    /// Onto the scan before it, then onto the local map of the last scans.
    ScanToMap,
}

/// The tracker's settings.
#[derive(Debug, Clone)]
pub struct TrackParams {
    /// Scan to scan, or scan to map after it.
    pub mode: Mode,
    /// ICP of a scan onto the one before it.
    pub scan: IcpParams,
    /// ICP of a scan onto the local map.
    pub map: IcpParams,
    /// Scans the local map holds (the last ones before the scan matched).
    pub map_scans: usize,
    /// Voxel of the local map's sub-sampling, m.
    pub map_voxel_m: f64,
}

/// How the match of one scan went.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Step {
    /// Fraction of the scan's points with a correspondence (of the last match that held).
    pub fitness: f64,
    /// RMS distance of those correspondences, m.
    pub inlier_rmse: f64,
    /// ICP iterations, both matches together.
    pub iterations: u32,
    /// Why a match was refused, when one was (the pose then falls back: on the scan-to-scan
    /// result when the map match fails, on the seed when the scan match fails).
    pub failure: Option<String>,
}

/// The sensor's world poses at every scan, from the first (`start`) on, and how each match
/// went (frame 0's is empty). `seeds`: another estimate of the sensor's world poses (the
/// odometry's), whose motion between frames seeds each match.
pub fn track(
    scans: &[Vec<DVec3>],
    start: DAffine3,
    seeds: Option<&[DAffine3]>,
    p: &TrackParams,
) -> (Vec<DAffine3>, Vec<Step>) {
    let mut poses = vec![start];
    let mut steps = vec![Step::default()];
    let mut previous: Option<Target> = None;
    for k in 1..scans.len() {
        let last = poses[k - 1];
        let motion = match seeds {
            Some(s) => s[k - 1].inverse() * s[k],
            None if k >= 2 => poses[k - 2].inverse() * last,
            None => DAffine3::IDENTITY,
        };
        let mut step = Step::default();
        let target = previous.take().or_else(|| Target::new(&scans[k - 1], &p.scan).ok());
        let mut pose = last * motion;
        match target.as_ref().map(|t| icp::align(t, &scans[k], motion, &p.scan)) {
            Some(Ok(m)) => {
                pose = last * m.pose;
                (step.fitness, step.inlier_rmse, step.iterations) = (m.fitness, m.inlier_rmse, m.iterations);
            }
            Some(Err(f)) => step.failure = Some(format!("scan to scan: {f}")),
            None => step.failure = Some("scan to scan: too few points in the scan before".into()),
        }
        if p.mode == Mode::ScanToMap {
            let first = (k).saturating_sub(p.map_scans);
            let world: Vec<DVec3> = (first..k)
                .flat_map(|j| scans[j].iter().map(move |&q| (j, q)))
                .map(|(j, q)| poses[j].transform_point3(q))
                .collect();
            let map = icp::voxel_downsample(&world, p.map_voxel_m);
            match Target::new(&map, &p.map).map(|t| icp::align(&t, &scans[k], pose, &p.map)) {
                Ok(Ok(m)) => {
                    pose = m.pose;
                    step.iterations += m.iterations;
                    (step.fitness, step.inlier_rmse) = (m.fitness, m.inlier_rmse);
                }
                Ok(Err(f)) => {
                    let why = format!("scan to map: {f}");
                    step.failure = Some(step.failure.map_or(why.clone(), |s| format!("{s}; {why}")));
                }
                Err(e) => step.failure = Some(format!("scan to map: {e}")),
            }
        }
        previous = Target::new(&scans[k], &p.scan).ok();
        poses.push(pose);
        steps.push(step);
    }
    (poses, steps)
}
