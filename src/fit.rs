//! Line and plane features from range scans: total-least-squares line and plane fits, split and
//! merge on ordered 2-D scans, and RANSAC lines (2-D) and planes (3-D), after the lecture's
//! "Line extraction", "Split and merge" and "RANSAC".
//!
//! # Lines and planes
//! A line is kept in Hessian normal form `x cos α + y sin α = r` with `r ≥ 0` ([`LineFit`]): unlike
//! the lecture's `y = m x + c` it has no trouble with vertical walls. A line is fitted by total
//! least squares ([`fit_line`]): it minimises the perpendicular distances of the points, not the
//! vertical ones of `Σ (y − m x − c)²`, which treats x as exact, tilts the fit towards horizontal
//! when both coordinates are noisy (a range scan's are) and breaks down (m → ∞) on a vertical
//! wall. The TLS line passes through the centroid along the principal axis of the points'
//! scatter matrix. A plane is `n·x = d` with a unit normal `n` and `d ≥ 0` ([`PlaneFit`]),
//! fitted the same way: its normal is the scatter matrix's least eigenvector.
//!
//! # Split and merge ([`split_and_merge`], [`SplitMergeParams`])
//! The scan (points in scan order, invalid returns removed) is cut into runs wherever two
//! consecutive points are more than `gap_m` apart. Each run is split recursively while a point
//! lies farther than `split_m` from the line through the piece's two extreme points
//! ([`point_line_distance`]); the break goes at that most distant point or at one of its
//! neighbours nearly as far (within `split_m`), whichever leaves the two halves the least
//! squared residual, so that noise does not cut a corner a few points off. Consecutive pieces of
//! a run whose fits agree within `merge_angle_deg` and `merge_m` are merged when no point of the
//! pieces is farther than `split_m` from their common fit; pieces with fewer than `min_points`
//! points or shorter than `min_length_m` are then dropped, and the merge runs once more (pieces
//! that a dropped spike kept apart join). Every line carries the total-least-squares fit over
//! its points.
//!
//! | field             | unit | default | valid range   | meaning                                        |
//! |-------------------|------|---------|---------------|------------------------------------------------|
//! | `gap_m`           | m    | 0.20    | > 0, finite   | larger steps between neighbours start a new run |
//! | `split_m`         | m    | 0.03    | > 0, finite   | split when a point is farther from the chord   |
//! | `min_points`      | –    | 8       | ≥ 2           | fewer points: the piece is dropped             |
//! | `min_length_m`    | m    | 0.20    | ≥ 0, finite   | shorter pieces are dropped                     |
//! | `merge_angle_deg` | deg  | 5.0     | 0 to 90       | merge candidates differ by at most this angle  |
//! | `merge_m`         | m    | 0.05    | ≥ 0, finite   | … and the shorter's ends lie this near the longer's line |
//! | `closed`          | –    | true    | –             | the last point neighbours the first (360° scan) |
//!
//! # RANSAC ([`ransac_lines`], [`ransac_planes`], [`RansacParams`])
//! Draw a minimal sample (2 points for a line, 3 for a plane), count the points within `inlier_m`
//! of its model, and repeat `k = ⌈log(1 − p) / log(1 − wˢ)⌉` times ([`ransac_iterations`]),
//! where `w` is the inlier fraction of the best model so far (adaptive), at most
//! `max_iterations` times. The best model is refitted by least squares on its inliers; its
//! inliers are removed and the search repeats (sequential extraction) for up to `max_models`
//! models while at least `min_inliers` points remain and the best model has as many inliers.
//! Draws come from [`crate::cpu::rng`]: a seed gives the same features on every machine.
//!
//! | field                 | unit | default (lines / planes) | valid range  | meaning                   |
//! |-----------------------|------|--------------------------|--------------|---------------------------|
//! | `inlier_m`            | m    | 0.02 / 0.02              | > 0, finite  | inlier distance threshold |
//! | `success_probability` | –    | 0.999 / 0.999            | 0 < p < 1    | wanted chance of one clean sample |
//! | `max_iterations`      | –    | 1000 / 2000              | 1 to 10⁷     | bound on the samples drawn per model |
//! | `min_inliers`         | –    | 15 / 100                 | ≥ 3          | weaker models end the extraction |
//! | `max_models`          | –    | 8 / 8                    | ≥ 1          | most models extracted     |

use glam::{DVec2, DVec3};

use crate::cpu::rng::{rng_key, rng_uniform};
use crate::error::{Error, Result};

/// Where parameter errors point: the parameters come from code or the command line.
const PARAMS_PATH: &str = "<command line>";

/// Most samples RANSAC may be asked to draw per model (draw counters stay within `u32`).
pub const MAX_RANSAC_ITERATIONS: u32 = 10_000_000;

// ---------------------------------------------------------------------------------------------
// Line and plane fits
// ---------------------------------------------------------------------------------------------

/// A fitted line `x cos α + y sin α = r` (`r ≥ 0`) with the extent and quality of its points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineFit {
    /// Angle α of the unit normal `(cos α, sin α)`, radians in (−π, π].
    pub alpha_rad: f64,
    /// Distance r of the line from the origin, metres, ≥ 0.
    pub r_m: f64,
    /// Start of the extent on the line (the first point projected onto it), metres.
    pub start: DVec2,
    /// End of the extent on the line (the last point projected onto it), metres.
    pub end: DVec2,
    /// Points the line was fitted over.
    pub count: usize,
    /// Root-mean-square perpendicular distance of those points from the line, metres.
    pub rms_m: f64,
}

impl LineFit {
    /// Unit normal `(cos α, sin α)`, pointing from the origin towards the line.
    pub fn normal(&self) -> DVec2 {
        DVec2::from_angle(self.alpha_rad)
    }

    /// Unit direction along the line (the normal turned by +90°).
    pub fn direction(&self) -> DVec2 {
        self.normal().perp()
    }

    /// Signed perpendicular distance of `p` from the line, metres: positive on the side away
    /// from the origin.
    pub fn signed_distance(&self, p: DVec2) -> f64 {
        p.dot(self.normal()) - self.r_m
    }

    /// The foot of the perpendicular from `p` onto the line.
    pub fn project(&self, p: DVec2) -> DVec2 {
        p - self.signed_distance(p) * self.normal()
    }

    /// Length of the extent from `start` to `end`, metres.
    pub fn length_m(&self) -> f64 {
        self.start.distance(self.end)
    }

    /// Middle of the extent.
    pub fn midpoint(&self) -> DVec2 {
        0.5 * (self.start + self.end)
    }
}

/// A fitted plane `n·x = d` (`|n| = 1`, `d ≥ 0`) with the quality of its points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaneFit {
    /// Unit normal n, pointing from the origin towards the plane.
    pub normal: DVec3,
    /// Distance d of the plane from the origin, metres, ≥ 0.
    pub d_m: f64,
    /// Centroid of the points, metres (it lies on the plane).
    pub centroid: DVec3,
    /// Points the plane was fitted over.
    pub count: usize,
    /// Root-mean-square perpendicular distance of those points from the plane, metres.
    pub rms_m: f64,
}

impl PlaneFit {
    /// Signed perpendicular distance of `p` from the plane, metres: positive on the side away
    /// from the origin.
    pub fn signed_distance(&self, p: DVec3) -> f64 {
        p.dot(self.normal) - self.d_m
    }
}

