//! Iterative Closest Point: aligns a source cloud to a target cloud by alternating closest-point
//! correspondences and a least-squares rigid step, with Open3D's `registration_icp` semantics.
//!
//! ICP minimises `E(R, t) = 1/N Σ ‖x_i − (R p_i + t)‖²` over the correspondences `(p_i, x_i)`,
//! where `x_i` is the target point nearest to the transformed source point `R p_i + t`. Each
//! iteration (as Open3D's `RegistrationICP`):
//!
//! 1. every transformed source point takes its nearest target point (from a k-d tree built once
//!    per [`Target`]) if it is closer than `max_correspondence_m` (strictly, as Open3D's hybrid
//!    search); optionally only the best `trim` fraction of those by distance is kept;
//! 2. a step `ΔT` is estimated from the correspondences and applied on the left, `T ← ΔT·T`:
//!    - [`Metric::PointToPoint`]: the closed form of Arun / Kabsch / Umeyama (SVD of the 3×3
//!      cross-covariance, reflection guarded); in planar mode the 2-D closed form;
//!    - [`Metric::PointToPlane`]: residuals `r_i = (p_i − x_i)·n_i` on the target normals,
//!      linearised in the small angles and solved as the 6×6 normal equations `JᵀJ ξ = −Jᵀr`
//!      with `ξ = (roll, pitch, yaw, x, y, z)` and `ΔR = Rz(yaw) Ry(pitch) Rx(roll)` (Open3D's
//!      `TransformVector6dToMatrix4d`); in planar mode point-to-line with a 3×3 system in
//!      `(yaw, x, y)`;
//! 3. the correspondences are searched again at the new pose; `fitness` = correspondences within
//!    the distance / source points, `inlier_rmse` = √(mean squared correspondence distance). The
//!    loop stops when both `|Δfitness| < relative_fitness` and `|Δrmse| < relative_rmse`, or
//!    after `max_iterations` steps. The reported fitness and RMSE are those after the last step.
//!
//! With `trim = 1` and `voxel_m = 0` this is Open3D's algorithm step for step, so the poses agree
//! with `open3d.pipelines.registration.registration_icp` on the same clouds (and, for
//! point-to-plane, the same normals) to rounding. Beyond Open3D, a match is refused
//! ([`Failure`]) when it ends with too few correspondences, a fitness below `min_fitness`, a
//! singular system or a non-finite pose, so a wrong pose is never presented as a success.
//!
//! Planar mode is for planar (2-D) lidar scans, whose points all have z = 0 in the scan's own
//! frame: z is ignored, the k-d tree is 2-D, normals are 2-D (perpendicular to the PCA line of
//! the xy neighbourhood) and the motion is SE(2) (x, y, yaw; z, roll and pitch stay as the
//! initial guess has them, 0 for scan to scan).

use std::borrow::Cow;
use std::fmt;
use std::path::Path;

use glam::{DAffine3, DMat3, DVec2, DVec3};
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};
use rayon::prelude::*;

use crate::error::{Error, Result};

/// The "file" named in configuration errors of ICP parameters.
const SOURCE: &str = "<icp>";

/// From this many query points on, the correspondence search runs on rayon's pool; below, the
/// fork/join overhead costs more than the second core gains (a query takes about 70 ns).
const PAR_MIN_POINTS: usize = 2048;

/// From this many points on, normal estimation runs on rayon's pool (a point takes about 0.5 µs).
const PAR_MIN_NORMALS: usize = 512;

/// The largest `normal_max_nn` accepted (each neighbourhood query holds that many results).
pub const MAX_NORMAL_NN: usize = 1024;

/// Which error ICP minimises.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Metric {
    /// Point-to-point, `Σ‖x_i − (R p_i + t)‖²`, solved in closed form each step (Open3D's
    /// `TransformationEstimationPointToPoint`).
    PointToPoint,
    /// Point-to-plane, `Σ((R p_i + t − x_i)·n_i)²` on the target normals `n_i`, linearised
    /// each step (Open3D's `TransformationEstimationPointToPlane`); point-to-line in planar mode.
    PointToPlane,
}

/// The parameters of one ICP match, declared once: each field's doc gives its meaning, unit,
/// default ([`IcpParams::DEFAULT`]) and allowed range ([`IcpParams::check`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IcpParams {
    /// The error minimised. Default point-to-point.
    pub metric: Metric,
    /// Planar (2-D) mode: z is ignored, the motion is SE(2) and normals are 2-D. Default false.
    pub planar: bool,
    /// Only a target point closer than this (m, strictly) is a correspondence (Open3D's
    /// `max_correspondence_distance`). Default 0.5; must be positive and finite.
    pub max_correspondence_m: f64,
    /// Fraction of the correspondences kept for the step, the closest ones (trimmed ICP):
    /// 1 keeps all (Open3D). Default 1; allowed (0, 1].
    pub trim: f64,
    /// The most steps (Open3D's `max_iteration`). Default 30; at least 1.
    pub max_iterations: u32,
    /// Stop when the fitness changes by less than this in one step (and the RMSE by less than
    /// `relative_rmse`). Default 1e-6; finite, ≥ 0.
    pub relative_fitness: f64,
    /// Stop when the inlier RMSE changes by less than this (m) in one step (and the fitness by
    /// less than `relative_fitness`). Default 1e-6; finite, ≥ 0.
    pub relative_rmse: f64,
    /// Side (m) of the voxels the source is sub-sampled with ([`voxel_downsample`]) before
    /// matching; 0 = use every source point. Default 0; finite, ≥ 0.
    pub voxel_m: f64,
    /// Radius (m) of the neighbourhood a target normal is estimated from (hybrid search with
    /// `normal_max_nn`, as Open3D's `KDTreeSearchParamHybrid`). Used by point-to-plane only.
    /// Default 0.5; positive and finite.
    pub normal_radius_m: f64,
    /// The most neighbours (the point itself included) a target normal is estimated from.
    /// Default 30; allowed 3 to [`MAX_NORMAL_NN`].
    pub normal_max_nn: usize,
    /// A match with fewer correspondences than this (at the end or during the iterations)
    /// fails; never less than the degrees of freedom of the step (3 for point-to-point, 6 for
    /// point-to-plane; 2 and 3 in planar mode). Also the fewest points a source or target may
    /// have. Default 10.
    pub min_correspondences: usize,
    /// A match whose final fitness is below this fails. Default 0.3; allowed [0, 1].
    pub min_fitness: f64,
}

impl IcpParams {
    /// Open3D's `registration_icp` defaults (point-to-point, 30 iterations, 1e-6 / 1e-6) with a
    /// 0.5 m correspondence distance, no trimming and no sub-sampling.
    pub const DEFAULT: Self = Self {
        metric: Metric::PointToPoint,
        planar: false,
        max_correspondence_m: 0.5,
        trim: 1.0,
        max_iterations: 30,
        relative_fitness: 1e-6,
        relative_rmse: 1e-6,
        voxel_m: 0.0,
        normal_radius_m: 0.5,
        normal_max_nn: 30,
        min_correspondences: 10,
        min_fitness: 0.3,
    };

    /// Planar lidar scan to scan: point-to-line, SE(2), normals from 0.2 m neighbourhoods.
    pub const PLANAR: Self = Self { metric: Metric::PointToPlane, planar: true, normal_radius_m: 0.2, ..Self::DEFAULT };

    /// 3-D lidar (VLP-16 class) scan to scan: point-to-plane, the source sub-sampled by 0.3 m
    /// voxels, 1 m correspondence distance, normals from 1 m neighbourhoods.
    pub const LIDAR_3D: Self = Self {
        metric: Metric::PointToPlane,
        max_correspondence_m: 1.0,
        voxel_m: 0.3,
        normal_radius_m: 1.0,
        ..Self::DEFAULT
    };

    /// Refuses a value outside its range with a [`Error::Config`] naming the field and what is
    /// allowed.
    pub fn check(&self) -> Result<()> {
        let bad = |key: &str, message: String| Err(Error::config(Path::new(SOURCE), key, message));
        let p = self;
        if !(p.max_correspondence_m.is_finite() && p.max_correspondence_m > 0.0) {
            return bad(
                "max_correspondence_m",
                format!("{}: must be a positive, finite distance in m", p.max_correspondence_m),
            );
        }
        if !(p.trim > 0.0 && p.trim <= 1.0) {
            return bad("trim", format!("{}: the fraction of correspondences kept must be in (0, 1]", p.trim));
        }
        if p.max_iterations == 0 {
            return bad("max_iterations", "0: at least 1 iteration is needed".into());
        }
        for (key, v) in [("relative_fitness", p.relative_fitness), ("relative_rmse", p.relative_rmse)] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(key, format!("{v}: must be finite and ≥ 0"));
            }
        }
        if !(p.voxel_m.is_finite() && p.voxel_m >= 0.0) {
            return bad("voxel_m", format!("{}: must be a finite voxel side ≥ 0 m (0 = no sub-sampling)", p.voxel_m));
        }
        if !(p.normal_radius_m.is_finite() && p.normal_radius_m > 0.0) {
            return bad("normal_radius_m", format!("{}: must be a positive, finite radius in m", p.normal_radius_m));
        }
        if !(3..=MAX_NORMAL_NN).contains(&p.normal_max_nn) {
            return bad("normal_max_nn", format!("{}: allowed 3 to {MAX_NORMAL_NN} neighbours", p.normal_max_nn));
        }
        if !(0.0..=1.0).contains(&p.min_fitness) {
            return bad("min_fitness", format!("{}: a fitness is a fraction in [0, 1]", p.min_fitness));
        }
        Ok(())
    }

    /// Degrees of freedom of one step: the fewest correspondences it needs.
    fn dof(&self) -> usize {
        match (self.metric, self.planar) {
            (Metric::PointToPoint, true) => 2,
            (Metric::PointToPoint, false) => 3,
            (Metric::PointToPlane, true) => 3,
            (Metric::PointToPlane, false) => 6,
        }
    }

    /// The fewest correspondences (and source or target points) a match accepts.
    fn min_points(&self) -> usize {
        self.min_correspondences.max(self.dof())
    }
}

