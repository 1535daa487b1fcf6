//! Trajectories (TUM files) and the metrics of Michael Grupp's `evo`, defined as evo 1.38 defines
//! them, so that `evo_ape` and `evo_rpe` give the same figures as rangesim.
//!
//! | rangesim | evo (`evo_ape tum REF EST …`, `evo_rpe tum REF EST …`) |
//! |---|---|
//! | [`Trajectory::read_tum`] | `file_interface.read_tum_trajectory_file` (quaternions normalised) |
//! | [`associate`] | `sync.associate_trajectories`, nearest stamp, `--t_max_diff` (default 0.01 s) |
//! | [`umeyama`] | `geometry.umeyama_alignment` (Umeyama 1991, Kabsch sign fix) |
//! | [`ape`]`(…, false)` / `(…, true)` | `evo_ape` / `evo_ape -a`: translation part, SE(3) alignment |
//! | [`rpe`]`(…, Delta::Frames(n), _)` | `evo_rpe --delta n --delta_unit f` (consecutive pairs) |
//! | [`rpe`]`(…, Delta::Metres(d), PairsFrom::Estimate)` | `evo_rpe --delta d --delta_unit m` |
//! | [`rpe`]`(…, Delta::Metres(d), PairsFrom::Reference)` | the same with `--pairs_from_reference` |
//! | [`Stats`] | `rmse mean median std min max sse` (`std` is numpy's population std) |
//!
//! The metrics take trajectories of equal length, pose `i` of one matched with pose `i` of the
//! other: pass files through [`associate`] first, as evo's tools do. `tests/data/trajectory/`
//! holds a fixture with evo's own figures (`evo.json`, with the commands that give them), which
//! a test here and `tests/python/test_trajectory_metrics.py` (which re-runs evo) pin.

use std::path::{Path, PathBuf};

use glam::{DAffine3, DMat3, DQuat, DVec3};

use crate::error::{Error, Result};
use crate::output::manifest::write_tum_poses;

/// evo's default association window (`--t_max_diff`), in seconds.
pub const DEFAULT_MAX_DIFF_S: f64 = 0.01;

/// Largest accepted `| |q| - 1 |` of a TUM line's quaternion; accepted ones are normalised, as
/// evo does. The six decimals TUM writers usually print stay far below it.
pub const QUAT_NORM_TOLERANCE: f64 = 1e-3;

/// Names used in errors about a trajectory that was not read from a file.
const IN_MEMORY: &str = "<trajectory>";

/// A timed sequence of rigid poses (body to world), as a TUM file holds it.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Time of each pose in seconds, strictly increasing.
    pub stamps: Vec<f64>,
    /// Pose `i` at `stamps[i]`: rotation and translation (metres) of the body in the world.
    pub poses: Vec<DAffine3>,
    /// The file the trajectory was read from, named in errors about it.
    pub source: Option<PathBuf>,
}

impl Trajectory {
    /// A trajectory from stamps and poses, checking that the counts agree and that the stamps
    /// are finite and strictly increasing.
    pub fn new(stamps: Vec<f64>, poses: Vec<DAffine3>) -> Result<Trajectory> {
        if stamps.len() != poses.len() {
            return Err(Error::format(
                IN_MEMORY,
                format!("{} stamps but {} poses; a trajectory needs one stamp per pose", stamps.len(), poses.len()),
            ));
        }
        for (i, t) in stamps.iter().enumerate() {
            if !t.is_finite() {
                return Err(Error::format(IN_MEMORY, format!("stamp {i} is {t}; stamps must be finite seconds")));
            }
            if i > 0 && *t <= stamps[i - 1] {
                let p = stamps[i - 1];
                return Err(Error::format(
                    IN_MEMORY,
                    format!("stamp {i} ({t} s) is not after stamp {} ({p} s); stamps must increase", i - 1),
                ));
            }
        }
        Ok(Trajectory { stamps, poses, source: None })
    }

    /// Reads a TUM trajectory: one `timestamp tx ty tz qx qy qz qw` line per pose, fields
    /// separated by white space, `#` lines and blank lines skipped. A line with another field
    /// count, a field that is not a finite number, a stamp not after the previous one or a
    /// quaternion whose norm is off 1 by more than [`QUAT_NORM_TOLERANCE`] is an error naming the
    /// file and the line; so is a file without poses.
    pub fn read_tum(path: &Path) -> Result<Trajectory> {
        const FIELDS: [&str; 8] = ["timestamp", "tx", "ty", "tz", "qx", "qy", "qz", "qw"];
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let mut stamps: Vec<f64> = Vec::new();
        let mut poses = Vec::new();
        let mut previous_line = 0;
        for (index, line) in text.lines().enumerate() {
            let number = index + 1;
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let tokens: Vec<&str> = line.split_whitespace().collect();
            if tokens.len() != FIELDS.len() {
                return Err(Error::format(
                    path,
                    format!("line {number}: {} fields; a TUM line has 8: {}", tokens.len(), FIELDS.join(" ")),
                ));
            }
            let mut v = [0.0; 8];
            for (j, token) in tokens.iter().enumerate() {
                v[j] = match token.parse::<f64>() {
                    Ok(x) if x.is_finite() => x,
                    _ => {
                        return Err(Error::format(
                            path,
                            format!(
                                "line {number}: field {} (`{}`) is not a finite number: `{token}`",
                                j + 1,
                                FIELDS[j]
                            ),
                        ))
                    }
                };
            }
            if let Some(&last) = stamps.last() {
                if v[0] <= last {
                    return Err(Error::format(
                        path,
                        format!(
                            "line {number}: timestamp {} is not after the previous one ({last}, line {previous_line}); \
                             stamps must increase",
                            tokens[0]
                        ),
                    ));
                }
            }
            let q = DQuat::from_xyzw(v[4], v[5], v[6], v[7]);
            let norm = q.length();
            if (norm - 1.0).abs() > QUAT_NORM_TOLERANCE {
                return Err(Error::format(
                    path,
                    format!(
                        "line {number}: the quaternion (qx qy qz qw) has norm {norm}, not 1 \
                         (tolerance {QUAT_NORM_TOLERANCE})"
                    ),
                ));
            }
            stamps.push(v[0]);
            poses.push(DAffine3::from_rotation_translation(q / norm, DVec3::new(v[1], v[2], v[3])));
            previous_line = number;
        }
        if poses.is_empty() {
            return Err(Error::format(
                path,
                "no poses: a TUM file has one `timestamp tx ty tz qx qy qz qw` line per pose",
            ));
        }
        Ok(Trajectory { stamps, poses, source: Some(path.to_path_buf()) })
    }