/// The lecture's signed distance of `p = (u, v)` from the line through `a = (x1, y1)` and
/// `b = (x2, y2)`: `r = u(y1 − y2) + v(x2 − x1) + y2·x1 − y1·x2`, `d = r / D` with `D = |b − a|`.
/// Positive when `p` lies to the left of the direction a → b. `None` when `a` and `b` coincide
/// (no line) or a coordinate is not finite.
pub fn point_line_distance(p: DVec2, a: DVec2, b: DVec2) -> Option<f64> {
    let (u, v, x1, y1, x2, y2) = (p.x, p.y, a.x, a.y, b.x, b.y);
    let r = u * (y1 - y2) + v * (x2 - x1) + y2 * x1 - y1 * x2;
    let length = a.distance(b);
    let d = r / length;
    (length > 0.0 && d.is_finite()).then_some(d)
}

/// Total-least-squares line through `points`, with the extent from the first to the last point
/// projected onto it. `None` for fewer than two points, points that all coincide, or a point
/// that is not finite.
pub fn fit_line(points: &[DVec2]) -> Option<LineFit> {
    fit_line_iter(points.iter().copied())
}

/// Total-least-squares plane through `points` (normal = least principal axis of their
/// scatter). `None` for fewer than three points, points on one line or in one spot, or a point
/// that is not finite.
pub fn fit_plane(points: &[DVec3]) -> Option<PlaneFit> {
    fit_plane_iter(points.iter().copied())
}

/// A size below which a difference of coordinates near `c` is rounding.
fn rounding_scale(c_abs_max: f64) -> f64 {
    4.0 * f64::EPSILON * (1.0 + c_abs_max)
}

/// [`fit_line`] over any re-iterable sequence of points (index lists need no copy).
fn fit_line_iter<I: Iterator<Item = DVec2> + Clone>(points: I) -> Option<LineFit> {
    let (mut n, mut sum, mut first, mut last) = (0usize, DVec2::ZERO, None, DVec2::ZERO);
    for p in points.clone() {
        if !p.is_finite() {
            return None;
        }
        n += 1;
        sum += p;
        first.get_or_insert(p);
        last = p;
    }
    let first = first?;
    if n < 2 {
        return None;
    }
    let c = sum / n as f64;
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in points.clone() {
        let q = p - c;
        sxx += q.x * q.x;
        syy += q.y * q.y;
        sxy += q.x * q.y;
    }
    let tiny = rounding_scale(c.abs().max_element());
    if sxx + syy <= n as f64 * tiny * tiny {
        return None;
    }
    // Major axis of the scatter matrix at angle θ; the normal is perpendicular to it.
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let (normal, r) = orient_line(DVec2::new(-theta.sin(), theta.cos()), c, tiny);
    let alpha = normal.y.atan2(normal.x);
    let normal = DVec2::from_angle(alpha);
    let sum_sq: f64 = points.map(|p| (p.dot(normal) - r).powi(2)).sum();
    let mut fit = LineFit { alpha_rad: alpha, r_m: r, start: first, end: last, count: n, rms_m: 0.0 };
    fit.rms_m = (sum_sq / n as f64).sqrt();
    fit.start = fit.project(first);
    fit.end = fit.project(last);
    Some(fit)
}

/// Turns a unit line normal so that `r = c·n ≥ 0`; a line through the origin (|r| ≤ `tiny`)
/// takes the normal with x > 0 (or x = 0, y > 0), i.e. α in (−π/2, π/2].
fn orient_line(normal: DVec2, c: DVec2, tiny: f64) -> (DVec2, f64) {
    let r = c.dot(normal);
    let canonical = normal.x > 0.0 || (normal.x == 0.0 && normal.y > 0.0);
    if r < -tiny || (r.abs() <= tiny && !canonical) {
        (-normal, (-r).max(0.0))
    } else {
        (normal, r.max(0.0))
    }
}

/// Turns a unit plane normal so that `d = c·n ≥ 0`; a plane through the origin takes the
/// normal whose largest component is positive.
fn orient_plane(normal: DVec3, c: DVec3, tiny: f64) -> (DVec3, f64) {
    let d = c.dot(normal);
    let a = normal.abs();
    let largest = if a.x >= a.y && a.x >= a.z {
        normal.x
    } else if a.y >= a.z {
        normal.y
    } else {
        normal.z
    };
    if d < -tiny || (d.abs() <= tiny && largest < 0.0) {
        (-normal, (-d).max(0.0))
    } else {
        (normal, d.max(0.0))
    }
}

/// [`fit_plane`] over any re-iterable sequence of points.
fn fit_plane_iter<I: Iterator<Item = DVec3> + Clone>(points: I) -> Option<PlaneFit> {
    let (mut n, mut sum) = (0usize, DVec3::ZERO);
    for p in points.clone() {
        if !p.is_finite() {
            return None;
        }
        n += 1;
        sum += p;
    }
    if n < 3 {
        return None;
    }
    let c = sum / n as f64;
    let mut s = nalgebra::Matrix3::<f64>::zeros();
    for p in points.clone() {
        let q = nalgebra::Vector3::new(p.x - c.x, p.y - c.y, p.z - c.z);
        s += q * q.transpose();
    }
    let eigen = s.symmetric_eigen();
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| eigen.eigenvalues[i].total_cmp(&eigen.eigenvalues[j]));
    let (mid, top) = (eigen.eigenvalues[order[1]], eigen.eigenvalues[order[2]]);
    let tiny = rounding_scale(c.abs().max_element());
    if top <= n as f64 * tiny * tiny || mid <= 1e-12 * top {
        return None; // one spot or one line: no plane
    }
    let v = eigen.eigenvectors.column(order[0]);
    let normal = DVec3::new(v[0], v[1], v[2]).try_normalize()?;
    let (normal, d) = orient_plane(normal, c, tiny);
    let sum_sq: f64 = points.map(|p| (p.dot(normal) - d).powi(2)).sum();
    Some(PlaneFit { normal, d_m: d, centroid: c, count: n, rms_m: (sum_sq / n as f64).sqrt() })
}

// ---------------------------------------------------------------------------------------------
// Parameters
// ---------------------------------------------------------------------------------------------

/// A Config error on `key` saying that `value` is outside `allowed`.
fn out_of_range(key: &str, value: impl std::fmt::Display, allowed: &str) -> Error {
    Error::config(PARAMS_PATH, key, format!("{value} is out of range: allowed {allowed}"))
}

/// Checks that `value` is finite and above 0 (`positive`) or at least 0.
fn check_length(key: &str, value: f64, positive: bool) -> Result<()> {
    let ok = value.is_finite() && if positive { value > 0.0 } else { value >= 0.0 };
    match (ok, positive) {
        (true, _) => Ok(()),
        (false, true) => Err(out_of_range(key, value, "a finite length above 0 m")),
        (false, false) => Err(out_of_range(key, value, "a finite length of 0 m or more")),
    }
}

/// Parameters of [`split_and_merge`]; the defaults suit a 2-D lidar with about 5 mm range
/// noise and 0.25°–1° steps in a room (see the module's table).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SplitMergeParams {
    /// Two consecutive points farther apart than this start a new run, metres (default 0.20:
    /// above the spacing of 0.5° steps on a wall up to 4 m away at up to 70° incidence).
    pub gap_m: f64,
    /// A piece is split when a point lies farther than this from the line through its extreme
    /// points, and two pieces merge only when none of their points lies farther than this from
    /// their common fit, metres (default 0.03: six standard deviations of 5 mm range noise, so
    /// noise alone almost never splits a wall, while a 3 cm step is still found).
    pub split_m: f64,
    /// Pieces with fewer points are dropped (default 8; at least 2).
    pub min_points: usize,
    /// Pieces whose extent is shorter are dropped, metres (default 0.20).
    pub min_length_m: f64,
    /// Consecutive pieces are merge candidates when their directions differ by at most this,
    /// degrees (default 5.0; 0 to 90). Loose on purpose: a short piece's direction is uncertain
    /// (9 points over 25 cm with 5 mm noise: about 1.3°), and the common fit's most distant point
    /// decides the merge.
    pub merge_angle_deg: f64,
    /// … and when both ends of the shorter piece lie at most this far from the longer piece's
    /// line, metres (default 0.05).
    pub merge_m: f64,
    /// The scan is a full turn: its last point neighbours its first, so a wall across the
    /// scan's seam comes out as one line (default true; a scan whose ends are more than
    /// `gap_m` apart is cut there either way).
    pub closed: bool,
}