impl Default for IcpParams {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// The k-d tree of a target: 2-D in planar mode, 3-D otherwise.
enum Tree {
    /// Over (x, y).
    Planar(ImmutableKdTree<f64, 2>),
    /// Over (x, y, z).
    Spatial(ImmutableKdTree<f64, 3>),
}

impl Tree {
    /// The tree over `points` (their xy in planar mode); the points must be finite and non-empty.
    fn build(points: &[DVec3], planar: bool) -> Result<Tree> {
        let fail = |e: kiddo::kd_tree::ConstructionError| Error::Limit(format!("ICP k-d tree: {e}"));
        Ok(if planar {
            let xy: Vec<[f64; 2]> = points.iter().map(|p| [p.x, p.y]).collect();
            Tree::Planar(ImmutableKdTree::new_from_slice(&xy).map_err(fail)?)
        } else {
            let xyz: Vec<[f64; 3]> = points.iter().map(|p| p.to_array()).collect();
            Tree::Spatial(ImmutableKdTree::new_from_slice(&xyz).map_err(fail)?)
        })
    }

    /// Index and squared distance of the point nearest to each of `queries`, into `out`.
    fn nearest_all(&self, queries: &[DVec3], out: &mut [(u32, f64)]) {
        match self {
            Tree::Planar(t) => for_each_query(queries, out, |p| {
                let r = t.query(&[p.x, p.y]).nearest_one::<SquaredEuclidean<f64>>().execute();
                (r.item, r.distance)
            }),
            Tree::Spatial(t) => for_each_query(queries, out, |p| {
                let r = t.query(&p.to_array()).nearest_one::<SquaredEuclidean<f64>>().execute();
                (r.item, r.distance)
            }),
        }
    }

    /// The at most `max_nn` points nearest to `q` closer than `radius` (strictly), as (squared
    /// distance, index) in no order, into `out`: Open3D's `SearchHybrid`. One radius visit, then
    /// the `max_nn` nearest selected (ties at the last distance by index); several times faster
    /// than kiddo's bounded k-nearest query for k = 30.
    fn hybrid(&self, q: DVec3, radius: f64, max_nn: usize, out: &mut Vec<(f64, u32)>) {
        let r2 = radius * radius;
        out.clear();
        let mut keep = |d2: f64, item: u32| {
            if d2 < r2 {
                out.push((d2, item));
            }
        };
        match self {
            Tree::Planar(t) => {
                t.query(&[q.x, q.y]).within::<SquaredEuclidean<f64>>(r2).unsorted().visit(|r| keep(r.distance, r.item))
            }
            Tree::Spatial(t) => t
                .query(&q.to_array())
                .within::<SquaredEuclidean<f64>>(r2)
                .unsorted()
                .visit(|r| keep(r.distance, r.item)),
        }
        if out.len() > max_nn && max_nn > 0 {
            out.select_nth_unstable_by(max_nn - 1, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            out.truncate(max_nn);
        }
    }
}

/// `out[i] = f(queries[i])`, on rayon's pool for large inputs.
fn for_each_query(queries: &[DVec3], out: &mut [(u32, f64)], f: impl Fn(DVec3) -> (u32, f64) + Sync) {
    if queries.len() >= PAR_MIN_POINTS {
        out.par_iter_mut().zip(queries.par_iter()).with_min_len(256).for_each(|(o, p)| *o = f(*p));
    } else {
        for (o, p) in out.iter_mut().zip(queries) {
            *o = f(*p);
        }
    }
}

/// A target cloud prepared once for any number of matches: its points, its k-d tree and, for
/// point-to-plane, its normals.
pub struct Target {
    /// The points (z = 0 in planar mode).
    points: Vec<DVec3>,
    /// Unit normals (zero where a neighbourhood had fewer than 3 points), for point-to-plane.
    normals: Option<Vec<DVec3>>,
    /// The k-d tree over `points`.
    tree: Tree,
    /// Whether the target was built for planar mode.
    planar: bool,
}

impl Target {
    /// Prepares `points` as the target of matches with `params` (its `planar`, `metric`,
    /// `normal_radius_m`, `normal_max_nn` and `min_correspondences` matter here): builds the
    /// k-d tree and, for point-to-plane, estimates normals oriented towards the origin, the
    /// sensor in a scan's own frame ([`estimate_normals`]). In planar mode z is dropped. The
    /// points are used as given; sub-sample them first with [`voxel_downsample`] if wanted.
    ///
    /// Refuses bad `params`, a non-finite point, and fewer points than
    /// `max(min_correspondences, degrees of freedom)`.
    pub fn new(points: &[DVec3], params: &IcpParams) -> Result<Target> {
        params.check()?;
        check_finite(points, "target")?;
        let need = params.min_points();
        if points.len() < need {
            return Err(Error::Limit(format!(
                "the ICP target has {} points; at least {need} are needed (min_correspondences or the \
                 step's degrees of freedom)",
                points.len()
            )));
        }
        let points: Vec<DVec3> =
            if params.planar { points.iter().map(|p| DVec3::new(p.x, p.y, 0.0)).collect() } else { points.to_vec() };
        let tree = Tree::build(&points, params.planar)?;
        let normals = match params.metric {
            Metric::PointToPlane => Some(normals_with_tree(
                &tree,
                &points,
                params.normal_radius_m,
                params.normal_max_nn,
                params.planar,
                DVec3::ZERO,
            )),
            Metric::PointToPoint => None,
        };
        Ok(Target { points, normals, tree, planar: params.planar })
    }

    /// The target's points (z = 0 in planar mode).
    pub fn points(&self) -> &[DVec3] {
        &self.points
    }

    /// The target's unit normals, one per point (zero where too few neighbours were found), if
    /// it was built for point-to-plane.
    pub fn normals(&self) -> Option<&[DVec3]> {
        self.normals.as_deref()
    }

    /// Whether the target was built for planar mode.
    pub fn planar(&self) -> bool {
        self.planar
    }