    /// Writes the trajectory as a TUM file (see
    /// [`write_tum_poses`](crate::output::manifest::write_tum_poses)). A pose whose linear part is
    /// not a rotation (within 1e-6) has no quaternion and is an error naming the pose.
    pub fn write_tum(&self, path: &Path) -> Result<()> {
        self.check_counts()?;
        let mut rows = Vec::with_capacity(self.poses.len());
        for (i, (t, pose)) in self.stamps.iter().zip(&self.poses).enumerate() {
            let r = pose.matrix3;
            let off = (r.transpose() * r - DMat3::IDENTITY).to_cols_array().iter().fold(0.0f64, |m, v| m.max(v.abs()));
            if !(off <= 1e-6 && r.determinant() > 0.0) {
                return Err(Error::format(
                    path,
                    format!("pose {i} (t = {t} s) is not rigid: its linear part {r:?} is not a rotation"),
                ));
            }
            let q = DQuat::from_mat3(&r).normalize();
            rows.push((*t, pose.translation.to_array(), q.to_array()));
        }
        write_tum_poses(path, &rows)
    }

    /// Number of poses.
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    /// Whether the trajectory has no poses.
    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// The positions (translations) of the poses, in metres.
    pub fn positions(&self) -> Vec<DVec3> {
        self.poses.iter().map(|p| p.translation).collect()
    }

    /// Length of the polyline through the positions, in metres (evo's `path_length`).
    pub fn path_length(&self) -> f64 {
        self.poses.windows(2).map(|w| (w[1].translation - w[0].translation).length()).sum()
    }

    /// The name errors give this trajectory: its file, or `<trajectory>`.
    fn label(&self) -> PathBuf {
        self.source.clone().unwrap_or_else(|| PathBuf::from(IN_MEMORY))
    }

    fn check_counts(&self) -> Result<()> {
        if self.stamps.len() != self.poses.len() {
            return Err(Error::format(
                self.label(),
                format!(
                    "{} stamps but {} poses; a trajectory needs one stamp per pose",
                    self.stamps.len(),
                    self.poses.len()
                ),
            ));
        }
        Ok(())
    }

    /// The poses at `ids` (repeats allowed, as numpy indexing allows them).
    fn select(&self, ids: &[usize]) -> Trajectory {
        Trajectory {
            stamps: ids.iter().map(|&i| self.stamps[i]).collect(),
            poses: ids.iter().map(|&i| self.poses[i]).collect(),
            source: self.source.clone(),
        }
    }
}

/// Pairs poses of two trajectories by time as evo's `associate_trajectories` does (nearest-time
/// method, no offset): every pose of the trajectory with fewer poses (the estimate when both
/// have as many) is matched with the pose of the other whose stamp is nearest, if that is within
/// `max_diff_s` seconds (a tie goes to the earlier stamp); unmatched poses are dropped. Returns
/// `(reference, estimate)` cut to the matched poses, pose `i` of one matched with pose `i` of the
/// other. No match at all is an error naming both trajectories.
pub fn associate(reference: &Trajectory, estimate: &Trajectory, max_diff_s: f64) -> Result<(Trajectory, Trajectory)> {
    reference.check_counts()?;
    estimate.check_counts()?;
    if !(max_diff_s.is_finite() && max_diff_s >= 0.0) {
        return Err(Error::config(
            estimate.label(),
            "max_diff_s",
            format!(
                "{max_diff_s} is not a time difference; give a finite number of seconds >= 0 (evo's default is 0.01)"
            ),
        ));
    }
    for t in [reference, estimate] {
        if t.is_empty() {
            return Err(Error::format(t.label(), "no poses to associate"));
        }
    }
    let second_longer = estimate.len() > reference.len();
    let (short, long) = if second_longer { (reference, estimate) } else { (estimate, reference) };
    let (ids_short, ids_long) = matching_time_indices(&short.stamps, &long.stamps, max_diff_s);
    if ids_short.is_empty() {
        return Err(Error::format(
            estimate.label(),
            format!(
                "no stamp is within {max_diff_s} s of one in {} ({} s to {} s here, {} s to {} s there)",
                reference.label().display(),
                estimate.stamps[0],
                estimate.stamps[estimate.len() - 1],
                reference.stamps[0],
                reference.stamps[reference.len() - 1],
            ),
        ));
    }
    let (short, long) = (short.select(&ids_short), long.select(&ids_long));
    Ok(if second_longer { (short, long) } else { (long, short) })
}