impl SplitMergeParams {
    /// The defaults of the module's table.
    pub const ROOM_LIDAR: Self = Self {
        gap_m: 0.20,
        split_m: 0.03,
        min_points: 8,
        min_length_m: 0.20,
        merge_angle_deg: 5.0,
        merge_m: 0.05,
        closed: true,
    };

    /// Checks every field against its valid range; the error names the field.
    pub fn check(&self) -> Result<()> {
        check_length("split_merge.gap_m", self.gap_m, true)?;
        check_length("split_merge.split_m", self.split_m, true)?;
        if self.min_points < 2 {
            return Err(out_of_range("split_merge.min_points", self.min_points, "2 or more points"));
        }
        check_length("split_merge.min_length_m", self.min_length_m, false)?;
        if !(0.0..=90.0).contains(&self.merge_angle_deg) {
            return Err(out_of_range("split_merge.merge_angle_deg", self.merge_angle_deg, "0 to 90 degrees"));
        }
        check_length("split_merge.merge_m", self.merge_m, false)
    }
}

impl Default for SplitMergeParams {
    fn default() -> Self {
        Self::ROOM_LIDAR
    }
}

/// Parameters of [`ransac_lines`] and [`ransac_planes`] (see the module's table).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RansacParams {
    /// A point within this distance of a model is its inlier, metres (default 0.02: four
    /// standard deviations of 5 mm range noise).
    pub inlier_m: f64,
    /// Wanted probability p that at least one sample is outlier-free (default 0.999; the extra
    /// samples over p = 0.99 are cheap next to a missed wall). Open interval (0, 1).
    pub success_probability: f64,
    /// Most samples drawn per model, whatever the formula asks (default 1000 for lines, 2000
    /// for planes; 1 to [`MAX_RANSAC_ITERATIONS`]).
    pub max_iterations: u32,
    /// Extraction stops when fewer points remain or the best model has fewer inliers
    /// (default 15 for lines, 100 for planes; at least 3).
    pub min_inliers: usize,
    /// Most models extracted (default 8; at least 1).
    pub max_models: usize,
}

impl RansacParams {
    /// Lines in a 2-D lidar scan of a room; the [`Default`].
    pub const LINES: Self =
        Self { inlier_m: 0.02, success_probability: 0.999, max_iterations: 1000, min_inliers: 15, max_models: 8 };

    /// Planes (floor, walls, ceiling) in a 3-D scan of a room.
    pub const PLANES: Self = Self { max_iterations: 2000, min_inliers: 100, ..Self::LINES };

    /// Checks every field against its valid range; the error names the field.
    pub fn check(&self) -> Result<()> {
        check_length("ransac.inlier_m", self.inlier_m, true)?;
        let p = self.success_probability;
        if !(p > 0.0 && p < 1.0) {
            return Err(out_of_range("ransac.success_probability", p, "above 0 and below 1"));
        }
        if !(1..=MAX_RANSAC_ITERATIONS).contains(&self.max_iterations) {
            let allowed = format!("1 to {MAX_RANSAC_ITERATIONS}");
            return Err(out_of_range("ransac.max_iterations", self.max_iterations, &allowed));
        }
        if self.min_inliers < 3 {
            return Err(out_of_range("ransac.min_inliers", self.min_inliers, "3 or more points"));
        }
        if self.max_models < 1 {
            return Err(out_of_range("ransac.max_models", self.max_models, "1 or more models"));
        }
        Ok(())
    }
}

impl Default for RansacParams {
    fn default() -> Self {
        Self::LINES
    }
}

// ---------------------------------------------------------------------------------------------
// Split and merge
// ---------------------------------------------------------------------------------------------

/// One line that split and merge found in a scan.
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    /// Total-least-squares fit over the segment's points; its extent runs from the first to the
    /// last of them.
    pub fit: LineFit,
    /// Indices into the input slice of the points fitted, in scan order (a segment across the
    /// seam of a closed scan runs from the end of the slice on into its start).
    pub points: Vec<usize>,
}

/// Split and merge on an ordered planar scan (see the module's doc): the lines found, in scan
/// order. Points that are not finite are skipped; a scan with too few points gives no lines.
/// Errors only for parameters out of range.
pub fn split_and_merge(points: &[DVec2], params: &SplitMergeParams) -> Result<Vec<Segment>> {
    params.check()?;
    let (runs, wraps) = cut_runs(points, params);
    let mut lines = Vec::new();
    for run in &runs {
        let pieces: Vec<Segment> = split_run(points, run, params.split_m)
            .into_iter()
            .filter_map(|(lo, hi)| piece(points, run[lo..=hi].to_vec()))
            .collect();
        // Merge, drop the small pieces, merge again: a stray piece at a wall's end joins the
        // wall first, and the wall's pieces either side of a dropped spike join afterwards.
        let big = |p: &Segment| p.points.len() >= params.min_points && p.fit.length_m() >= params.min_length_m;
        let pieces: Vec<Segment> = merge_pass(points, pieces, params, wraps).into_iter().filter(big).collect();
        lines.extend(merge_pass(points, pieces, params, wraps));
    }
    Ok(lines)
}

/// Merges each piece into the one before it where [`merge`] allows; a `cyclic` run (a closed
/// scan without gaps) also tries its last piece with its first, across the scan's seam.
fn merge_pass(points: &[DVec2], pieces: Vec<Segment>, params: &SplitMergeParams, cyclic: bool) -> Vec<Segment> {
    let mut out: Vec<Segment> = Vec::with_capacity(pieces.len());
    for p in pieces {
        if let Some(last) = out.last_mut() {
            if let Some(merged) = merge(points, last, &p, params) {
                *last = merged;
                continue;
            }
        }
        out.push(p);
    }
    if cyclic && out.len() >= 2 {
        let last = out.len() - 1;
        if let Some(merged) = merge(points, &out[last], &out[0], params) {
            out.pop();
            out[0] = merged;
        }
    }
    out
}

/// The finite points' indices cut into runs at gaps wider than `gap_m`, and whether the one run
/// closes on itself (a closed scan without any gap). A closed scan with gaps starts after its
/// widest gap, so the runs at its two ends are joined.
fn cut_runs(points: &[DVec2], params: &SplitMergeParams) -> (Vec<Vec<usize>>, bool) {
    let mut order: Vec<usize> = (0..points.len()).filter(|&i| points[i].is_finite()).collect();
    let n = order.len();
    if n < 2 {
        return (Vec::new(), false);
    }
    let gap = |k: usize| points[order[k]].distance(points[order[(k + 1) % n]]);
    let mut wraps = false;
    if params.closed {
        let widest = (0..n).max_by(|&a, &b| gap(a).total_cmp(&gap(b))).unwrap_or(n - 1);
        if gap(widest) > params.gap_m {
            order.rotate_left((widest + 1) % n);
        } else {
            wraps = true;
        }
    }
    let (mut runs, mut run) = (Vec::new(), vec![order[0]]);
    for pair in order.windows(2) {
        if points[pair[0]].distance(points[pair[1]]) > params.gap_m {
            runs.push(std::mem::take(&mut run));
        }
        run.push(pair[1]);
    }
    runs.push(run);
    (runs, wraps)
}