    /// Number of target points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the target has no points (never true for a built target).
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

/// A successful match.
#[derive(Clone, Debug, PartialEq)]
pub struct Match {
    /// The rigid transform mapping source points into the target frame (in planar mode an SE(2)
    /// correction of the initial pose: rotation about z, the initial z translation kept).
    pub pose: DAffine3,
    /// Correspondences within `max_correspondence_m` (before trimming) / source points (after
    /// sub-sampling), at the final pose: Open3D's `fitness`.
    pub fitness: f64,
    /// √(mean squared distance) of the correspondences used (after trimming) at the final pose,
    /// in m: Open3D's `inlier_rmse` (always point-to-point distances, as Open3D's).
    pub inlier_rmse: f64,
    /// Correspondences used (after trimming) at the final pose.
    pub correspondences: usize,
    /// Steps taken.
    pub iterations: u32,
    /// Whether the fitness and RMSE criteria stopped the loop (false: `max_iterations` did).
    pub converged: bool,
    /// Covariance of a small correction `(x, y, z, roll, pitch, yaw)` (m, rad) applied on the
    /// left of `pose`, in the target frame about its origin: `σ² (JᵀJ)⁻¹` of the metric's
    /// linearised residuals at the final correspondences, `σ²` = residual sum of squares /
    /// (residuals − degrees of freedom). Rows and columns of z, roll and pitch are zero in
    /// planar mode.
    pub covariance: [[f64; 6]; 6],
}

/// A match that did not give a trustworthy pose, with why and the scores it ended with.
#[derive(Clone, Debug, PartialEq)]
pub struct Failure {
    /// What went wrong, in words.
    pub reason: String,
    /// The fitness when it stopped (0 if it never searched).
    pub fitness: f64,
    /// The inlier RMSE (m) when it stopped (0 if it never searched).
    pub inlier_rmse: f64,
    /// Steps taken before it stopped.
    pub iterations: u32,
}

impl Failure {
    /// A failure before any search.
    fn early(reason: impl Into<String>) -> Self {
        Failure { reason: reason.into(), fitness: 0.0, inlier_rmse: 0.0, iterations: 0 }
    }
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "ICP failed after {} iterations (fitness {:.3}, inlier RMSE {:.4} m): {}",
            self.iterations, self.fitness, self.inlier_rmse, self.reason
        )
    }
}

impl std::error::Error for Failure {}

/// One correspondence: source index, target index, squared distance.
#[derive(Clone, Copy, Debug)]
struct Corr {
    /// Index into the (sub-sampled) source.
    src: u32,
    /// Index into the target.
    tgt: u32,
    /// Squared distance at the current pose (m²).
    d2: f64,
}

/// The scores of one correspondence search.
#[derive(Clone, Copy, Debug)]
struct Score {
    /// Gated correspondences / source points.
    fitness: f64,
    /// √(mean d²) over the kept correspondences.
    rmse: f64,
}

/// Aligns `source` to `target` starting from `initial` (source → target frame): the pose that
/// maps source points into the target frame, or a [`Failure`] saying why none can be trusted.
///
/// `params` must match the target's build (`planar`; point-to-plane needs a target built for
/// it). `initial` must be rigid; in planar mode it must rotate about z only, the source's z is
/// ignored and the correction found is SE(2), so the initial z translation (a sensor's mounting
/// height in a world-frame map) passes through unchanged. Fails on bad params, a non-finite source
/// point, too few source points (after sub-sampling), too few correspondences or a fitness below
/// `min_fitness` at the end, a singular step and a non-finite pose.
pub fn align(target: &Target, source: &[DVec3], initial: DAffine3, params: &IcpParams) -> Result<Match, Failure> {
    params.check().map_err(|e| Failure::early(e.to_string()))?;
    if target.planar != params.planar {
        return Err(Failure::early(format!(
            "the target was built with planar = {} but the match asks for planar = {}",
            target.planar, params.planar
        )));
    }
    if params.metric == Metric::PointToPlane && target.normals.is_none() {
        return Err(Failure::early("point-to-plane needs a target built with metric PointToPlane (it has no normals)"));
    }
    check_finite(source, "source").map_err(|e| Failure::early(e.to_string()))?;
    let initial = checked_initial(initial, params.planar).map_err(Failure::early)?;

    let projected: Cow<[DVec3]> = if params.planar {
        Cow::Owned(source.iter().map(|p| DVec3::new(p.x, p.y, 0.0)).collect())
    } else {
        Cow::Borrowed(source)
    };
    let src: Cow<[DVec3]> =
        if params.voxel_m > 0.0 { Cow::Owned(voxel_downsample(&projected, params.voxel_m)) } else { projected };
    let need = params.min_points();
    if src.len() < need {
        return Err(Failure::early(format!(
            "the source has {} points{}; at least {need} are needed",
            src.len(),
            if params.voxel_m > 0.0 { " after voxel sub-sampling" } else { "" }
        )));
    }

    let n = src.len();
    let max2 = params.max_correspondence_m * params.max_correspondence_m;
    let mut moved = vec![DVec3::ZERO; n];
    let mut nn = vec![(0u32, 0.0f64); n];
    let mut corr: Vec<Corr> = Vec::with_capacity(n);
    let search = |pose: &DAffine3, moved: &mut [DVec3], nn: &mut [(u32, f64)], corr: &mut Vec<Corr>| {
        for (m, p) in moved.iter_mut().zip(src.iter()) {
            *m = pose.transform_point3(*p);
        }
        target.tree.nearest_all(moved, nn);
        gather(nn, max2, params.trim, corr, n)
    };

    let mut pose = initial;
    let mut score = search(&pose, &mut moved, &mut nn, &mut corr);
    let mut iterations = 0u32;
    let mut converged = false;
    let fail = |reason: String, score: Score, iterations: u32| Failure {
        reason,
        fitness: score.fitness,
        inlier_rmse: score.rmse,
        iterations,
    };
    for _ in 0..params.max_iterations {
        if corr.len() < need {
            return Err(fail(too_few(corr.len(), need, params), score, iterations));
        }
        let Some(update) = step(params, &moved, target, &corr) else {
            return Err(fail(
                "the step's normal equations are singular (degenerate geometry or correspondences)".into(),
                score,
                iterations,
            ));
        };
        pose = update * pose;
        iterations += 1;
        if !pose.is_finite() {
            return Err(fail("the pose diverged (not finite)".into(), score, iterations));
        }
        let before = score;
        score = search(&pose, &mut moved, &mut nn, &mut corr);
        if (before.fitness - score.fitness).abs() < params.relative_fitness
            && (before.rmse - score.rmse).abs() < params.relative_rmse
        {
            converged = true;
            break;
        }
    }
    if corr.len() < need {
        return Err(fail(too_few(corr.len(), need, params), score, iterations));
    }
    if score.fitness < params.min_fitness || !score.rmse.is_finite() {
        return Err(fail(
            format!(
                "fitness {:.3} is below min_fitness {:.3}: the clouds do not overlap at this pose",
                score.fitness, params.min_fitness
            ),
            score,
            iterations,
        ));
    }
    let Some(covariance) = covariance(params, &moved, target, &corr) else {
        return Err(fail(
            "the final normal equations are singular: the pose is not constrained in every direction".into(),
            score,
            iterations,
        ));
    };
    Ok(Match {
        pose,
        fitness: score.fitness,
        inlier_rmse: score.rmse,
        correspondences: corr.len(),
        iterations,
        converged,
        covariance,
    })
}

/// The reason for too few correspondences.
fn too_few(have: usize, need: usize, params: &IcpParams) -> String {
    format!(
        "only {have} correspondences within max_correspondence_m = {} m (after trim {}); at least {need} are needed",
        params.max_correspondence_m, params.trim
    )
}

/// Refuses a non-finite point of `what`, naming its index.
fn check_finite(points: &[DVec3], what: &str) -> Result<()> {
    match points.iter().position(|p| !p.is_finite()) {
        Some(i) => Err(Error::Limit(format!("ICP {what} point {i} is not finite: {}", points[i]))),
        None => Ok(()),
    }
}

/// `initial` if it is a rigid transform; in planar mode one rotating about z only, returned with
/// its rotation rebuilt exactly about z (its translation, z included, kept).
fn checked_initial(initial: DAffine3, planar: bool) -> std::result::Result<DAffine3, String> {
    if !initial.is_finite() {
        return Err("the initial pose is not finite".into());
    }
    let m = initial.matrix3;
    let orth = (m.transpose() * m - DMat3::IDENTITY).to_cols_array().iter().fold(0.0f64, |a, v| a.max(v.abs()));
    if orth > 1e-6 || m.determinant() <= 0.0 {
        return Err("the initial pose is not a rigid transform (its rotation is not orthonormal with det +1)".into());
    }
    if !planar {
        return Ok(initial);
    }
    if (m.z_axis - DVec3::Z).abs().max_element() > 1e-6 {
        return Err("planar mode needs an initial pose that rotates about z only (no roll or pitch)".into());
    }
    let yaw = m.x_axis.y.atan2(m.x_axis.x);
    let t = initial.translation;
    Ok(DAffine3::from_mat3_translation(DMat3::from_rotation_z(yaw), t))
}

/// The SE(2) transform rotating by `yaw` about z and translating by (x, y, 0).
fn se2(yaw: f64, x: f64, y: f64) -> DAffine3 {
    DAffine3::from_mat3_translation(DMat3::from_rotation_z(yaw), DVec3::new(x, y, 0.0))
}

/// Keeps the correspondences of `nn` closer than √`max2`, then the `trim` fraction of them that
/// is closest, into `corr`; the scores over `n` source points.
fn gather(nn: &[(u32, f64)], max2: f64, trim: f64, corr: &mut Vec<Corr>, n: usize) -> Score {
    corr.clear();
    corr.extend(nn.iter().enumerate().filter(|(_, &(_, d2))| d2 < max2).map(|(i, &(tgt, d2))| Corr {
        src: i as u32,
        tgt,
        d2,
    }));
    let gated = corr.len();
    if trim < 1.0 && gated > 0 {
        let keep = ((trim * gated as f64).ceil() as usize).clamp(1, gated);
        if keep < gated {
            corr.select_nth_unstable_by(keep - 1, |a, b| a.d2.total_cmp(&b.d2));
            corr.truncate(keep);
        }
    }
    let sum: f64 = corr.iter().map(|c| c.d2).sum();
    Score {
        fitness: gated as f64 / n as f64,
        rmse: if corr.is_empty() { 0.0 } else { (sum / corr.len() as f64).sqrt() },
    }
}

/// One step `ΔT` from the correspondences between the moved source and the target; `None` if
/// the system is singular.
fn step(params: &IcpParams, moved: &[DVec3], target: &Target, corr: &[Corr]) -> Option<DAffine3> {
    let pair = |i: usize| (moved[corr[i].src as usize], target.points[corr[i].tgt as usize]);
    match (params.metric, params.planar) {
        (Metric::PointToPoint, false) => kabsch(corr.len(), pair),
        (Metric::PointToPoint, true) => kabsch_2d(corr.len(), pair),
        (Metric::PointToPlane, planar) => {
            let normals = target.normals.as_deref()?;
            let triple = |i: usize| {
                let c = corr[i];
                (moved[c.src as usize], target.points[c.tgt as usize], normals[c.tgt as usize])
            };
            if planar {
                point_to_line_step(corr.len(), triple)
            } else {
                point_to_plane_step(corr.len(), triple)
            }
        }
    }
}

/// The rigid transform minimising `Σ‖d_i − (R s_i + t)‖²` over the `n` pairs `(s_i, d_i)` =
/// `pair(i)`: Umeyama's closed form without scale (as Eigen's `umeyama`, which Open3D calls):
/// `H = Σ (d_i − d̄)(s_i − s̄)ᵀ = U Σ Vᵀ`, `R = U diag(1, 1, sign det(U)det(V)) Vᵀ` (the sign
/// guards against a reflection), `t = d̄ − R s̄`. `None` if `n` is 0 or the SVD fails.
fn kabsch(n: usize, pair: impl Fn(usize) -> (DVec3, DVec3)) -> Option<DAffine3> {
    if n == 0 {
        return None;
    }
    let (mut ms, mut md) = (DVec3::ZERO, DVec3::ZERO);
    for i in 0..n {
        let (s, d) = pair(i);
        ms += s;
        md += d;
    }
    ms /= n as f64;
    md /= n as f64;
    let mut h = Matrix3::<f64>::zeros();
    for i in 0..n {
        let (s, d) = pair(i);
        let (a, b) = (d - md, s - ms);
        h += Vector3::new(a.x, a.y, a.z) * Vector3::new(b.x, b.y, b.z).transpose();
    }
    h /= n as f64;
    let svd = h.try_svd(true, true, f64::EPSILON, 1000)?;
    let (u, vt) = (svd.u?, svd.v_t?);
    let sign = if u.determinant() * vt.determinant() < 0.0 { -1.0 } else { 1.0 };
    let r = u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, sign)) * vt;
    let r = DMat3::from_cols_slice(r.as_slice());
    let t = md - r * ms;
    let out = DAffine3::from_mat3_translation(r, t);
    out.is_finite().then_some(out)
}