/// evo's `sync.matching_time_indices` (no offset): indices into `stamps_1` and `stamps_2` of the
/// matched stamps, binary search when `stamps_2` is sorted, linear search when it is not.
fn matching_time_indices(stamps_1: &[f64], stamps_2: &[f64], max_diff: f64) -> (Vec<usize>, Vec<usize>) {
    let (mut ids_1, mut ids_2) = (Vec::new(), Vec::new());
    let sorted = stamps_2.windows(2).all(|w| w[1] >= w[0]);
    if !sorted {
        for (i, &s) in stamps_1.iter().enumerate() {
            let mut best = 0;
            for (j, &t) in stamps_2.iter().enumerate() {
                if (t - s).abs() < (stamps_2[best] - s).abs() {
                    best = j;
                }
            }
            if (stamps_2[best] - s).abs() <= max_diff {
                ids_1.push(i);
                ids_2.push(best);
            }
        }
        return (ids_1, ids_2);
    }
    let last = stamps_2.len() - 1;
    for (i, &s) in stamps_1.iter().enumerate() {
        if s < stamps_2[0] - max_diff || s > stamps_2[last] + max_diff {
            continue;
        }
        // numpy's searchsorted(side="right"), clamped to the last index.
        let j = stamps_2.partition_point(|&t| t <= s).min(last);
        let diff_ub = stamps_2[j] - s;
        let diff_lb = if j > 0 { s - stamps_2[j - 1] } else { f64::INFINITY };
        let best = if diff_ub <= max_diff && diff_ub < diff_lb {
            j
        } else if diff_lb <= max_diff && diff_lb <= diff_ub {
            j - 1
        } else {
            continue;
        };
        ids_1.push(i);
        ids_2.push(best);
    }
    (ids_1, ids_2)
}

/// The least-squares similarity `to ≈ c · R · from + t` between matched point sets (Umeyama,
/// "Least-squares estimation of transformation parameters between two point patterns", IEEE
/// PAMI 1991), as evo's `umeyama_alignment` computes it: `R` a proper rotation (the SVD's last
/// sign flipped when `det U · det V < 0`), `c` = 1 unless `with_scale`. Returns `(R, t, c)`.
/// Different lengths, no points, non-finite points or a covariance of rank below 2 (all points
/// on one line) are errors.
pub fn umeyama(from: &[DVec3], to: &[DVec3], with_scale: bool) -> Result<(DMat3, DVec3, f64)> {
    umeyama_alignment(from, to, with_scale).map_err(|m| Error::Limit(format!("Umeyama alignment: {m}")))
}

fn umeyama_alignment(x: &[DVec3], y: &[DVec3], with_scale: bool) -> std::result::Result<(DMat3, DVec3, f64), String> {
    use nalgebra::{Matrix3, Vector3, SVD};
    if x.len() != y.len() {
        return Err(format!("{} points to align to {} points; the sets must match", x.len(), y.len()));
    }
    if x.is_empty() {
        return Err("no points".into());
    }
    if !x.iter().chain(y).all(|p| p.is_finite()) {
        return Err("a point is not finite".into());
    }
    let n = x.len() as f64;
    let mean_x = x.iter().sum::<DVec3>() / n;
    let mean_y = y.iter().sum::<DVec3>() / n;
    let sigma_x = x.iter().map(|p| (*p - mean_x).length_squared()).sum::<f64>() / n;
    let mut cov = Matrix3::<f64>::zeros();
    for (p, q) in x.iter().zip(y) {
        let (a, b) = (*p - mean_x, *q - mean_y);
        cov += Vector3::new(b.x, b.y, b.z) * Vector3::new(a.x, a.y, a.z).transpose();
    }
    cov /= n;
    let svd = SVD::new(cov, true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err("the SVD of the covariance failed".into());
    };
    let d = svd.singular_values;
    if d.iter().filter(|&&s| s > f64::EPSILON).count() < 2 {
        return Err(format!(
            "degenerate covariance (singular values {:?}): the {} points lie on one line or one spot",
            d.as_slice(),
            x.len()
        ));
    }
    let mut s = Matrix3::<f64>::identity();
    if u.determinant() * v_t.determinant() < 0.0 {
        s[(2, 2)] = -1.0;
    }
    let r = u * s * v_t;
    let c = if with_scale { (d[0] * s[(0, 0)] + d[1] * s[(1, 1)] + d[2] * s[(2, 2)]) / sigma_x } else { 1.0 };
    let r = DMat3::from_cols_slice(r.as_slice());
    Ok((r, mean_y - c * (r * mean_x), c))
}

/// Statistics of a metric's per-pose (APE) or per-pair (RPE) errors, in metres, as evo prints
/// them.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Stats {
    /// Root mean square error.
    pub rmse: f64,
    /// Mean error.
    pub mean: f64,
    /// Median error (the mean of the two middle ones for an even count, as numpy).
    pub median: f64,
    /// Population standard deviation (numpy's `std`, divisor n).
    pub std: f64,
    /// Smallest error.
    pub min: f64,
    /// Largest error.
    pub max: f64,
    /// Sum of squared errors.
    pub sse: f64,
    /// Number of errors: matched poses (APE) or pose pairs (RPE).
    pub pairs: usize,
}

impl Stats {
    /// The statistics of `errors`; `None` when there are none.
    pub fn from_errors(errors: &[f64]) -> Option<Stats> {
        if errors.is_empty() {
            return None;
        }
        let n = errors.len() as f64;
        let sse: f64 = errors.iter().map(|e| e * e).sum();
        let mean = errors.iter().sum::<f64>() / n;
        let mut sorted = errors.to_vec();
        sorted.sort_by(f64::total_cmp);
        let mid = sorted.len() / 2;
        let median = if sorted.len() % 2 == 1 { sorted[mid] } else { (sorted[mid - 1] + sorted[mid]) / 2.0 };
        Some(Stats {
            rmse: (sse / n).sqrt(),
            mean,
            median,
            std: (errors.iter().map(|e| (e - mean) * (e - mean)).sum::<f64>() / n).sqrt(),
            min: sorted[0],
            max: sorted[sorted.len() - 1],
            sse,
            pairs: errors.len(),
        })
    }
}