/// Recursive splitting of `run` (an explicit stack: a long scan cannot overflow the call
/// stack): disjoint inclusive position ranges into `run`, in scan order. A range is split when
/// a point lies farther than `split_m` from the line through its two extreme points (the
/// lecture's test). The split goes next to the most distant point or one of its neighbours that
/// are as far from that line up to `split_m`, whichever break leaves the two halves the least
/// total squared perpendicular residual ([`Moments::best_break`]): with noise the most distant
/// point is often a few points off the corner, and splitting there would leave a stray piece
/// that mixes two walls.
fn split_run(points: &[DVec2], run: &[usize], split_m: f64) -> Vec<(usize, usize)> {
    let moments = Moments::new(points, run);
    let mut out = Vec::new();
    let mut stack = vec![(0, run.len() - 1)];
    while let Some((lo, hi)) = stack.pop() {
        let (a, b) = (points[run[lo]], points[run[hi]]);
        let distance = |k: usize| {
            let p = points[run[k]];
            point_line_distance(p, a, b).map_or(p.distance(a), f64::abs)
        };
        let farthest = (lo + 1..hi).map(|k| (k, distance(k))).max_by(|a, b| a.1.total_cmp(&b.1));
        match farthest {
            Some((k, d)) if d > split_m => {
                // Candidates: the stretch around k that is as far from the chord, within split_m.
                let floor = d - split_m;
                let (mut first, mut last) = (k, k);
                while first > lo + 1 && distance(first - 1) >= floor {
                    first -= 1;
                }
                while last + 1 < hi && distance(last + 1) >= floor {
                    last += 1;
                }
                let j = moments.best_break(lo, hi, first - 1..=last);
                stack.push((j + 1, hi));
                stack.push((lo, j));
            }
            _ => out.push((lo, hi)),
        }
    }
    out
}

/// Prefix sums of a run's coordinates and their products (relative to its first point, for
/// precision): the total-least-squares residual of any stretch of the run in O(1).
struct Moments {
    /// `sums[k]` = (Σx, Σy, Σx², Σy², Σxy) over positions `0..k`.
    sums: Vec<[f64; 5]>,
}

impl Moments {
    /// The prefix sums of `run`'s points.
    fn new(points: &[DVec2], run: &[usize]) -> Self {
        let origin = run.first().map_or(DVec2::ZERO, |&i| points[i]);
        let mut sums = Vec::with_capacity(run.len() + 1);
        let mut acc = [0.0; 5];
        sums.push(acc);
        for &i in run {
            let q = points[i] - origin;
            for (a, v) in acc.iter_mut().zip([q.x, q.y, q.x * q.x, q.y * q.y, q.x * q.y]) {
                *a += v;
            }
            sums.push(acc);
        }
        Self { sums }
    }

    /// Least sum of squared perpendicular distances of positions `lo..=hi` from one line: the
    /// smaller eigenvalue of their scatter matrix.
    fn residual(&self, lo: usize, hi: usize) -> f64 {
        let n = (hi + 1 - lo) as f64;
        let s: [f64; 5] = std::array::from_fn(|c| self.sums[hi + 1][c] - self.sums[lo][c]);
        let (cxx, cyy, cxy) = (s[2] - s[0] * s[0] / n, s[3] - s[1] * s[1] / n, s[4] - s[0] * s[1] / n);
        let spread = (0.25 * (cxx - cyy).powi(2) + cxy * cxy).sqrt();
        (0.5 * (cxx + cyy) - spread).max(0.0)
    }

    /// The `j` in `candidates` (within `lo..hi`) that splits `lo..=hi` into `lo..=j` and
    /// `j+1..=hi` with the least total residual.
    fn best_break(&self, lo: usize, hi: usize, candidates: std::ops::RangeInclusive<usize>) -> usize {
        let fallback = *candidates.start();
        candidates
            .map(|k| (k, self.residual(lo, k) + self.residual(k + 1, hi)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map_or(fallback, |(k, _)| k)
    }
}

/// A segment over the points at `indices`, or `None` when they fit no line.
fn piece(points: &[DVec2], indices: Vec<usize>) -> Option<Segment> {
    let fit = fit_line_iter(indices.iter().map(|&i| points[i]))?;
    Some(Segment { fit, points: indices })
}

/// `a` and `b` (consecutive, `a` first) as one segment, when their fits agree within the merge
/// thresholds and no point of either is farther than `split_m` from the common fit.
fn merge(points: &[DVec2], a: &Segment, b: &Segment, params: &SplitMergeParams) -> Option<Segment> {
    let (da, db) = (a.fit.direction(), b.fit.direction());
    let angle = da.perp_dot(db).abs().atan2(da.dot(db).abs());
    // The shorter piece's direction is the less certain one: measure its ends from the longer's line.
    let (long, short) = if a.fit.length_m() >= b.fit.length_m() { (a, b) } else { (b, a) };
    let offset = long.fit.signed_distance(short.fit.start).abs().max(long.fit.signed_distance(short.fit.end).abs());
    if angle > params.merge_angle_deg.to_radians() || offset > params.merge_m {
        return None;
    }
    let indices: Vec<usize> = a.points.iter().chain(&b.points).copied().collect();
    let merged = piece(points, indices)?;
    let worst = merged.points.iter().map(|&i| merged.fit.signed_distance(points[i]).abs()).fold(0.0, f64::max);
    (worst <= params.split_m).then_some(merged)
}

// ---------------------------------------------------------------------------------------------
// RANSAC
// ---------------------------------------------------------------------------------------------

/// Samples RANSAC needs so that, with probability `success_probability` (p), at least one
/// sample of `sample_size` (s) points is outlier-free when a fraction `inlier_fraction` (w) of
/// the points are inliers: `k = ⌈log(1 − p) / log(1 − wˢ)⌉`. Edge cases: p ≤ 0 gives 0;
/// w ≥ 1 or s = 0 gives 1; p ≥ 1, w ≤ 0, NaN or a k beyond `u64` gives `u64::MAX`. The ratio
/// loses 1e-9 before rounding up, so a k that is an integer up to rounding is not raised by one.
pub fn ransac_iterations(success_probability: f64, inlier_fraction: f64, sample_size: u32) -> u64 {
    let (p, w) = (success_probability, inlier_fraction);
    if p.is_nan() || w.is_nan() {
        return u64::MAX;
    }
    if p <= 0.0 {
        return 0;
    }
    if w >= 1.0 || sample_size == 0 {
        return 1;
    }
    if p >= 1.0 || w <= 0.0 {
        return u64::MAX;
    }
    let ws = w.powi(sample_size.min(i32::MAX as u32) as i32);
    let denominator = (-ws).ln_1p(); // log(1 − wˢ) < 0, exact for small wˢ
    if denominator >= 0.0 {
        return u64::MAX; // wˢ underflowed
    }
    let k = ((1.0 - p).ln() / denominator - 1e-9).ceil();
    if k >= u64::MAX as f64 {
        u64::MAX
    } else {
        k.max(1.0) as u64
    }
}

/// One line that RANSAC found.
#[derive(Clone, Debug, PartialEq)]
pub struct RansacLine {
    /// Least-squares fit over the inliers; its extent spans their projections (the inliers need
    /// not be in scan order).
    pub fit: LineFit,
    /// Indices into the input slice of the best sample's inliers, ascending.
    pub inliers: Vec<usize>,
    /// Samples drawn for this line.
    pub iterations: u32,
}

/// One plane that RANSAC found.
#[derive(Clone, Debug, PartialEq)]
pub struct RansacPlane {
    /// Least-squares (PCA) fit over the inliers.
    pub fit: PlaneFit,
    /// Indices into the input slice of the best sample's inliers, ascending.
    pub inliers: Vec<usize>,
    /// Samples drawn for this plane.
    pub iterations: u32,
}

/// Sequential RANSAC line extraction from 2-D points (see the module's doc), strongest line
/// first. Points that are not finite are skipped; too few points give no lines. The same
/// `seed` gives the same lines. Errors only for parameters out of range.
pub fn ransac_lines(points: &[DVec2], params: &RansacParams, seed: u32) -> Result<Vec<RansacLine>> {
    params.check()?;
    let finite: Vec<usize> = (0..points.len()).filter(|&i| points[i].is_finite()).collect();
    let model = |s: &[usize]| two_point_line(points[s[0]], points[s[1]]);
    let distance = |m: &(DVec2, f64), i: usize| (points[i].dot(m.0) - m.1).abs();
    let found = sequential(finite, 2, params, seed, model, distance, |inliers| {
        let fit = fit_line_iter(inliers.iter().map(|&i| points[i]))?;
        Some(span_extent(fit, inliers.iter().map(|&i| points[i])))
    });
    Ok(found.into_iter().map(|(fit, inliers, iterations)| RansacLine { fit, inliers, iterations }).collect())
}

/// Sequential RANSAC plane extraction from 3-D points (see the module's doc), strongest plane
/// first. Points that are not finite are skipped; too few points give no planes. The same
/// `seed` gives the same planes. Errors only for parameters out of range.
pub fn ransac_planes(points: &[DVec3], params: &RansacParams, seed: u32) -> Result<Vec<RansacPlane>> {
    params.check()?;
    let finite: Vec<usize> = (0..points.len()).filter(|&i| points[i].is_finite()).collect();
    let model = |s: &[usize]| three_point_plane(points[s[0]], points[s[1]], points[s[2]]);
    let distance = |m: &(DVec3, f64), i: usize| (points[i].dot(m.0) - m.1).abs();
    let found = sequential(finite, 3, params, seed, model, distance, |inliers| {
        fit_plane_iter(inliers.iter().map(|&i| points[i]))
    });
    Ok(found.into_iter().map(|(fit, inliers, iterations)| RansacPlane { fit, inliers, iterations }).collect())
}

/// The line through `a` and `b` as (unit normal, offset), or `None` when they coincide.
fn two_point_line(a: DVec2, b: DVec2) -> Option<(DVec2, f64)> {
    let along = b - a;
    if along.length() <= rounding_scale(a.abs().max_element()) {
        return None;
    }
    let normal = along.perp().normalize();
    Some((normal, normal.dot(a)))
}

/// The plane through `a`, `b` and `c` as (unit normal, offset), or `None` when they are
/// (nearly) collinear.
fn three_point_plane(a: DVec3, b: DVec3, c: DVec3) -> Option<(DVec3, f64)> {
    let (ab, ac) = (b - a, c - a);
    let cross = ab.cross(ac);
    let length = cross.length();
    if length.is_nan() || length <= 1e-12 * ab.length() * ac.length() {
        return None;
    }
    let normal = cross / length;
    Some((normal, normal.dot(a)))
}

/// `fit` with its extent widened to the extreme projections of `points` along the line.
fn span_extent(mut fit: LineFit, points: impl Iterator<Item = DVec2>) -> LineFit {
    let (along, foot) = (fit.direction(), fit.r_m * fit.normal());
    let (lo, hi) =
        points.map(|p| p.dot(along)).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), t| (lo.min(t), hi.max(t)));
    fit.start = foot + lo * along;
    fit.end = foot + hi * along;
    fit
}