/// The SE(2) transform minimising `Σ‖d_i − (R s_i + t)‖²` in xy: with centred `a = s − s̄`,
/// `b = d − d̄`, `yaw = atan2(Σ a × b, Σ a · b)`, `t = d̄ − R s̄` (the SVD of the 2×2
/// cross-covariance in closed form; it cannot reflect). `None` if `n` is 0.
fn kabsch_2d(n: usize, pair: impl Fn(usize) -> (DVec3, DVec3)) -> Option<DAffine3> {
    if n == 0 {
        return None;
    }
    let (mut ms, mut md) = (DVec2::ZERO, DVec2::ZERO);
    for i in 0..n {
        let (s, d) = pair(i);
        ms += s.truncate();
        md += d.truncate();
    }
    ms /= n as f64;
    md /= n as f64;
    let (mut dot, mut cross) = (0.0, 0.0);
    for i in 0..n {
        let (s, d) = pair(i);
        let (a, b) = (s.truncate() - ms, d.truncate() - md);
        dot += a.dot(b);
        cross += a.perp_dot(b);
    }
    let yaw = cross.atan2(dot);
    let t = md - DVec2::from_angle(yaw).rotate(ms);
    let out = se2(yaw, t.x, t.y);
    out.is_finite().then_some(out)
}

/// One linearised point-to-plane step over the `n` triples `(s_i, d_i, n_i)` = `triple(i)`
/// (moved source point, target point, target normal) as Open3D's: residual
/// `r_i = (s_i − d_i)·n_i`, Jacobian row `(s_i × n_i, n_i)` in `ξ = (roll, pitch, yaw, x, y, z)`,
/// `JᵀJ ξ = −Jᵀr` by Cholesky, `ΔR = Rz(yaw) Ry(pitch) Rx(roll)`. Zero normals are skipped.
/// `None` if the system is singular.
fn point_to_plane_step(n: usize, triple: impl Fn(usize) -> (DVec3, DVec3, DVec3)) -> Option<DAffine3> {
    let mut a = Matrix6::<f64>::zeros();
    let mut b = Vector6::<f64>::zeros();
    for i in 0..n {
        let (s, d, nrm) = triple(i);
        if nrm == DVec3::ZERO {
            continue;
        }
        let r = (s - d).dot(nrm);
        let c = s.cross(nrm);
        let j = Vector6::new(c.x, c.y, c.z, nrm.x, nrm.y, nrm.z);
        a.ger(1.0, &j, &j, 1.0);
        b.axpy(r, &j, 1.0);
    }
    let x = a.cholesky()?.solve(&(-b));
    let r = DMat3::from_rotation_z(x[2]) * DMat3::from_rotation_y(x[1]) * DMat3::from_rotation_x(x[0]);
    let out = DAffine3::from_mat3_translation(r, DVec3::new(x[3], x[4], x[5]));
    out.is_finite().then_some(out)
}

/// One linearised point-to-line step in the plane over the `n` triples `(s_i, d_i, n_i)`:
/// residual `r_i = (s_i − d_i)·n_i`, Jacobian row `(s_i × n_i (its z), n_x, n_y)` in
/// `(yaw, x, y)`, the 3×3 normal equations by Cholesky. Zero normals are skipped. `None` if
/// singular.
fn point_to_line_step(n: usize, triple: impl Fn(usize) -> (DVec3, DVec3, DVec3)) -> Option<DAffine3> {
    let mut a = Matrix3::<f64>::zeros();
    let mut b = Vector3::<f64>::zeros();
    for i in 0..n {
        let (s, d, nrm) = triple(i);
        if nrm == DVec3::ZERO {
            continue;
        }
        let r = (s - d).dot(nrm);
        let j = Vector3::new(s.x * nrm.y - s.y * nrm.x, nrm.x, nrm.y);
        a.ger(1.0, &j, &j, 1.0);
        b.axpy(r, &j, 1.0);
    }
    let x = a.cholesky()?.solve(&(-b));
    let out = se2(x[0], x[1], x[2]);
    out.is_finite().then_some(out)
}

/// `σ² (JᵀJ)⁻¹` of the metric's residuals at the final correspondences, in
/// `(x, y, z, roll, pitch, yaw)`; `None` if `JᵀJ` is singular.
fn covariance(params: &IcpParams, moved: &[DVec3], target: &Target, corr: &[Corr]) -> Option<[[f64; 6]; 6]> {
    // Jacobian rows in the order (x, y, z, roll, pitch, yaw) of a left correction: a point p
    // moves by dt + δ × p, so d(e·u)/d(δ) = p × u for a residual along u.
    let mut a = Matrix6::<f64>::zeros();
    let (mut sse, mut residuals) = (0.0, 0usize);
    let mut add = |j: Vector6<f64>, r: f64| {
        a.ger(1.0, &j, &j, 1.0);
        sse += r * r;
        residuals += 1;
    };
    let normals = target.normals.as_deref();
    let axes: &[DVec3] = if params.planar { &[DVec3::X, DVec3::Y] } else { &[DVec3::X, DVec3::Y, DVec3::Z] };
    for c in corr {
        let (p, q) = (moved[c.src as usize], target.points[c.tgt as usize]);
        let e = p - q;
        match (params.metric, normals) {
            (Metric::PointToPlane, Some(normals)) => {
                let u = normals[c.tgt as usize];
                if u != DVec3::ZERO {
                    let k = p.cross(u);
                    add(Vector6::new(u.x, u.y, u.z, k.x, k.y, k.z), e.dot(u));
                }
            }
            _ => {
                for &u in axes {
                    let k = p.cross(u);
                    add(Vector6::new(u.x, u.y, u.z, k.x, k.y, k.z), e.dot(u));
                }
            }
        }
    }
    let dof = params.dof();
    let sigma2 = sse / (residuals.saturating_sub(dof)).max(1) as f64;
    // The free coordinates: all six, or x, y, yaw in planar mode.
    let free: &[usize] = if params.planar { &[0, 1, 5] } else { &[0, 1, 2, 3, 4, 5] };
    let m = free.len();
    let sub = nalgebra::DMatrix::from_fn(m, m, |i, j| a[(free[i], free[j])]);
    let inv = sub.cholesky()?.inverse();
    let mut out = [[0.0; 6]; 6];
    for i in 0..m {
        for j in 0..m {
            out[free[i]][free[j]] = sigma2 * inv[(i, j)];
        }
    }
    out.iter().flatten().all(|v| v.is_finite()).then_some(out)
}

/// Sub-samples `points` to one point per cubic voxel of side `voxel_m`: the centroid of the
/// points in it, as Open3D's `VoxelDownSample` (voxels aligned to the cloud's minimum bound less
/// half a voxel). The output is ordered by voxel index (x, then y, then z), so it is
/// deterministic. Non-finite points (no returns) are dropped; a `voxel_m` that is not positive
/// and finite sub-samples nothing (the finite points are returned as they are).
pub fn voxel_downsample(points: &[DVec3], voxel_m: f64) -> Vec<DVec3> {
    let finite = || points.iter().copied().filter(|p| p.is_finite());
    if !(voxel_m.is_finite() && voxel_m > 0.0) {
        return finite().collect();
    }
    let min = finite().fold(DVec3::splat(f64::INFINITY), DVec3::min);
    let origin = min - DVec3::splat(voxel_m * 0.5);
    // Voxel indices are ≥ 0; `as` saturates, so a voxel absurdly small for the cloud's extent
    // (over 2⁶³ voxels across) merges the far ones rather than wrapping.
    let mut keyed: Vec<([i64; 3], u32)> = points
        .iter()
        .enumerate()
        .filter(|(_, p)| p.is_finite())
        .map(|(i, p)| {
            let k = ((*p - origin) / voxel_m).floor();
            ([k.x as i64, k.y as i64, k.z as i64], i as u32)
        })
        .collect();
    keyed.sort_unstable();
    let mut out = Vec::new();
    let mut i = 0;
    while i < keyed.len() {
        let key = keyed[i].0;
        let (mut sum, mut count) = (DVec3::ZERO, 0usize);
        while i < keyed.len() && keyed[i].0 == key {
            sum += points[keyed[i].1 as usize];
            count += 1;
            i += 1;
        }
        out.push(sum / count as f64);
    }
    out
}

/// Unit normals of `points`, one per point, as Open3D's `EstimateNormals` with
/// `KDTreeSearchParamHybrid(radius_m, max_nn)` followed by `OrientNormalsTowardsCameraLocation
/// (viewpoint)`: the eigenvector of the smallest eigenvalue of the covariance of the at most
/// `max_nn` nearest points (the point itself included) within `radius_m`, flipped to face
/// `viewpoint`. In planar mode the neighbourhood is taken in xy and the normal is the 2-D
/// perpendicular of its principal line (z = 0). A point with fewer than 3 neighbours gets a
/// zero normal (Open3D would give an arbitrary one); point-to-plane ignores those.
///
/// Refuses a radius that is not positive and finite, `max_nn` outside 3 to [`MAX_NORMAL_NN`]
/// and a non-finite point.
pub fn estimate_normals(
    points: &[DVec3],
    radius_m: f64,
    max_nn: usize,
    planar: bool,
    viewpoint: DVec3,
) -> Result<Vec<DVec3>> {
    let params = IcpParams { normal_radius_m: radius_m, normal_max_nn: max_nn, ..IcpParams::DEFAULT };
    params.check()?;
    check_finite(points, "point cloud")?;
    if !viewpoint.is_finite() {
        return Err(Error::Limit(format!("the normals' viewpoint is not finite: {viewpoint}")));
    }
    if points.is_empty() {
        return Ok(Vec::new());
    }
    let points: Cow<[DVec3]> = if planar {
        Cow::Owned(points.iter().map(|p| DVec3::new(p.x, p.y, 0.0)).collect())
    } else {
        Cow::Borrowed(points)
    };
    let tree = Tree::build(&points, planar)?;
    Ok(normals_with_tree(&tree, &points, radius_m, max_nn, planar, viewpoint))
}