/// The matched lengths the metrics need: equal, and at least `min` poses.
fn check_matched(reference: &Trajectory, estimate: &Trajectory, min: usize, what: &str) -> Result<()> {
    if reference.len() != estimate.len() {
        return Err(Error::format(
            estimate.label(),
            format!(
                "{} poses against {} in {}; {what} compares matched poses: associate the trajectories first",
                estimate.len(),
                reference.len(),
                reference.label().display()
            ),
        ));
    }
    if estimate.len() < min {
        return Err(Error::format(
            estimate.label(),
            format!("{} matched poses; {what} needs at least {min}", estimate.len()),
        ));
    }
    Ok(())
}

/// Absolute pose error, translation part (`evo_ape`, pose relation `trans_part`): the distance
/// between each matched pair of positions. With `align` the estimate is first moved by the
/// SE(3) Umeyama alignment (no scale) of its positions onto the reference's (`evo_ape -a`).
/// The trajectories must be matched pose for pose ([`associate`]); alignment needs at least 3
/// poses not all on one line.
pub fn ape(reference: &Trajectory, estimate: &Trajectory, align: bool) -> Result<Stats> {
    let what = if align { "aligned APE" } else { "APE" };
    check_matched(reference, estimate, if align { 3 } else { 1 }, what)?;
    let ref_xyz = reference.positions();
    let mut est_xyz = estimate.positions();
    if align {
        let (r, t, _) = umeyama_alignment(&est_xyz, &ref_xyz, false).map_err(|m| {
            Error::format(estimate.label(), format!("cannot align to {}: {m}", reference.label().display()))
        })?;
        est_xyz.iter_mut().for_each(|p| *p = r * *p + t);
    }
    let errors: Vec<f64> = est_xyz.iter().zip(&ref_xyz).map(|(e, r)| (*e - *r).length()).collect();
    Stats::from_errors(&errors).ok_or_else(|| Error::format(estimate.label(), "no poses"))
}

/// The spacing of the pose pairs of [`rpe`] (evo's `--delta` with `--delta_unit`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Delta {
    /// Every `n`-th pose: pairs `(0, n), (n, 2n), …` (`--delta_unit f`), `n` >= 1.
    Frames(usize),
    /// Consecutive stretches of path: a pair ends at the first pose where the path travelled
    /// since the pair's start reaches the distance, and the next pair starts there
    /// (`--delta_unit m`), metres >= 0.
    Metres(f64),
}

/// Which trajectory's path chooses the pose pairs for [`Delta::Metres`] (frame pairs are the
/// same either way).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PairsFrom {
    /// The estimate's path: evo's default.
    #[default]
    Estimate,
    /// The reference's path: `evo_rpe --pairs_from_reference`.
    Reference,
}

/// The index pairs `(i, j)` evo's RPE compares for `delta` on `trajectory`, consecutive pairs
/// (evo's default, no `--all_pairs`): `filter_pairs_by_index` for frames,
/// `filter_pairs_by_path` for metres. A delta outside its range, or one that gives no pair
/// (longer than the trajectory), is an error.
pub fn pose_pairs(trajectory: &Trajectory, delta: Delta) -> Result<Vec<(usize, usize)>> {
    let n = trajectory.len();
    let ids: Vec<usize> = match delta {
        Delta::Frames(0) => {
            return Err(Error::config(trajectory.label(), "delta", "0 frames; the frame delta must be at least 1"))
        }
        Delta::Frames(step) => (0..n).step_by(step).collect(),
        Delta::Metres(d) if !(d.is_finite() && d >= 0.0) => {
            return Err(Error::config(
                trajectory.label(),
                "delta",
                format!("{d} m; the path delta must be finite and >= 0"),
            ))
        }
        Delta::Metres(d) => {
            let mut ids = Vec::new();
            if n > 0 {
                ids.push(0);
            }
            let mut path = 0.0;
            for i in 1..n {
                path += (trajectory.poses[i].translation - trajectory.poses[i - 1].translation).length();
                if path >= d {
                    ids.push(i);
                    path = 0.0;
                }
            }
            ids
        }
    };
    let pairs: Vec<(usize, usize)> = ids.windows(2).map(|w| (w[0], w[1])).collect();
    if pairs.is_empty() {
        let spacing = match delta {
            Delta::Frames(f) => format!("{f} frames"),
            Delta::Metres(m) => format!("{m} m"),
        };
        return Err(Error::config(
            trajectory.label(),
            "delta",
            format!(
                "{spacing} gives no pose pair on {n} poses ({:.3} m of path); use a smaller delta",
                trajectory.path_length()
            ),
        ));
    }
    Ok(pairs)
}

/// The inverse of a rigid pose, as evo's `se3_inverse` (transpose of the rotation).
fn rigid_inverse(p: &DAffine3) -> DAffine3 {
    let r_t = p.matrix3.transpose();
    DAffine3 { matrix3: r_t, translation: -(r_t * p.translation) }
}