/// Sequential extraction: up to `max_models` times, the best model among `active` (indices),
/// refitted by `refit` on its inliers, whose inliers then leave `active`. Each model's draws
/// come from its own stream of `seed`.
fn sequential<M, F>(
    mut active: Vec<usize>,
    sample_size: usize,
    params: &RansacParams,
    seed: u32,
    model: impl Fn(&[usize]) -> Option<M>,
    distance: impl Fn(&M, usize) -> f64,
    refit: impl Fn(&[usize]) -> Option<F>,
) -> Vec<(F, Vec<usize>, u32)> {
    let mut found = Vec::new();
    for index in 0..params.max_models {
        if active.len() < params.min_inliers.max(sample_size) {
            break;
        }
        let key = rng_key(seed, index as u32, sample_size as u32, 0);
        let Some((best, iterations)) = best_model(&active, sample_size, params, key, &model, &distance) else {
            break;
        };
        let inliers: Vec<usize> = active.iter().copied().filter(|&i| distance(&best, i) <= params.inlier_m).collect();
        if inliers.len() < params.min_inliers {
            break;
        }
        let Some(fit) = refit(&inliers) else { break };
        active.retain(|i| inliers.binary_search(i).is_err());
        found.push((fit, inliers, iterations));
    }
    found
}

/// The RANSAC loop over `active`: the model with the most inliers and the samples drawn, or
/// `None` when no sample gave a model. The bound `k` shrinks as the best inlier fraction grows.
fn best_model<M>(
    active: &[usize],
    sample_size: usize,
    params: &RansacParams,
    key: u32,
    model: &impl Fn(&[usize]) -> Option<M>,
    distance: &impl Fn(&M, usize) -> f64,
) -> Option<(M, u32)> {
    let mut bound = u64::from(params.max_iterations);
    let (mut best, mut best_count, mut iteration) = (None, 0usize, 0u32);
    let mut sample = [0usize; 3];
    let sample = &mut sample[..sample_size];
    while u64::from(iteration) < bound {
        draw_distinct(key, iteration, active.len(), sample);
        iteration += 1;
        let mut picked = [0usize; 3];
        for (p, &k) in picked.iter_mut().zip(sample.iter()) {
            *p = active[k];
        }
        let Some(candidate) = model(&picked[..sample_size]) else { continue };
        let count = active.iter().filter(|&&i| distance(&candidate, i) <= params.inlier_m).count();
        if count > best_count {
            best_count = count;
            best = Some(candidate);
            let w = count as f64 / active.len() as f64;
            bound = ransac_iterations(params.success_probability, w, sample_size as u32)
                .min(u64::from(params.max_iterations));
        }
    }
    best.map(|m| (m, iteration))
}