/// [`estimate_normals`] on a built tree (parameters already checked).
fn normals_with_tree(
    tree: &Tree,
    points: &[DVec3],
    radius: f64,
    max_nn: usize,
    planar: bool,
    viewpoint: DVec3,
) -> Vec<DVec3> {
    let one = |scratch: &mut Vec<(f64, u32)>, p: &DVec3| {
        tree.hybrid(*p, radius, max_nn, scratch);
        let normal = if scratch.len() < 3 {
            DVec3::ZERO
        } else if planar {
            line_normal(points, scratch)
        } else {
            plane_normal(points, scratch)
        };
        if normal.dot(viewpoint - *p) < 0.0 {
            -normal
        } else {
            normal
        }
    };
    if points.len() >= PAR_MIN_NORMALS {
        points.par_iter().with_min_len(64).map_init(|| Vec::with_capacity(max_nn), one).collect()
    } else {
        let mut scratch = Vec::with_capacity(max_nn);
        points.iter().map(|p| one(&mut scratch, p)).collect()
    }
}

/// The unit eigenvector of the smallest eigenvalue of the covariance of `points[idx]`
/// ([`smallest_eigenvector`]); zero if the points coincide.
fn plane_normal(points: &[DVec3], idx: &[(f64, u32)]) -> DVec3 {
    let mean = idx.iter().map(|&(_, i)| points[i as usize]).sum::<DVec3>() / idx.len() as f64;
    let mut c = [0.0f64; 6]; // xx, xy, xz, yy, yz, zz
    for &(_, i) in idx {
        let d = points[i as usize] - mean;
        c[0] += d.x * d.x;
        c[1] += d.x * d.y;
        c[2] += d.x * d.z;
        c[3] += d.y * d.y;
        c[4] += d.y * d.z;
        c[5] += d.z * d.z;
    }
    let k = 1.0 / idx.len() as f64;
    let m = DMat3::from_cols(
        DVec3::new(c[0], c[1], c[2]) * k,
        DVec3::new(c[1], c[3], c[4]) * k,
        DVec3::new(c[2], c[4], c[5]) * k,
    );
    let n = smallest_eigenvector(m);
    if n.is_finite() {
        n
    } else {
        DVec3::ZERO
    }
}

/// The unit eigenvector of the smallest eigenvalue of the symmetric 3×3 `a` (zero for the zero
/// matrix), by Eberly's robust closed form ("A Robust Eigensolver for 3 × 3 Symmetric
/// Matrices", Geometric Tools), the method of Open3D's default `fast_normal_computation`:
/// after scaling by the largest coefficient, the eigenvalues come from the trigonometric
/// solution of the characteristic cubic of `B = (A − qI)/p`; the eigenvector of the eigenvalue
/// farthest from the other two comes from cross products of the rows of `A − λI`, the middle one
/// from the 2×2 problem in the plane perpendicular to it, the third as their cross product.
fn smallest_eigenvector(a: DMat3) -> DVec3 {
    let scale = a.to_cols_array().iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if scale == 0.0 || !scale.is_finite() {
        return DVec3::ZERO;
    }
    let a = a * (1.0 / scale);
    let (a01, a02, a12) = (a.y_axis.x, a.z_axis.x, a.z_axis.y);
    let off = a01 * a01 + a02 * a02 + a12 * a12;
    if off == 0.0 {
        // Diagonal: the axis of the smallest diagonal entry.
        let d = DVec3::new(a.x_axis.x, a.y_axis.y, a.z_axis.z);
        return if d.x < d.y && d.x < d.z {
            DVec3::X
        } else if d.y < d.x && d.y < d.z {
            DVec3::Y
        } else {
            DVec3::Z
        };
    }
    let q = (a.x_axis.x + a.y_axis.y + a.z_axis.z) / 3.0;
    let b = a - DMat3::from_diagonal(DVec3::splat(q));
    let p = ((b.x_axis.x.powi(2) + b.y_axis.y.powi(2) + b.z_axis.z.powi(2) + 2.0 * off) / 6.0).sqrt();
    let half_det = (0.5 * b.determinant() / (p * p * p)).clamp(-1.0, 1.0);
    let angle = half_det.acos() / 3.0;
    let beta2 = 2.0 * angle.cos();
    let beta0 = 2.0 * (angle + 2.0 * std::f64::consts::FRAC_PI_3).cos();
    let beta1 = -(beta0 + beta2);
    let (l0, l1, l2) = (q + p * beta0, q + p * beta1, q + p * beta2);
    if half_det >= 0.0 {
        // λ2 is the isolated one: its vector, then λ1's, then λ0's = e1 × e2.
        let e2 = isolated_eigenvector(a, l2);
        let e1 = second_eigenvector(a, e2, l1);
        e1.cross(e2)
    } else {
        isolated_eigenvector(a, l0)
    }
}

/// The unit eigenvector of `a` for an eigenvalue `l` of multiplicity 1: the longest cross
/// product of two rows of `a − lI` (they span the plane perpendicular to it).
fn isolated_eigenvector(a: DMat3, l: f64) -> DVec3 {
    let m = a - DMat3::from_diagonal(DVec3::splat(l));
    // Symmetric: the columns are the rows.
    let (r0, r1, r2) = (m.x_axis, m.y_axis, m.z_axis);
    let c = [r0.cross(r1), r0.cross(r2), r1.cross(r2)];
    let best = c.iter().copied().max_by(|x, y| x.length_squared().total_cmp(&y.length_squared())).unwrap_or(DVec3::Z);
    best / best.length()
}

/// The unit eigenvector of `a` for eigenvalue `l`, perpendicular to the known unit eigenvector
/// `e`: the null vector of the 2×2 restriction of `a − lI` to an orthonormal basis (u, v) of
/// the plane perpendicular to `e`.
fn second_eigenvector(a: DMat3, e: DVec3, l: f64) -> DVec3 {
    let u = e.any_orthonormal_vector();
    let v = e.cross(u);
    let (au, av) = (a * u, a * v);
    let (m00, m01, m11) = (u.dot(au) - l, u.dot(av), v.dot(av) - l);
    // Null vector of [[m00, m01], [m01, m11]] from its larger row, normalised without overflow.
    let (x, y) = if m00.abs() >= m11.abs() { (m01, -m00) } else { (m11, -m01) };
    let len = x.hypot(y);
    if len > 0.0 {
        (x * u + y * v) / len
    } else {
        u
    }
}