/// Relative pose error, translation part (`evo_rpe`, pose relation `trans_part`, consecutive
/// pairs): for each pair `(i, j)` of [`pose_pairs`] on the trajectory `pairs_from` names, the
/// length of the translation of `E = (Q_i⁻¹ Q_j)⁻¹ (P_i⁻¹ P_j)`, `Q` the reference and `P` the
/// estimate. The trajectories must be matched pose for pose ([`associate`]); alignment is not
/// needed, since a rigid motion of the estimate leaves every `P_i⁻¹ P_j` unchanged.
pub fn rpe(reference: &Trajectory, estimate: &Trajectory, delta: Delta, pairs_from: PairsFrom) -> Result<Stats> {
    check_matched(reference, estimate, 2, "RPE")?;
    let chooser = match pairs_from {
        PairsFrom::Estimate => estimate,
        PairsFrom::Reference => reference,
    };
    let pairs = pose_pairs(chooser, delta)?;
    let (q, p) = (&reference.poses, &estimate.poses);
    let errors: Vec<f64> = pairs
        .iter()
        .map(|&(i, j)| {
            let q_rel = rigid_inverse(&q[i]) * q[j];
            let p_rel = rigid_inverse(&p[i]) * p[j];
            (rigid_inverse(&q_rel) * p_rel).translation.length()
        })
        .collect();
    Stats::from_errors(&errors).ok_or_else(|| Error::format(estimate.label(), "no pose pairs"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assert_close(got: f64, want: f64, tol: f64, what: &str) {
        assert!((got - want).abs() <= tol, "{what}: got {got}, want {want} (tolerance {tol})");
    }

    fn straight_line(n: usize, step_m: f64) -> Trajectory {
        let stamps = (0..n).map(|i| i as f64 * 0.1).collect();
        let poses = (0..n).map(|i| DAffine3::from_translation(DVec3::new(i as f64 * step_m, 0.0, 0.0))).collect();
        Trajectory::new(stamps, poses).unwrap()
    }

    /// Poses turning, climbing and rolling, for round trips and alignments.
    fn winding(n: usize) -> Trajectory {
        let stamps = (0..n).map(|i| 100.0 + i as f64 * 0.05).collect();
        let poses = (0..n)
            .map(|i| {
                let a = i as f64 * 0.2;
                DAffine3::from_rotation_translation(
                    DQuat::from_euler(glam::EulerRot::ZYX, a, 0.1 * a.sin(), 0.05 * a.cos()),
                    DVec3::new(3.0 * a.cos(), 2.0 * a.sin(), 0.3 * (0.5 * a).sin()),
                )
            })
            .collect();
        Trajectory::new(stamps, poses).unwrap()
    }

    fn moved(t: &Trajectory, by: DAffine3) -> Trajectory {
        Trajectory { poses: t.poses.iter().map(|p| by * *p).collect(), ..t.clone() }
    }

    #[test]
    fn tum_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("poses.txt");
        let t = winding(40);
        t.write_tum(&path).unwrap();
        let back = Trajectory::read_tum(&path).unwrap();
        assert_eq!(back.source.as_deref(), Some(path.as_path()));
        assert_eq!(back.len(), 40);
        for (i, (a, b)) in t.poses.iter().zip(&back.poses).enumerate() {
            assert_close(back.stamps[i], t.stamps[i], 1e-9, "stamp");
            // Six printed decimals: translation within 5e-7 m, rotation within a few 1e-6.
            assert!((a.translation - b.translation).abs().max_element() <= 5.1e-7, "pose {i}: {a:?} vs {b:?}");
            assert!(a.matrix3.abs_diff_eq(b.matrix3, 5e-6), "pose {i}: {a:?} vs {b:?}");
        }
        assert_close(back.path_length(), t.path_length(), 1e-5, "path length");
    }

    #[test]
    fn write_rejects_a_pose_that_is_not_rigid() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("scaled.txt");
        let t = Trajectory::new(vec![0.0], vec![DAffine3::from_scale(DVec3::splat(2.0))]).unwrap();
        let err = t.write_tum(&path).unwrap_err().to_string();
        assert!(err.contains("scaled.txt") && err.contains("pose 0") && err.contains("not rigid"), "{err}");
    }

    #[test]
    fn path_length_of_a_line() {
        assert_close(straight_line(11, 0.25).path_length(), 2.5, 1e-12, "path length");
    }

    #[test]
    fn bad_files_name_file_and_line() {
        let dir = tempfile::tempdir().unwrap();
        let good = "0.0 0 0 0 0 0 0 1\n";
        let cases = [
            ("fields.txt", format!("# header\n{good}0.1 1 2 3 0 0 0\n"), "line 3", "7 fields"),
            ("number.txt", format!("{good}0.1 1 2 x 0 0 0 1\n"), "line 2", "`tz`"),
            ("nan.txt", format!("{good}0.1 1 NaN 3 0 0 0 1\n"), "line 2", "not a finite number"),
            ("order.txt", format!("{good}0.1 0 0 0 0 0 0 1\n\n0.1 0 0 0 0 0 0 1\n"), "line 4", "not after"),
            ("quat.txt", format!("{good}0.1 0 0 0 0 0 0.1 0.9\n"), "line 2", "norm"),
            ("empty.txt", "# only a header\n\n".to_string(), "no poses", "TUM"),
        ];
        for (name, text, where_, what) in cases {
            let path = dir.path().join(name);
            std::fs::write(&path, text).unwrap();
            let err = Trajectory::read_tum(&path).unwrap_err().to_string();
            assert!(err.contains(name) && err.contains(where_) && err.contains(what), "{name}: {err}");
        }
        let missing = dir.path().join("missing.txt");
        let err = Trajectory::read_tum(&missing).unwrap_err();
        assert!(matches!(err, Error::Io { .. }) && err.to_string().contains("missing.txt"), "{err}");
    }

    #[test]
    fn reading_normalises_a_slightly_long_quaternion() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("q.txt");
        std::fs::write(&path, "1.0 0 0 0 0 0 0.7072 0.7072\n").unwrap();
        let t = Trajectory::read_tum(&path).unwrap();
        let want = DMat3::from_rotation_z(std::f64::consts::FRAC_PI_2);
        assert!(t.poses[0].matrix3.abs_diff_eq(want, 1e-12), "{:?}", t.poses[0].matrix3);
    }

    #[test]
    fn new_rejects_mismatched_or_unordered_stamps() {
        assert!(Trajectory::new(vec![0.0, 1.0], vec![DAffine3::IDENTITY]).is_err());
        let err = Trajectory::new(vec![0.0, 0.0], vec![DAffine3::IDENTITY; 2]).unwrap_err().to_string();
        assert!(err.contains("stamp 1"), "{err}");
    }

    /// Hand-worked evo matching: equal counts, so the estimate's stamps are looked up in the
    /// reference's. 0.004 → 0.0, 0.096 → 0.1, 0.25 is 0.05 from both neighbours (> 0.01: dropped),
    /// 0.305 → 0.3, 0.5 is past the last reference stamp + 0.01 (dropped).
    #[test]
    fn association_follows_evo() {
        let line = |stamps: &[f64]| {
            let poses = (0..stamps.len()).map(|i| DAffine3::from_translation(DVec3::X * i as f64)).collect();
            Trajectory::new(stamps.to_vec(), poses).unwrap()
        };
        let reference = line(&[0.0, 0.1, 0.2, 0.3, 0.4]);
        let estimate = line(&[0.004, 0.096, 0.25, 0.305, 0.5]);
        let (r, e) = associate(&reference, &estimate, 0.01).unwrap();
        assert_eq!(r.stamps, vec![0.0, 0.1, 0.3]);
        assert_eq!(e.stamps, vec![0.004, 0.096, 0.305]);
        assert_eq!(e.positions(), vec![DVec3::ZERO, DVec3::X, DVec3::X * 3.0]);

        // A tie (0.375 is 0.125 from 0.25 and from 0.5) goes to the earlier stamp. The estimate
        // is the shorter one here, so its stamp is looked up in the reference's.
        let reference = line(&[0.0, 0.25, 0.5, 0.75]);
        let (r, e) = associate(&reference, &line(&[0.375]), 0.125).unwrap();
        assert_eq!((r.stamps, e.stamps), (vec![0.25], vec![0.375]));

        // The shorter reference is looked up in the longer estimate: both reference stamps
        // match, the estimate's extra poses go.
        let (r, e) = associate(&line(&[1.0, 2.0]), &line(&[0.0, 0.999, 1.5, 2.002, 3.0]), 0.01).unwrap();
        assert_eq!((r.stamps, e.stamps), (vec![1.0, 2.0], vec![0.999, 2.002]));

        let err = associate(&line(&[0.0, 0.1]), &line(&[5.0]), 0.01).unwrap_err().to_string();
        assert!(err.contains("no stamp is within 0.01 s"), "{err}");
        assert!(associate(&line(&[0.0]), &line(&[0.0]), f64::NAN).is_err());
    }

    /// A known rotation (0.7 rad about (1, 2, -0.5)), translation (0.3, -1.2, 2.5) and scale 1.7
    /// come back to 1e-9 from 40 points.
    #[test]
    fn umeyama_recovers_a_known_transform() {
        let from = winding(40).positions();
        let r = DMat3::from_axis_angle(DVec3::new(1.0, 2.0, -0.5).normalize(), 0.7);
        let t = DVec3::new(0.3, -1.2, 2.5);
        let rigid: Vec<DVec3> = from.iter().map(|p| r * *p + t).collect();
        let (r_got, t_got, c) = umeyama(&from, &rigid, false).unwrap();
        assert!(r_got.abs_diff_eq(r, 1e-9), "{r_got:?} vs {r:?}");
        assert!(t_got.abs_diff_eq(t, 1e-9), "{t_got:?}");
        assert_eq!(c, 1.0);

        let scaled: Vec<DVec3> = from.iter().map(|p| 1.7 * (r * *p) + t).collect();
        let (r_got, t_got, c) = umeyama(&from, &scaled, true).unwrap();
        assert!(r_got.abs_diff_eq(r, 1e-9) && t_got.abs_diff_eq(t, 1e-9), "{r_got:?} {t_got:?}");
        assert_close(c, 1.7, 1e-9, "scale");

        // A mirrored copy still gives a proper rotation (det +1), not the reflection.
        let mirrored: Vec<DVec3> = from.iter().map(|p| DVec3::new(p.x, p.y, -p.z)).collect();
        let (r_got, _, _) = umeyama(&from, &mirrored, false).unwrap();
        assert_close(r_got.determinant(), 1.0, 1e-12, "det R");
    }

    #[test]
    fn umeyama_rejects_degenerate_input() {
        let line = straight_line(10, 0.1).positions();
        let err = umeyama(&line, &line, false).unwrap_err().to_string();
        assert!(err.contains("degenerate"), "{err}");
        assert!(umeyama(&line, &line[1..], false).is_err());
        assert!(umeyama(&[], &[], false).is_err());
    }

    /// A reference on a circle of radius 2 about the z axis (with some height), the estimate the
    /// same turned 0.3 rad about z: every position is off by the chord 2 · 2 · sin(0.15) =
    /// 0.597753 m unaligned, 0 aligned. Shifted by (0.3, −0.4, 0) instead: off by 0.5 m.
    #[test]
    fn ape_of_a_rigidly_moved_estimate() {
        let n = 50;
        let stamps: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let poses = (0..n)
            .map(|i| {
                let a = i as f64 * 0.1;
                DAffine3::from_rotation_translation(
                    DQuat::from_rotation_z(a),
                    DVec3::new(2.0 * a.cos(), 2.0 * a.sin(), 0.2 * a.sin()),
                )
            })
            .collect();
        let reference = Trajectory::new(stamps, poses).unwrap();

        let turned = moved(&reference, DAffine3::from_rotation_z(0.3));
        let chord = 4.0 * 0.15f64.sin();
        let s = ape(&reference, &turned, false).unwrap();
        assert_eq!(s.pairs, n);
        for (v, name) in [(s.rmse, "rmse"), (s.mean, "mean"), (s.median, "median"), (s.min, "min"), (s.max, "max")] {
            assert_close(v, chord, 1e-12, name);
        }
        assert_close(s.std, 0.0, 1e-12, "std");
        assert_close(s.sse, n as f64 * chord * chord, 1e-10, "sse");

        let shifted = moved(&reference, DAffine3::from_translation(DVec3::new(0.3, -0.4, 0.0)));
        let s = ape(&reference, &shifted, false).unwrap();
        assert_close(s.rmse, 0.5, 1e-12, "rmse");
        assert_close(s.max, 0.5, 1e-12, "max");

        let general = DAffine3::from_rotation_translation(
            DQuat::from_axis_angle(DVec3::new(0.3, -1.0, 2.0).normalize(), 1.1),
            DVec3::new(5.0, -3.0, 1.0),
        );
        for est in [turned, shifted, moved(&reference, general)] {
            let s = ape(&reference, &est, true).unwrap();
            assert!(s.max < 1e-9, "aligned APE {s:?}");
        }
    }

    #[test]
    fn ape_needs_matched_poses() {
        let t = winding(10);
        let short = Trajectory { source: Some("est.txt".into()), ..winding(9) };
        let err = ape(&t, &short, false).unwrap_err().to_string();
        assert!(err.contains("est.txt") && err.contains("associate"), "{err}");
        let two = winding(2);
        let err = ape(&two, &two, true).unwrap_err().to_string();
        assert!(err.contains("at least 3"), "{err}");
        let line = straight_line(5, 0.1);
        let err = ape(&line, &line, true).unwrap_err().to_string();
        assert!(err.contains("cannot align") && err.contains("degenerate"), "{err}");
    }

    /// Statistics as numpy gives them for [3, 1, 4, 1]: mean 2.25, median (1 + 3) / 2 = 2,
    /// population std √(((0.75)² + 2 (1.25)² + (1.75)²) / 4) = √1.6875, sse 27, rmse √6.75.
    #[test]
    fn stats_as_numpy() {
        let s = Stats::from_errors(&[3.0, 1.0, 4.0, 1.0]).unwrap();
        assert_eq!((s.mean, s.median, s.min, s.max, s.sse, s.pairs), (2.25, 2.0, 1.0, 4.0, 27.0, 4));
        assert_close(s.std, 1.6875f64.sqrt(), 1e-15, "std");
        assert_close(s.rmse, 6.75f64.sqrt(), 1e-15, "rmse");
        assert_eq!(Stats::from_errors(&[2.0, 5.0, 1.0]).unwrap().median, 2.0);
        assert!(Stats::from_errors(&[]).is_none());
    }

    /// The reference drives a straight line, 0.1 m per pose, 101 poses. The estimate's every step
    /// is 0.102 m forward and then a 0.01 rad left turn. Frames(1): each step's error is the
    /// 0.002 m excess. Metres(1.0), pairs on the estimate (0.102 m steps: 9 steps 0.918 m, 10
    /// steps 1.02 m), so pairs span 10 steps; the estimate's relative translation over them is
    /// Σ_{k<10} 0.102 (cos 0.01k, sin 0.01k) = 0.102 · sin(0.05)/sin(0.005) · (cos 0.045,
    /// sin 0.045) = (1.018547, 0.045866), the reference's (1, 0): error 0.0494737 m.
    /// Metres(0.95) on the reference (9 steps 0.9 m, 10 steps 1.0 m) picks the same pairs.
    #[test]
    fn rpe_of_a_constant_drift() {
        let reference = straight_line(101, 0.1);
        let step = DAffine3::from_translation(DVec3::new(0.102, 0.0, 0.0)) * DAffine3::from_rotation_z(0.01);
        let mut poses =
            vec![DAffine3::from_rotation_translation(DQuat::from_rotation_z(0.4), DVec3::new(1.0, 2.0, 3.0))];
        for _ in 1..101 {
            poses.push(*poses.last().unwrap() * step);
        }
        let estimate = Trajectory::new(reference.stamps.clone(), poses).unwrap();

        let s = rpe(&reference, &estimate, Delta::Frames(1), PairsFrom::Estimate).unwrap();
        assert_eq!(s.pairs, 100);
        assert_close(s.rmse, 0.002, 1e-12, "frames rmse");
        assert_close(s.min, 0.002, 1e-12, "frames min");
        assert_close(s.max, 0.002, 1e-12, "frames max");

        let want = (DVec3::new(0.102 * 0.05f64.sin() / 0.005f64.sin(), 0.0, 0.0).length()
            * DVec3::new(0.045f64.cos(), 0.045f64.sin(), 0.0)
            - DVec3::X)
            .length();
        assert_close(want, 0.049473717682230384, 1e-15, "hand value");
        assert_eq!(
            pose_pairs(&estimate, Delta::Metres(1.0)).unwrap(),
            (0..10).map(|k| (10 * k, 10 * k + 10)).collect::<Vec<_>>()
        );
        let s = rpe(&reference, &estimate, Delta::Metres(1.0), PairsFrom::Estimate).unwrap();
        assert_eq!(s.pairs, 10);
        assert_close(s.rmse, want, 1e-12, "metres rmse");
        assert_close(s.min, want, 1e-12, "metres min");
        assert_close(s.max, want, 1e-12, "metres max");
        let s = rpe(&reference, &estimate, Delta::Metres(0.95), PairsFrom::Reference).unwrap();
        assert_eq!(s.pairs, 10);
        assert_close(s.mean, want, 1e-12, "reference pairs");

        // A rigid motion of the estimate changes nothing.
        let far = moved(&estimate, DAffine3::from_rotation_translation(DQuat::from_rotation_x(1.0), DVec3::splat(7.0)));
        assert_close(rpe(&reference, &far, Delta::Frames(1), PairsFrom::Estimate).unwrap().rmse, 0.002, 1e-12, "moved");
    }

    /// evo's `filter_pairs_by_path` by hand, on positions along x 0, 0.5, 0.25, 0.75, 0.5, 0.625,
    /// 0.75, 1.75, 2.0 (steps 0.5, 0.25, 0.5, 0.25, 0.125, 0.125, 1, 0.25; exact in binary) with
    /// delta 0.75 m: path since the last pair end 0.5, 0.75 ≥ 0.75 → end 2; 0.5, 0.75 → end 4;
    /// 0.125, 0.25, 1.25 → end 7; 0.25 < 0.75 (no end). Pairs (0,2), (2,4), (4,7): travelled
    /// path, not displacement (0 → 2 is 0.25 m apart). Frames(3) on the 9 poses: (0,3), (3,6).
    #[test]
    fn pairs_by_path_as_evo() {
        let xs = [0.0, 0.5, 0.25, 0.75, 0.5, 0.625, 0.75, 1.75, 2.0];
        let poses = xs.iter().map(|&x| DAffine3::from_translation(DVec3::new(x, 0.0, 0.0))).collect();
        let t = Trajectory::new((0..9).map(f64::from).collect(), poses).unwrap();
        assert_eq!(pose_pairs(&t, Delta::Metres(0.75)).unwrap(), vec![(0, 2), (2, 4), (4, 7)]);
        assert_eq!(pose_pairs(&t, Delta::Frames(3)).unwrap(), vec![(0, 3), (3, 6)]);
        assert_eq!(pose_pairs(&t, Delta::Frames(8)).unwrap(), vec![(0, 8)]);
        let err = pose_pairs(&t, Delta::Frames(9)).unwrap_err().to_string();
        assert!(err.contains("no pose pair"), "{err}");
        let err = pose_pairs(&t, Delta::Metres(5.0)).unwrap_err().to_string();
        assert!(err.contains("`delta`") && err.contains("3.000 m of path"), "{err}");
        assert!(pose_pairs(&t, Delta::Frames(0)).is_err());
        assert!(pose_pairs(&t, Delta::Metres(-1.0)).is_err());
    }

    /// tests/data/trajectory/{reference,estimate}.txt against the figures evo 1.38.1 gives for
    /// them (evo.json, with the commands; `tests/python/test_trajectory_metrics.py` re-runs evo
    /// on the same files and regenerates them).
    #[test]
    fn fixture_matches_evo() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/trajectory");
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("evo.json")).unwrap()).unwrap();
        let reference = Trajectory::read_tum(&dir.join("reference.txt")).unwrap();
        let estimate = Trajectory::read_tum(&dir.join("estimate.txt")).unwrap();
        let (r, e) = associate(&reference, &estimate, json["max_diff_s"].as_f64().unwrap()).unwrap();
        assert_eq!(r.len() as u64, json["associated_poses"].as_u64().unwrap());
        let cases = [
            ("ape", ape(&r, &e, false).unwrap(), None),
            ("ape_aligned", ape(&r, &e, true).unwrap(), None),
            (
                "rpe_10_frames",
                rpe(&r, &e, Delta::Frames(10), PairsFrom::Estimate).unwrap(),
                Some(pose_pairs(&e, Delta::Frames(10)).unwrap()),
            ),
            (
                "rpe_1_m",
                rpe(&r, &e, Delta::Metres(1.0), PairsFrom::Estimate).unwrap(),
                Some(pose_pairs(&e, Delta::Metres(1.0)).unwrap()),
            ),
            (
                "rpe_1_m_pairs_from_reference",
                rpe(&r, &e, Delta::Metres(1.0), PairsFrom::Reference).unwrap(),
                Some(pose_pairs(&r, Delta::Metres(1.0)).unwrap()),
            ),
        ];
        for (name, ours, pairs) in cases {
            let evo = &json["metrics"][name];
            println!("{name} ({}):\n  evo  {evo}\n  ours {ours:?}", evo["command"]);
            assert_eq!(ours.pairs as u64, evo["pairs"].as_u64().unwrap(), "{name}: pairs");
            if let Some(pairs) = pairs {
                let ends: Vec<u64> = pairs.iter().map(|&(_, j)| j as u64).collect();
                let want: Vec<u64> = evo["pair_ends"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
                assert_eq!(ends, want, "{name}: pair ends");
            }
            let fields = [
                ("rmse", ours.rmse),
                ("mean", ours.mean),
                ("median", ours.median),
                ("std", ours.std),
                ("min", ours.min),
                ("max", ours.max),
                ("sse", ours.sse),
            ];
            for (key, got) in fields {
                let want = evo[key].as_f64().unwrap();
                assert!((got - want).abs() <= 1e-9 * want.abs(), "{name}.{key}: ours {got}, evo {want}");
            }
        }
    }
}