/// Fills `out` with distinct positions in `0..m` (`m ≥ out.len()`, at most 3 places), from
/// draws `iteration·s + t` of stream `key`: the t-th draw picks among the `m − t` positions
/// not yet taken.
fn draw_distinct(key: u32, iteration: u32, m: usize, out: &mut [usize]) {
    let s = out.len();
    for t in 0..s {
        let u = rng_uniform(key, iteration.wrapping_mul(s as u32).wrapping_add(t as u32)) as f64;
        let free = m - t;
        let mut x = ((u * free as f64) as usize).min(free - 1);
        let mut taken = [usize::MAX; 3];
        taken[..t].copy_from_slice(&out[..t]);
        taken[..t].sort_unstable();
        for &c in &taken[..t] {
            if x >= c {
                x += 1;
            }
        }
        out[t] = x;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cpu::rng::rng_normal;
    use std::f64::consts::{FRAC_PI_2, PI};

    /// `a − b` wrapped into (−π, π].
    fn wrap(a: f64, b: f64) -> f64 {
        let d = a - b;
        d.sin().atan2(d.cos())
    }

    /// Angle between two undirected lines with unit directions `a` and `b`, radians in [0, π/2].
    fn line_angle(a: DVec2, b: DVec2) -> f64 {
        a.perp_dot(b).abs().atan2(a.dot(b).abs())
    }

    /// The Config error's key, or a panic naming what came instead.
    fn config_key(result: Result<()>) -> String {
        match result {
            Err(Error::Config { key, message, .. }) => {
                assert!(message.contains("allowed"), "{key}: message without the allowed range: {message}");
                key
            }
            other => panic!("expected a Config error, got {other:?}"),
        }
    }

    /// Points `r·n + t·d` (n = (cos α, sin α), d = n turned +90°) on `x cos α + y sin α = r`
    /// give back α and r to 1e-9, a zero residual and the first and last points as the extent.
    /// α = 0 and π are vertical lines (x = ±r), ±π/2 horizontal ones.
    #[test]
    fn fit_line_recovers_hessian_form() {
        for &alpha in &[0.0, FRAC_PI_2, PI, -FRAC_PI_2, 0.3, 2.5, -2.0, -0.75] {
            for &r in &[1.7, 0.6] {
                let (n, d) = (DVec2::from_angle(alpha), DVec2::from_angle(alpha).perp());
                let pts: Vec<DVec2> = (0..10).map(|i| r * n + (-1.3 + 0.37 * i as f64) * d).collect();
                let fit = fit_line(&pts).expect("ten points on a line fit it");
                assert!(wrap(fit.alpha_rad, alpha).abs() < 1e-9, "α {} for {alpha}", fit.alpha_rad);
                assert!((fit.r_m - r).abs() < 1e-9, "r {} for {r} at α {alpha}", fit.r_m);
                assert!(fit.rms_m < 1e-9 && fit.count == 10);
                assert!(fit.start.distance(pts[0]) < 1e-9 && fit.end.distance(pts[9]) < 1e-9);
                assert!((fit.length_m() - 0.37 * 9.0).abs() < 1e-9);
            }
        }
    }

    /// Hand-computed TLS fits of symmetric point sets.
    /// Vertical wall (2 ± 0.01, 0) and (2 ± 0.01, 3): centroid (2, 1.5), Sxx = 4·0.01² = 4e-4,
    /// Syy = 4·1.5² = 9, Sxy = 0, so the line is x = 2 (α = 0, r = 2), every residual is 0.01 m
    /// (rms 0.01); `y = m x + c` has no answer here. Rectangle (0, ±0.1), (2, ±0.1) around the
    /// origin's x axis: the line y = 0 through the origin takes α = +π/2 (canonical), r = 0,
    /// rms = 0.1, extent (0, 0) to (2, 0).
    #[test]
    fn fit_line_hand_examples() {
        let wall = [DVec2::new(2.01, 0.0), DVec2::new(1.99, 0.0), DVec2::new(2.01, 3.0), DVec2::new(1.99, 3.0)];
        let fit = fit_line(&wall).expect("a wall");
        assert!(wrap(fit.alpha_rad, 0.0).abs() < 1e-12 && (fit.r_m - 2.0).abs() < 1e-12, "{fit:?}");
        assert!((fit.rms_m - 0.01).abs() < 1e-12, "{fit:?}");

        let rect = [DVec2::new(0.0, 0.1), DVec2::new(0.0, -0.1), DVec2::new(2.0, 0.1), DVec2::new(2.0, -0.1)];
        let fit = fit_line(&rect).expect("a rectangle");
        assert!((fit.alpha_rad - FRAC_PI_2).abs() < 1e-12 && fit.r_m.abs() < 1e-12, "{fit:?}");
        assert!((fit.rms_m - 0.1).abs() < 1e-12, "{fit:?}");
        assert!(fit.start.distance(DVec2::ZERO) < 1e-12 && fit.end.distance(DVec2::new(2.0, 0.0)) < 1e-12);
    }

    /// Worked example: a = (1, 1), b = (4, 5), D = 5. For p = (4, 1):
    /// r = 4(1 − 5) + 1(4 − 1) + 5·1 − 1·4 = −12, d = −2.4; by hand, p − a = (3, 0) and the
    /// cross product (3, 4) × (3, 0) = −12, so p lies 12/5 = 2.4 m to the right of a → b.
    /// For p = (1, 5): r = −4 + 15 + 5 − 4 = 12, d = +2.4 (to the left).
    #[test]
    fn two_point_distance_worked_example() {
        let (a, b) = (DVec2::new(1.0, 1.0), DVec2::new(4.0, 5.0));
        let right = point_line_distance(DVec2::new(4.0, 1.0), a, b).expect("a line");
        let left = point_line_distance(DVec2::new(1.0, 5.0), a, b).expect("a line");
        assert!((right + 2.4).abs() < 1e-12 && (left - 2.4).abs() < 1e-12, "{right} {left}");
        // The same as the TLS line's perpendicular distance of the point.
        let fit = fit_line(&[a, b]).expect("two points");
        assert!((fit.signed_distance(DVec2::new(4.0, 1.0)).abs() - 2.4).abs() < 1e-12);
        assert_eq!(point_line_distance(DVec2::ONE, a, a), None);
    }

    /// k = ⌈log(1 − p) / log(1 − wˢ)⌉ by hand:
    /// p 0.99, w 0.5, s 2: log 0.01 / log 0.75 = −4.6052 / −0.28768 = 16.01 → 17;
    /// p 0.99, w 0.5, s 3: −4.6052 / log 0.875 (−0.13353) = 34.49 → 35;
    /// p 0.99, w 0.6, s 2: −4.6052 / log 0.64 (−0.44629) = 10.32 → 11;
    /// p 0.999, w 0.6, s 2: −6.9078 / −0.44629 = 15.48 → 16;
    /// p 0.95, w 0.8, s 2: log 0.05 (−2.9957) / log 0.36 (−1.0217) = 2.93 → 3.
    #[test]
    fn iteration_count_formula() {
        assert_eq!(ransac_iterations(0.99, 0.5, 2), 17);
        assert_eq!(ransac_iterations(0.99, 0.5, 3), 35);
        assert_eq!(ransac_iterations(0.99, 0.6, 2), 11);
        assert_eq!(ransac_iterations(0.999, 0.6, 2), 16);
        assert_eq!(ransac_iterations(0.95, 0.8, 2), 3);
        assert_eq!(ransac_iterations(0.99, 1.0, 2), 1);
        assert_eq!(ransac_iterations(0.99, 0.0, 2), u64::MAX);
        assert_eq!(ransac_iterations(0.0, 0.5, 2), 0);
        assert_eq!(ransac_iterations(0.99, 1e-200, 3), u64::MAX);
    }

    /// A 360° scan in 0.5° steps from `sensor` inside the square room [0, 4]², in the sensor's
    /// frame, with `noise_m` Gaussian range noise of stream `seed` (ray–segment intersection).
    fn room_scan(sensor: DVec2, noise_m: f64, seed: u32) -> Vec<DVec2> {
        let c = [DVec2::new(0.0, 0.0), DVec2::new(4.0, 0.0), DVec2::new(4.0, 4.0), DVec2::new(0.0, 4.0)];
        let key = rng_key(seed, 0, 0, 0);
        (0..720u32)
            .map(|i| {
                let dir = DVec2::from_angle((i as f64 * 0.5).to_radians());
                let range = (0..4)
                    .filter_map(|w| {
                        let (a, e) = (c[w], c[(w + 1) % 4] - c[w]);
                        let den = dir.perp_dot(e);
                        let t = (a - sensor).perp_dot(e) / den;
                        let u = (a - sensor).perp_dot(dir) / den;
                        (den != 0.0 && t > 0.0 && (0.0..=1.0).contains(&u)).then_some(t)
                    })
                    .fold(f64::INFINITY, f64::min);
                dir * (range + noise_m * rng_normal(key, i) as f64)
            })
            .collect()
    }

    /// Split and merge on the room scanned from (1.3, 0.8): in the sensor's frame the walls are
    /// x = 2.7 (α 0, r 2.7), y = 3.2 (α 90°, r 3.2), x = −1.3 (α 180°, r 1.3) and y = −0.8
    /// (α −90°, r 0.8); likewise from (2.9, 1.1) (r 1.1, 2.9, 2.9, 1.1). Without noise and with
    /// 5 mm range noise (20 seeds each) exactly four lines come back, one per wall, within 0.5°
    /// and 2 cm, each nearly the wall's 4 m long (the wall at α 0 crosses the scan's seam).
    #[test]
    fn split_and_merge_finds_the_four_walls() {
        for sensor in [DVec2::new(1.3, 0.8), DVec2::new(2.9, 1.1)] {
            let (x, y) = (sensor.x, sensor.y);
            let walls = [(0.0, 4.0 - x), (FRAC_PI_2, 4.0 - y), (PI, x), (-FRAC_PI_2, y)];
            for (noise, seed) in std::iter::once((0.0, 0)).chain((1..=20).map(|s| (0.005, s))) {
                room_walls(
                    &walls,
                    &room_scan(sensor, noise, seed),
                    &format!("sensor {sensor} noise {noise} seed {seed}"),
                );
            }
        }
    }

    /// Checks that split and merge on `scan` gives exactly one line per wall (α, r), within 0.5°
    /// and 2 cm, and over 3.7 m of the wall's 4 m.
    fn room_walls(walls: &[(f64, f64); 4], scan: &[DVec2], case: &str) {
        let lines = split_and_merge(scan, &SplitMergeParams::default()).expect("defaults are valid");
        let found: Vec<(f64, f64)> = lines.iter().map(|l| (l.fit.alpha_rad.to_degrees(), l.fit.r_m)).collect();
        assert_eq!(lines.len(), 4, "{case}: {found:?}");
        for &(alpha, r) in walls {
            let hits: Vec<&Segment> = lines
                .iter()
                .filter(|l| wrap(l.fit.alpha_rad, alpha).abs() <= 0.5f64.to_radians() && (l.fit.r_m - r).abs() <= 0.02)
                .collect();
            assert_eq!(hits.len(), 1, "{case}: wall α {alpha} r {r}: {found:?}");
            assert!(hits[0].fit.length_m() > 3.7, "{case}: wall r {r}: {} m", hits[0].fit.length_m());
        }
    }

    /// Two collinear pieces of the wall y = 1 (x from −2 to −0.5 and from 0.5 to 2, 5 cm steps,
    /// 31 points each) separated by a 1 m hole stay two lines (α 90°, r 1); three far points
    /// form a run below `min_points` and are dropped; a NaN return is skipped. Open or closed,
    /// the far points' gaps cut the scan.
    #[test]
    fn gaps_cut_and_small_runs_drop() {
        let mut scan: Vec<DVec2> = (0..31).map(|i| DVec2::new(-2.0 + 0.05 * i as f64, 1.0)).collect();
        scan.push(DVec2::NAN);
        scan.extend((0..31).map(|i| DVec2::new(0.5 + 0.05 * i as f64, 1.0)));
        scan.extend([DVec2::new(5.0, 5.0), DVec2::new(5.01, 5.0), DVec2::new(5.02, 5.0)]);
        for closed in [false, true] {
            let params = SplitMergeParams { closed, ..SplitMergeParams::default() };
            let lines = split_and_merge(&scan, &params).expect("valid");
            assert_eq!(lines.len(), 2, "closed {closed}: {lines:?}");
            for (l, first) in lines.iter().zip([0, 32]) {
                assert!((l.fit.alpha_rad - FRAC_PI_2).abs() < 1e-9 && (l.fit.r_m - 1.0).abs() < 1e-9);
                assert_eq!(l.points, (first..first + 31).collect::<Vec<_>>());
            }
        }
    }

    /// A wall y = 1 (81 points, x from −2 to 2 in 5 cm steps) with a two-point spike 10 cm
    /// proud at x = 0 and 0.05: the spike is split off (0.1 m > `split_m`), its piece is too
    /// small and dropped, and the wall's two halves merge again into one line α = 90°, r = 1
    /// over the 79 wall points.
    #[test]
    fn a_spike_is_dropped_and_the_wall_rejoins() {
        let scan: Vec<DVec2> =
            (0..81).map(|i| DVec2::new(-2.0 + 0.05 * i as f64, if i == 40 || i == 41 { 1.1 } else { 1.0 })).collect();
        let lines =
            split_and_merge(&scan, &SplitMergeParams { closed: false, ..SplitMergeParams::default() }).expect("valid");
        assert_eq!(lines.len(), 1, "{lines:?}");
        let l = &lines[0];
        assert!((l.fit.alpha_rad - FRAC_PI_2).abs() < 1e-9 && (l.fit.r_m - 1.0).abs() < 1e-9, "{:?}", l.fit);
        assert_eq!(l.points, (0..40).chain(42..81).collect::<Vec<_>>());
    }

    /// Empty, one-point, coincident and non-finite inputs give no lines, no planes, no fits.
    #[test]
    fn too_few_points_give_nothing() {
        let p = SplitMergeParams::default();
        assert!(split_and_merge(&[], &p).expect("valid").is_empty());
        assert!(split_and_merge(&[DVec2::ONE], &p).expect("valid").is_empty());
        assert!(split_and_merge(&[DVec2::NAN; 20], &p).expect("valid").is_empty());
        assert!(split_and_merge(&[DVec2::ONE; 20], &p).expect("valid").is_empty());
        let r = RansacParams::default();
        assert!(ransac_lines(&[], &r, 1).expect("valid").is_empty());
        assert!(ransac_lines(&[DVec2::ZERO, DVec2::ONE], &r, 1).expect("valid").is_empty());
        assert!(ransac_lines(&[DVec2::ONE; 40], &r, 1).expect("valid").is_empty());
        assert!(ransac_planes(&[DVec3::ONE; 200], &RansacParams::PLANES, 1).expect("valid").is_empty());
        assert!(ransac_planes(&[], &RansacParams::PLANES, 1).expect("valid").is_empty());
        assert_eq!(fit_line(&[]), None);
        assert_eq!(fit_line(&[DVec2::new(0.1, 0.7); 3]), None);
        assert_eq!(fit_line(&[DVec2::ZERO, DVec2::new(f64::NAN, 1.0)]), None);
        assert_eq!(fit_plane(&[DVec3::X, DVec3::Y]), None);
        assert_eq!(fit_plane(&[DVec3::ZERO, DVec3::X, 2.0 * DVec3::X, 3.0 * DVec3::X]), None);
    }

    /// 90 points on a random line (α uniform, r in [0.5, 1.5], 4 m long, 5 mm perpendicular
    /// noise) and 60 outliers uniform in [−3, 3]² (40 %): over 1000 seeds RANSAC's refitted
    /// line is within 0.5° and 2 cm of the truth in at least 99 % of runs. With p = 0.999 and
    /// w ≈ 0.6 the formula asks for 16 samples, so (1 − 0.36)¹⁶ ≈ 0.08 % of runs may miss.
    #[test]
    fn ransac_line_with_forty_percent_outliers() {
        let params = RansacParams { max_models: 1, ..RansacParams::default() };
        let mut good = 0;
        for run in 0..1000u32 {
            let key = rng_key(run, 1, 0, 0);
            let u = |n: u32| rng_uniform(key, n) as f64;
            let (alpha, r) = ((2.0 * u(0) - 1.0) * PI, 0.5 + u(1));
            let (n, d) = (DVec2::from_angle(alpha), DVec2::from_angle(alpha).perp());
            let mut pts: Vec<DVec2> = (0..90)
                .map(|i| r * n + (-2.0 + 4.0 * i as f64 / 89.0) * d + 0.005 * rng_normal(key, 100 + i) as f64 * n)
                .collect();
            pts.extend((0..60).map(|i| DVec2::new(6.0 * u(1000 + 2 * i) - 3.0, 6.0 * u(1001 + 2 * i) - 3.0)));
            let lines = ransac_lines(&pts, &params, run).expect("valid");
            if let Some(l) = lines.first() {
                if line_angle(l.fit.direction(), d) <= 0.5f64.to_radians() && (l.fit.r_m - r).abs() <= 0.02 {
                    good += 1;
                }
            }
        }
        println!("RANSAC line within 0.5° and 2 cm in {good} of 1000 runs");
        assert!(good >= 990, "only {good} of 1000 runs");
    }

    /// Sequential extraction: an L of two walls, x = 1 (60 points) and y = 2 (80 points), with 5 mm
    /// noise and 30 outliers: the longer wall first (α 90°, r 2), then the shorter one
    /// (α 0, r 1), each within 0.5° and 2 cm; the outliers are too few for a third line. The
    /// same seed gives the same lines.
    #[test]
    fn ransac_lines_sequential_and_deterministic() {
        let key = rng_key(42, 0, 0, 0);
        let g = |n: u32| 0.005 * rng_normal(key, n) as f64;
        let mut pts: Vec<DVec2> = (0..60).map(|i| DVec2::new(1.0 + g(i), -1.0 + 0.05 * i as f64)).collect();
        pts.extend((0..80).map(|i| DVec2::new(-3.0 + 0.05 * i as f64, 2.0 + g(100 + i))));
        pts.extend((0..30).map(|i| {
            DVec2::new(8.0 * rng_uniform(key, 1000 + i) as f64 - 4.0, 4.0 * rng_uniform(key, 2000 + i) as f64 - 2.0)
        }));
        let lines = ransac_lines(&pts, &RansacParams::default(), 7).expect("valid");
        let found: Vec<(f64, f64, usize)> =
            lines.iter().map(|l| (l.fit.alpha_rad.to_degrees(), l.fit.r_m, l.inliers.len())).collect();
        assert_eq!(lines.len(), 2, "{found:?}");
        for (l, (alpha, r)) in lines.iter().zip([(FRAC_PI_2, 2.0), (0.0, 1.0)]) {
            assert!(
                wrap(l.fit.alpha_rad, alpha).abs() <= 0.5f64.to_radians() && (l.fit.r_m - r).abs() <= 0.02,
                "{found:?}"
            );
        }
        assert!(lines[0].inliers.len() >= 80 && lines[1].inliers.len() >= 60, "{found:?}");
        assert_eq!(lines, ransac_lines(&pts, &RansacParams::default(), 7).expect("valid"));
    }

    /// A room corner seen from (1.2, 1.5, 1.0): floor z = 0 (400 points on 4 × 4 m), walls x = 0
    /// and y = 0 (240 points each on 4 × 2.5 m), 5 mm noise, 200 outliers in the room's box. In
    /// the sensor's frame the planes are n = (0, 0, −1), d = 1.0; n = (−1, 0, 0), d = 1.2 and
    /// n = (0, −1, 0), d = 1.5; RANSAC finds the three within 0.5° and 1 cm, floor first.
    #[test]
    fn ransac_planes_find_floor_and_walls() {
        let key = rng_key(3, 0, 0, 0);
        let g = |n: u32| 0.005 * rng_normal(key, n) as f64;
        let u = |n: u32| rng_uniform(key, n) as f64;
        let origin = DVec3::new(1.2, 1.5, 1.0);
        let mut pts = Vec::new();
        for i in 0..20u32 {
            for j in 0..20u32 {
                pts.push(DVec3::new(0.1 + 0.2 * i as f64, 0.1 + 0.2 * j as f64, g(i * 20 + j)));
            }
            for j in 0..12u32 {
                let (s, h) = (0.1 + 0.2 * i as f64, 0.1 + 0.2 * j as f64);
                pts.push(DVec3::new(g(1000 + i * 12 + j), s, h));
                pts.push(DVec3::new(s, g(2000 + i * 12 + j), h));
            }
        }
        pts.extend((0..200).map(|i| DVec3::new(4.0 * u(5000 + 3 * i), 4.0 * u(5001 + 3 * i), 2.5 * u(5002 + 3 * i))));
        let pts: Vec<DVec3> = pts.into_iter().map(|p| p - origin).collect();
        let planes = ransac_planes(&pts, &RansacParams::PLANES, 11).expect("valid");
        let found: Vec<(DVec3, f64, usize)> =
            planes.iter().map(|p| (p.fit.normal, p.fit.d_m, p.inliers.len())).collect();
        assert_eq!(planes.len(), 3, "{found:?}");
        let truth = [(DVec3::NEG_Z, 1.0), (DVec3::NEG_X, 1.2), (DVec3::NEG_Y, 1.5)];
        assert!(planes[0].fit.normal.dot(DVec3::NEG_Z) > 0.99, "floor first: {found:?}");
        for (n, d) in truth {
            let hits = planes
                .iter()
                .filter(|p| p.fit.normal.angle_between(n) <= 0.5f64.to_radians() && (p.fit.d_m - d).abs() <= 0.01)
                .count();
            assert_eq!(hits, 1, "plane n {n} d {d}: {found:?}");
        }
    }

    /// Each field out of range gives a Config error naming it and its allowed range.
    #[test]
    fn bad_parameters_name_the_field() {
        let s = SplitMergeParams::default();
        assert!(s.check().is_ok() && RansacParams::LINES.check().is_ok() && RansacParams::PLANES.check().is_ok());
        let cases = [
            (SplitMergeParams { gap_m: 0.0, ..s }, "split_merge.gap_m"),
            (SplitMergeParams { split_m: f64::NAN, ..s }, "split_merge.split_m"),
            (SplitMergeParams { min_points: 1, ..s }, "split_merge.min_points"),
            (SplitMergeParams { min_length_m: -0.1, ..s }, "split_merge.min_length_m"),
            (SplitMergeParams { merge_angle_deg: 95.0, ..s }, "split_merge.merge_angle_deg"),
            (SplitMergeParams { merge_m: f64::INFINITY, ..s }, "split_merge.merge_m"),
        ];
        for (params, key) in cases {
            assert_eq!(config_key(params.check()), key);
            assert_eq!(config_key(split_and_merge(&[DVec2::ZERO], &params).map(|_| ())), key);
        }
        let r = RansacParams::default();
        let cases = [
            (RansacParams { inlier_m: -0.02, ..r }, "ransac.inlier_m"),
            (RansacParams { success_probability: 1.0, ..r }, "ransac.success_probability"),
            (RansacParams { success_probability: 0.0, ..r }, "ransac.success_probability"),
            (RansacParams { max_iterations: 0, ..r }, "ransac.max_iterations"),
            (RansacParams { max_iterations: MAX_RANSAC_ITERATIONS + 1, ..r }, "ransac.max_iterations"),
            (RansacParams { min_inliers: 2, ..r }, "ransac.min_inliers"),
            (RansacParams { max_models: 0, ..r }, "ransac.max_models"),
        ];
        for (params, key) in cases {
            assert_eq!(config_key(params.check()), key);
            assert_eq!(config_key(ransac_lines(&[], &params, 0).map(|_| ())), key);
            assert_eq!(config_key(ransac_planes(&[], &params, 0).map(|_| ())), key);
        }
    }
}