/// The unit perpendicular (in xy) of the principal line of `points[idx]`: with the 2-D
/// covariance `(cxx, cxy, cyy)`, the line's angle is `θ = ½ atan2(2 cxy, cxx − cyy)` and the
/// normal `(−sin θ, cos θ)`; zero if the points coincide.
fn line_normal(points: &[DVec3], idx: &[(f64, u32)]) -> DVec3 {
    let mean = idx.iter().map(|&(_, i)| points[i as usize].truncate()).sum::<DVec2>() / idx.len() as f64;
    let (mut cxx, mut cxy, mut cyy) = (0.0, 0.0, 0.0);
    for &(_, i) in idx {
        let d = points[i as usize].truncate() - mean;
        cxx += d.x * d.x;
        cxy += d.x * d.y;
        cyy += d.y * d.y;
    }
    if cxx + cyy <= 0.0 {
        return DVec3::ZERO;
    }
    let theta = 0.5 * (2.0 * cxy).atan2(cxx - cyy);
    DVec3::new(-theta.sin(), theta.cos(), 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cpu::rng::{rng_key, rng_normal};
    use glam::DQuat;

    /// Translation error (m) and rotation error (deg) of `est` against `truth`.
    fn pose_error(est: DAffine3, truth: DAffine3) -> (f64, f64) {
        let d = truth.inverse() * est;
        let q = DQuat::from_mat3(&d.matrix3);
        (d.translation.length(), q.angle_between(DQuat::IDENTITY).to_degrees())
    }

    /// The walls of a 5 m × 4 m room (corners (−2, −1.5) and (3, 2.5)) and a 0.6 m × 0.4 m box
    /// at (1.0…1.6, 0.5…0.9), as segments.
    fn room_2d() -> Vec<(DVec2, DVec2)> {
        let rect = |a: DVec2, b: DVec2| {
            let (c, d) = (DVec2::new(b.x, a.y), DVec2::new(a.x, b.y));
            [(a, c), (c, b), (b, d), (d, a)]
        };
        let mut s = rect(DVec2::new(-2.0, -1.5), DVec2::new(3.0, 2.5)).to_vec();
        s.extend(rect(DVec2::new(1.0, 0.5), DVec2::new(1.6, 0.9)));
        s
    }

    /// A 720-beam planar scan (0.5° steps) of [`room_2d`] from a sensor at (x, y, yaw) in the
    /// room frame, in the sensor's frame (z = 0), with `noise_m` Gaussian range noise from the
    /// stream `key`.
    fn scan_2d(x: f64, y: f64, yaw: f64, noise_m: f64, key: u32) -> Vec<DVec3> {
        let segments = room_2d();
        let o = DVec2::new(x, y);
        (0..720u32)
            .filter_map(|i| {
                let a = i as f64 * std::f64::consts::TAU / 720.0;
                let d = DVec2::from_angle(yaw + a);
                let t = segments
                    .iter()
                    .filter_map(|&(p, q)| {
                        let e = q - p;
                        let den = d.perp_dot(e);
                        if den.abs() < 1e-12 {
                            return None;
                        }
                        let t = (p - o).perp_dot(e) / den;
                        let s = (p - o).perp_dot(d) / den;
                        (t > 0.0 && (0.0..=1.0).contains(&s)).then_some(t)
                    })
                    .fold(f64::INFINITY, f64::min);
                let r = t + noise_m * rng_normal(key, i) as f64;
                r.is_finite().then(|| DVec3::new(r * a.cos(), r * a.sin(), 0.0))
            })
            .collect()
    }

    /// The truth of the 2-D tests: the second sensor at (0.25, −0.15) m, yaw 12°, in the first
    /// sensor's frame; and an initial guess 20 cm (0.12, 0.16) and 10° off it.
    fn truth_2d() -> (DAffine3, DAffine3) {
        let truth = se2(12f64.to_radians(), 0.25, -0.15);
        let initial = se2(10f64.to_radians(), 0.12, 0.16) * truth;
        (truth, initial)
    }

    /// The target scan (from the origin) and a re-scan from the second sensor pose of
    /// [`truth_2d`], both with 5 mm range noise.
    fn scans_2d() -> (Vec<DVec3>, Vec<DVec3>) {
        let target = scan_2d(0.0, 0.0, 0.0, 0.005, rng_key(7, 0, 0, 0));
        let source = scan_2d(0.25, -0.15, 12f64.to_radians(), 0.005, rng_key(7, 1, 0, 0));
        (target, source)
    }

    /// `points` moved by `motion⁻¹` (so that `motion` maps them back) with fresh isotropic
    /// Gaussian noise of `sigma_m` per coordinate from stream `key` (z left alone if `planar`).
    fn moved(points: &[DVec3], motion: DAffine3, sigma_m: f64, planar: bool, key: u32) -> Vec<DVec3> {
        let inv = motion.inverse();
        points
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let i = i as u32 * 3;
                let z = if planar { 0.0 } else { rng_normal(key, i + 2) as f64 };
                let noise = DVec3::new(rng_normal(key, i) as f64, rng_normal(key, i + 1) as f64, z) * sigma_m;
                inv.transform_point3(*p) + noise
            })
            .collect()
    }

    /// Both planar metrics recover the SE(2) motion (0.25 m, −0.15 m, 12°) of the room scan
    /// moved by it, with 5 mm Gaussian noise on the points of both clouds, to ≤ 5 mm / 0.1° from
    /// an initial guess 20 cm and 10° off; they converge, keep z, roll and pitch at 0, fit every
    /// point with an RMSE of the order of the noise (0.5 mm … 2 cm: nearest neighbours at the
    /// 2.6 cm beam spacing at 3 m), and fill only the x, y, yaw entries of the covariance.
    #[test]
    fn planar_icp_recovers_se2() {
        let target = scan_2d(0.0, 0.0, 0.0, 0.0, 0);
        let (truth, initial) = truth_2d();
        let source = moved(&target, truth, 0.005, true, rng_key(7, 2, 0, 0));
        let target = moved(&target, DAffine3::IDENTITY, 0.005, true, rng_key(7, 3, 0, 0));
        for metric in [Metric::PointToPoint, Metric::PointToPlane] {
            let p = IcpParams { metric, max_correspondence_m: 1.0, max_iterations: 100, ..IcpParams::PLANAR };
            let t = Target::new(&target, &p).unwrap();
            let m = align(&t, &source, initial, &p).unwrap_or_else(|f| panic!("{metric:?}: {f}"));
            let (dt, dr) = pose_error(m.pose, truth);
            println!(
                "planar {metric:?}: {dt:.5} m {dr:.4}° in {} iterations, fitness {:.3}, rmse {:.4}",
                m.iterations, m.fitness, m.inlier_rmse
            );
            assert!(dt <= 0.005 && dr <= 0.1, "{metric:?}: {dt} m {dr}°");
            assert!(m.converged, "{metric:?}");
            assert_eq!(m.pose.translation.z, 0.0);
            assert_eq!(m.pose.matrix3.z_axis, DVec3::Z);
            assert_eq!(m.fitness, 1.0, "{metric:?}");
            assert!(m.inlier_rmse > 0.0005 && m.inlier_rmse < 0.02, "{metric:?}: {}", m.inlier_rmse);
            for i in 0..6 {
                let free = [0, 1, 5].contains(&i);
                assert_eq!(m.covariance[i][i] > 0.0, free, "{metric:?}: covariance {:?}", m.covariance);
            }
        }
    }

    /// Point-to-line recovers the same motion between two real scans (a re-scan from the moved
    /// sensor: other sample positions along the walls, other box shadows) to ≤ 5 mm / 0.1° from
    /// 20 cm / 10° off. (Point-to-point is biased by about 0.17° here by the sample positions —
    /// as Open3D's is — so it is held to the moved-scan test above.)
    #[test]
    fn planar_point_to_line_on_a_rescan() {
        let (target, source) = scans_2d();
        let (truth, initial) = truth_2d();
        let p = IcpParams { max_correspondence_m: 1.0, ..IcpParams::PLANAR };
        let t = Target::new(&target, &p).unwrap();
        let m = align(&t, &source, initial, &p).unwrap();
        let (dt, dr) = pose_error(m.pose, truth);
        println!("planar re-scan point-to-line: {dt:.5} m {dr:.4}° in {} iterations", m.iterations);
        assert!(dt <= 0.005 && dr <= 0.1, "{dt} m {dr}°");
        assert!(m.converged);
        assert!(m.fitness > 0.95, "{}", m.fitness);
    }

    /// From 2 m and 90° off the truth (a 0.2 m correspondence distance, as a careful user sets
    /// it) and from a source 50 m away (no overlap), both metrics fail rather than return a pose.
    #[test]
    fn far_off_or_disjoint_fails() {
        let (target, source) = scans_2d();
        let (truth, _) = truth_2d();
        let far = se2(90f64.to_radians(), 2.0, 0.0);
        for metric in [Metric::PointToPoint, Metric::PointToPlane] {
            let p = IcpParams { metric, max_correspondence_m: 0.2, ..IcpParams::PLANAR };
            let t = Target::new(&target, &p).unwrap();
            for init in [truth * far, se2(0.0, 50.0, 0.0) * truth] {
                match align(&t, &source, init, &p) {
                    Err(f) => {
                        println!("{metric:?}: {f}");
                        assert!(f.to_string().contains("ICP failed"));
                    }
                    Ok(m) => {
                        let (dt, dr) = pose_error(m.pose, truth);
                        panic!("{metric:?} from {init:?}: a pose {dt} m, {dr}° off, fitness {}", m.fitness);
                    }
                }
            }
        }
    }

    /// Axis-aligned box `[min, max]`.
    type Aabb = (DVec3, DVec3);

    /// A 7 m × 5.5 m × 3 m room and three boxes in it (a crate on the floor, a cupboard in a
    /// corner, a beam under the ceiling), in the first sensor's frame.
    fn room_3d() -> (Aabb, Vec<Aabb>) {
        let room = (DVec3::new(-3.0, -2.5, -1.2), DVec3::new(4.0, 3.0, 1.8));
        let boxes = vec![
            (DVec3::new(1.0, 0.5, -1.2), DVec3::new(2.0, 1.5, -0.2)),
            (DVec3::new(-2.0, -2.5, -1.2), DVec3::new(-1.4, -1.9, 0.6)),
            (DVec3::new(-1.0, 1.5, 1.2), DVec3::new(0.0, 3.0, 1.8)),
        ];
        (room, boxes)
    }

    /// A spinning-lidar scan of [`room_3d`] from `pose` (sensor → room frame): `rings` rings
    /// evenly from −30° to +30°, `azimuths` per ring, `noise_m` Gaussian range noise from stream
    /// `key`; the
    /// points in the sensor's frame.
    fn scan_3d(pose: DAffine3, rings: u32, azimuths: u32, noise_m: f64, key: u32) -> Vec<DVec3> {
        let ((lo, hi), boxes) = room_3d();
        let o = pose.translation;
        let mut out = Vec::new();
        for r in 0..rings {
            let elev = (-30.0 + 60.0 * r as f64 / (rings - 1) as f64).to_radians();
            for a in 0..azimuths {
                let az = a as f64 * std::f64::consts::TAU / azimuths as f64;
                let dir = DVec3::new(elev.cos() * az.cos(), elev.cos() * az.sin(), elev.sin());
                let d = pose.matrix3 * dir;
                let inv = d.recip();
                // Leaving the room: the nearest far slab.
                let exit = (hi - o) * inv;
                let back = (lo - o) * inv;
                let mut t = exit.max(back).min_element();
                for &(bmin, bmax) in &boxes {
                    let (t1, t2) = ((bmin - o) * inv, (bmax - o) * inv);
                    let (near, far) = (t1.min(t2).max_element(), t1.max(t2).min_element());
                    if near <= far && near > 0.0 {
                        t = t.min(near);
                    }
                }
                let i = r * azimuths + a;
                out.push(dir * (t + noise_m * rng_normal(key, i) as f64));
            }
        }
        out
    }

    /// The truth of the 3-D tests: the second sensor at (0.3, −0.2, 0.05) m, roll 2°, pitch −3°,
    /// yaw 15°; an initial guess 20 cm and 10° (about a tilted axis) off it.
    fn truth_3d() -> (DAffine3, DAffine3) {
        let rot = DQuat::from_euler(glam::EulerRot::ZYX, 15f64.to_radians(), (-3f64).to_radians(), 2f64.to_radians());
        let truth = DAffine3::from_rotation_translation(rot, DVec3::new(0.3, -0.2, 0.05));
        let off = DAffine3::from_rotation_translation(
            DQuat::from_axis_angle(DVec3::new(0.2, -0.1, 1.0).normalize(), 10f64.to_radians()),
            DVec3::new(0.12, -0.12, 0.08).normalize() * 0.2,
        );
        (truth, off * truth)
    }

    /// Point-to-plane and point-to-point recover a 6-DoF motion (0.3, −0.2, 0.05 m; roll 2°,
    /// pitch −3°, yaw 15°) of a box-room scan (32 rings × 360) moved by it, with 5 mm Gaussian
    /// noise on the points of both clouds, to ≤ 5 mm / 0.1° from 20 cm / 10° off (point-to-point
    /// with 1e-9 stopping criteria), with every covariance variance positive.
    #[test]
    fn spatial_icp_recovers_6dof() {
        let (truth, initial) = truth_3d();
        let scan = scan_3d(DAffine3::IDENTITY, 32, 360, 0.0, 0);
        let source = moved(&scan, truth, 0.005, false, rng_key(9, 2, 0, 0));
        let target = moved(&scan, DAffine3::IDENTITY, 0.005, false, rng_key(9, 3, 0, 0));
        // Point-to-point creeps: on this sparse cloud Open3D's 1e-6 criteria stop it 0.8° short.
        for (metric, iterations, relative) in [(Metric::PointToPlane, 30, 1e-6), (Metric::PointToPoint, 200, 1e-9)] {
            let p = IcpParams {
                metric,
                max_correspondence_m: 1.0,
                max_iterations: iterations,
                relative_fitness: relative,
                relative_rmse: relative,
                normal_radius_m: 0.3,
                ..IcpParams::DEFAULT
            };
            let t = Target::new(&target, &p).unwrap();
            let m = align(&t, &source, initial, &p).unwrap_or_else(|f| panic!("{metric:?}: {f}"));
            let (dt, dr) = pose_error(m.pose, truth);
            println!(
                "3-D {metric:?}: {dt:.5} m {dr:.4}° in {} iterations, fitness {:.3}, rmse {:.4}",
                m.iterations, m.fitness, m.inlier_rmse
            );
            assert!(dt <= 0.005 && dr <= 0.1, "{metric:?}: {dt} m {dr}°");
            assert!(m.converged, "{metric:?}");
            assert!(m.fitness > 0.99, "{metric:?}: fitness {}", m.fitness);
            for i in 0..6 {
                assert!(m.covariance[i][i] > 0.0, "{metric:?}: covariance {:?}", m.covariance);
            }
        }
    }

    /// Point-to-plane recovers the 6-DoF motion between two real scans of the box room (a
    /// re-scan from the moved sensor, 5 mm range noise, the source sub-sampled in 0.1 m voxels)
    /// to ≤ 5 mm / 0.1° from 20 cm / 10° off, with a 0.3 m correspondence distance: a larger
    /// one lets points in one scan's box shadows pull on far surfaces (1 m: 0.15° off).
    #[test]
    fn spatial_point_to_plane_on_a_rescan() {
        let (truth, initial) = truth_3d();
        let target = scan_3d(DAffine3::IDENTITY, 32, 360, 0.005, rng_key(9, 0, 0, 0));
        let source = scan_3d(truth, 32, 360, 0.005, rng_key(9, 1, 0, 0));
        let p = IcpParams {
            metric: Metric::PointToPlane,
            max_correspondence_m: 0.3,
            voxel_m: 0.1,
            normal_radius_m: 0.3,
            ..IcpParams::DEFAULT
        };
        let t = Target::new(&target, &p).unwrap();
        let m = align(&t, &source, initial, &p).unwrap();
        let (dt, dr) = pose_error(m.pose, truth);
        println!(
            "3-D re-scan point-to-plane: {dt:.5} m {dr:.4}° in {} iterations, fitness {:.3}",
            m.iterations, m.fitness
        );
        assert!(dt <= 0.005 && dr <= 0.1, "{dt} m {dr}°");
        assert!(m.converged);
        assert!(m.fitness > 0.9, "{}", m.fitness);
    }

    /// The closed-form point-to-point steps return the exact transform from exact
    /// correspondences (1e-9), including a proper rotation (no reflection) for planar points in
    /// 3-D, and the point-to-plane / point-to-line steps return an exact translation.
    #[test]
    fn closed_form_steps_are_exact() {
        let src: Vec<DVec3> = (0..40u32)
            .map(|i| {
                let f = i as f64;
                DVec3::new((f * 0.37).sin() * 3.0, (f * 0.71).cos() * 2.0, (f * 1.3).sin())
            })
            .collect();
        let rot = DQuat::from_euler(glam::EulerRot::ZYX, 1.2, -0.4, 0.3);
        let truth = DAffine3::from_rotation_translation(rot, DVec3::new(1.5, -2.0, 0.7));
        let dst: Vec<DVec3> = src.iter().map(|p| truth.transform_point3(*p)).collect();
        let est = kabsch(src.len(), |i| (src[i], dst[i])).unwrap();
        assert!(est.abs_diff_eq(truth, 1e-9), "{est:?}");

        // Planar points in 3-D: H has rank 2; the guard must still give det R = +1.
        let flat: Vec<DVec3> = src.iter().map(|p| DVec3::new(p.x, p.y, 0.0)).collect();
        let truth2 = se2(-2.5, 0.3, 4.0);
        let dst2: Vec<DVec3> = flat.iter().map(|p| truth2.transform_point3(*p)).collect();
        let est = kabsch(flat.len(), |i| (flat[i], dst2[i])).unwrap();
        assert!(est.abs_diff_eq(truth2, 1e-9), "{est:?}");
        assert!((est.matrix3.determinant() - 1.0).abs() < 1e-12);
        let est = kabsch_2d(flat.len(), |i| (flat[i], dst2[i])).unwrap();
        assert!(est.abs_diff_eq(truth2, 1e-9), "{est:?}");

        // Mirrored correspondences (x → −x): the best orthogonal fit is the mirror itself; the
        // guard must return a proper rotation instead.
        let mirrored: Vec<DVec3> = src.iter().map(|p| DVec3::new(-p.x, p.y, p.z)).collect();
        let est = kabsch(src.len(), |i| (src[i], mirrored[i])).unwrap();
        assert!((est.matrix3.determinant() - 1.0).abs() < 1e-12, "{est:?}");

        // A pure translation is exact for the linearised steps too: the residuals are linear in t.
        let shift = DVec3::new(0.05, -0.03, 0.02);
        let normals: Vec<DVec3> = (0..src.len())
            .map(|i| {
                let f = i as f64;
                DVec3::new((f * 2.1).sin(), (f * 0.9).cos(), 0.5 + (f * 1.7).sin()).normalize()
            })
            .collect();
        let est = point_to_plane_step(src.len(), |i| (src[i], src[i] + shift, normals[i])).unwrap();
        assert!(est.abs_diff_eq(DAffine3::from_translation(shift), 1e-9), "{est:?}");
        let n2: Vec<DVec3> = normals.iter().map(|n| n.with_z(0.0).normalize()).collect();
        let est = point_to_line_step(flat.len(), |i| (flat[i], flat[i] + shift.with_z(0.0), n2[i])).unwrap();
        assert!(est.abs_diff_eq(DAffine3::from_translation(shift.with_z(0.0)), 1e-9), "{est:?}");
    }

    /// Voxel sub-sampling of a tiny cloud, by hand: the minimum bound is (0, 0, 0), so 0.5 m
    /// voxels start at −0.25: (0, 0, 0), (0.2, 0.2, 0) share voxel (0, 0, 0) → centroid
    /// (0.1, 0.1, 0); (0.3, 0, 0) is in voxel (1, 0, 0) alone; (1.0, 0, 0.1), (1.2, 0, 0.2) share
    /// voxel (2, 0, 0) → (1.1, 0, 0.15); (0, 1.0, 0) is voxel (0, 2, 0). A NaN point is dropped.
    /// Sorted by voxel index: (0,0,0), (0,2,0), (1,0,0), (2,0,0).
    #[test]
    fn voxel_downsample_by_hand() {
        let pts = [
            DVec3::new(1.0, 0.0, 0.1),
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(0.3, 0.0, 0.0),
            DVec3::new(f64::NAN, 0.0, 0.0),
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::new(1.2, 0.0, 0.2),
            DVec3::new(0.2, 0.2, 0.0),
        ];
        let out = voxel_downsample(&pts, 0.5);
        let want = [
            DVec3::new(0.1, 0.1, 0.0),
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::new(0.3, 0.0, 0.0),
            DVec3::new(1.1, 0.0, 0.15),
        ];
        assert_eq!(out.len(), want.len(), "{out:?}");
        for (o, w) in out.iter().zip(want) {
            assert!(o.abs_diff_eq(w, 1e-12), "{out:?}");
        }
        assert_eq!(voxel_downsample(&pts, 0.0).len(), 6);
        assert!(voxel_downsample(&[], 0.5).is_empty());
    }

    /// Bad parameters are refused with a configuration error naming the field.
    #[test]
    fn bad_params_name_the_field() {
        let cases = [
            ("trim", IcpParams { trim: 0.0, ..IcpParams::DEFAULT }),
            ("trim", IcpParams { trim: 1.5, ..IcpParams::DEFAULT }),
            ("trim", IcpParams { trim: f64::NAN, ..IcpParams::DEFAULT }),
            ("max_correspondence_m", IcpParams { max_correspondence_m: -0.1, ..IcpParams::DEFAULT }),
            ("max_iterations", IcpParams { max_iterations: 0, ..IcpParams::DEFAULT }),
            ("voxel_m", IcpParams { voxel_m: -1.0, ..IcpParams::DEFAULT }),
            ("normal_max_nn", IcpParams { normal_max_nn: 2, ..IcpParams::DEFAULT }),
            ("min_fitness", IcpParams { min_fitness: 1.1, ..IcpParams::DEFAULT }),
            ("relative_rmse", IcpParams { relative_rmse: f64::INFINITY, ..IcpParams::DEFAULT }),
        ];
        for (key, p) in cases {
            match p.check() {
                Err(Error::Config { key: k, message, .. }) => {
                    assert_eq!(k, key);
                    assert!(!message.is_empty());
                }
                other => panic!("{key}: {other:?}"),
            }
            assert!(matches!(Target::new(&[DVec3::X; 20], &p), Err(Error::Config { .. })));
            let err = align_err(&p);
            assert!(err.reason.contains(key), "{err}");
        }
        for p in [IcpParams::DEFAULT, IcpParams::PLANAR, IcpParams::LIDAR_3D] {
            p.check().unwrap();
        }
    }

    /// The failure of `align` with `p` on a valid target.
    fn align_err(p: &IcpParams) -> Failure {
        let (target, source) = scans_2d();
        let t = Target::new(&target, &IcpParams::PLANAR).unwrap();
        align(&t, &source, DAffine3::IDENTITY, p).unwrap_err()
    }

    /// Too few points, non-finite points, a non-rigid or tilted initial guess and a target
    /// built for another mode are refused with a clear message.
    #[test]
    fn bad_input_is_refused() {
        let p = IcpParams::PLANAR;
        let few = [DVec3::X; 5];
        match Target::new(&few, &p) {
            Err(Error::Limit(m)) => assert!(m.contains("5 points") && m.contains("10"), "{m}"),
            other => panic!("{:?}", other.err()),
        }
        let mut nan = vec![DVec3::X; 20];
        nan[7] = DVec3::new(0.0, f64::NAN, 0.0);
        assert!(matches!(Target::new(&nan, &p), Err(Error::Limit(m)) if m.contains("point 7")));
        let (target, source) = scans_2d();
        let t = Target::new(&target, &p).unwrap();
        let f = align(&t, &few, DAffine3::IDENTITY, &p).unwrap_err();
        assert!(f.reason.contains("5 points"), "{f}");
        let f = align(&t, &nan, DAffine3::IDENTITY, &p).unwrap_err();
        assert!(f.reason.contains("point 7"), "{f}");
        let f = align(&t, &source, DAffine3::from_scale(DVec3::splat(2.0)), &p).unwrap_err();
        assert!(f.reason.contains("rigid"), "{f}");
        let f = align(&t, &source, DAffine3::from_rotation_x(0.1), &p).unwrap_err();
        assert!(f.reason.contains("about z"), "{f}");
        let f = align(&t, &source, DAffine3::IDENTITY, &IcpParams { planar: false, ..p }).unwrap_err();
        assert!(f.reason.contains("planar"), "{f}");
        let t = Target::new(&target, &IcpParams { metric: Metric::PointToPoint, ..p }).unwrap();
        let f = align(&t, &source, DAffine3::IDENTITY, &p).unwrap_err();
        assert!(f.reason.contains("normals"), "{f}");
    }

    /// Fitness, RMSE and trimming by hand: the source is the target's 720 points plus 180
    /// points 100 m away; from the identity every target point is its own correspondence at
    /// distance 0, so fitness = 720 / 900 = 0.8, RMSE = 0, one step (the identity) converges,
    /// the pose is the identity. With trim 0.5, 360 correspondences are used and the fitness
    /// (before trimming) is still 0.8.
    #[test]
    fn fitness_and_trim_by_hand() {
        let (target, _) = scans_2d();
        let mut source = target.clone();
        source.extend(target.iter().take(180).map(|p| *p + DVec3::new(100.0, 0.0, 0.0)));
        let p = IcpParams::PLANAR;
        let t = Target::new(&target, &p).unwrap();
        for (trim, used) in [(1.0, 720), (0.5, 360)] {
            let m = align(&t, &source, DAffine3::IDENTITY, &IcpParams { trim, ..p }).unwrap();
            assert_eq!(target.len(), 720);
            assert_eq!(m.correspondences, used);
            assert!((m.fitness - 0.8).abs() < 1e-15, "{}", m.fitness);
            assert!(m.inlier_rmse < 1e-9, "{}", m.inlier_rmse);
            assert_eq!(m.iterations, 1);
            assert!(m.converged);
            assert!(m.pose.abs_diff_eq(DAffine3::IDENTITY, 1e-9), "{:?}", m.pose);
        }
    }

    /// Normals by hand: points of the plane z = 1 (a 10 × 10 grid at 0.1 m) have normal
    /// (0, 0, −1), facing the viewpoint at the origin below; points of the line y = 2 in planar
    /// mode have (0, −1, 0); a lone point (fewer than 3 neighbours) has a zero normal.
    #[test]
    fn normals_by_hand() {
        let mut plane: Vec<DVec3> =
            (0..100).map(|i| DVec3::new((i % 10) as f64 * 0.1, (i / 10) as f64 * 0.1, 1.0)).collect();
        plane.push(DVec3::new(50.0, 0.0, 0.0));
        let n = estimate_normals(&plane, 0.25, 30, false, DVec3::ZERO).unwrap();
        for v in &n[..100] {
            assert!(v.abs_diff_eq(DVec3::NEG_Z, 1e-12), "{v}");
        }
        assert_eq!(n[100], DVec3::ZERO);
        let line: Vec<DVec3> = (0..50).map(|i| DVec3::new(i as f64 * 0.05 - 1.0, 2.0, 0.3)).collect();
        let n = estimate_normals(&line, 0.2, 30, true, DVec3::ZERO).unwrap();
        for v in &n {
            assert!(v.abs_diff_eq(DVec3::NEG_Y, 1e-12), "{v}");
        }
        assert!(
            matches!(estimate_normals(&line, -1.0, 30, true, DVec3::ZERO), Err(Error::Config { key, .. }) if key == "normal_radius_m")
        );
    }

    /// The hybrid neighbourhood (the `max_nn` nearest closer than the radius) equals a brute
    /// force one, in 2-D and 3-D, with few neighbours (the radius binds) and many (`max_nn`
    /// binds).
    #[test]
    fn hybrid_search_matches_brute_force() {
        let key = rng_key(4, 0, 0, 0);
        let pts: Vec<DVec3> = (0..1500u32)
            .map(|i| {
                DVec3::new(
                    rng_normal(key, 3 * i) as f64,
                    rng_normal(key, 3 * i + 1) as f64,
                    rng_normal(key, 3 * i + 2) as f64,
                )
            })
            .collect();
        for planar in [false, true] {
            let tree = Tree::build(&pts, planar).unwrap();
            let dist2 = |a: DVec3, b: DVec3| {
                if planar {
                    a.truncate().distance_squared(b.truncate())
                } else {
                    a.distance_squared(b)
                }
            };
            let mut got = Vec::new();
            for (radius, max_nn) in [(0.15, 30), (0.6, 30), (0.6, 5)] {
                for q in pts.iter().step_by(37) {
                    tree.hybrid(*q, radius, max_nn, &mut got);
                    let mut want: Vec<(f64, u32)> = pts
                        .iter()
                        .enumerate()
                        .map(|(i, p)| (dist2(*p, *q), i as u32))
                        .filter(|(d2, _)| *d2 < radius * radius)
                        .collect();
                    want.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                    want.truncate(max_nn);
                    let mut g: Vec<u32> = got.iter().map(|&(_, i)| i).collect();
                    let mut w: Vec<u32> = want.iter().map(|&(_, i)| i).collect();
                    g.sort_unstable();
                    w.sort_unstable();
                    assert_eq!(g, w, "planar {planar}, radius {radius}, max_nn {max_nn}, at {q}");
                }
            }
        }
    }

    /// The closed-form smallest eigenvector agrees with nalgebra's iterative solver (to 1e-9 in
    /// direction) on covariances of random neighbourhoods, flat ones (an exact zero eigenvalue)
    /// and line-like ones; a diagonal matrix gives the axis of its smallest entry.
    #[test]
    fn fast_eigenvector_matches_nalgebra() {
        let key = rng_key(3, 0, 0, 0);
        for case in 0..300u32 {
            // Three axis lengths, some flat (0) or line-like (two small).
            let spread = match case % 3 {
                0 => DVec3::new(1.0, 0.5, 0.2),
                1 => DVec3::new(1.0, 0.7, 0.0),
                _ => DVec3::new(1.0, 0.01, 0.002),
            };
            let rot = DQuat::from_euler(glam::EulerRot::ZYX, case as f64 * 0.7, case as f64 * 0.3, case as f64 * 1.1);
            let pts: Vec<DVec3> = (0..20u32)
                .map(|i| {
                    let n = |j: u32| rng_normal(key, case * 100 + i * 3 + j) as f64;
                    rot * (DVec3::new(n(0), n(1), n(2)) * spread) + DVec3::new(3.0, -2.0, 1.0)
                })
                .collect();
            let idx: Vec<(f64, u32)> = (0..20).map(|i| (0.0, i)).collect();
            let fast = plane_normal(&pts, &idx);
            let mean = pts.iter().sum::<DVec3>() / 20.0;
            let mut c = Matrix3::<f64>::zeros();
            for p in &pts {
                let d = *p - mean;
                let d = Vector3::new(d.x, d.y, d.z);
                c.ger(1.0 / 20.0, &d, &d, 1.0);
            }
            let eig = c.symmetric_eigen();
            let k = eig.eigenvalues.imin();
            let v = eig.eigenvectors.column(k);
            let slow = DVec3::new(v[0], v[1], v[2]);
            assert!((fast.length() - 1.0).abs() < 1e-12, "case {case}: {fast}");
            assert!(fast.dot(slow).abs() > 1.0 - 1e-9, "case {case}: {fast} vs {slow}");
        }
        let d = DMat3::from_diagonal(DVec3::new(2.0, 0.5, 1.0));
        assert_eq!(smallest_eigenvector(d), DVec3::Y);
        assert_eq!(smallest_eigenvector(DMat3::ZERO), DVec3::ZERO);
    }
}
