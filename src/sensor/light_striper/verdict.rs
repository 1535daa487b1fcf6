//! The light striper's verdict: the floor plane fitted by RANSAC on the profile, and each
//! stripe cut into `flat`, `obstacle`, `hole` and `gap` segments, after the lecture's "a vision
//! algorithm can quickly detect if the projected line is continuous or not": a flat surface
//! keeps the stripe straight and continuous, an obstacle lifts it, a negative obstacle (a hole)
//! drops it or breaks it.
//!
//! The input is one triangulated point per stripe and image column, in the sensor's body frame
//! (x forward, y left, z up; metres), NaN where the column saw no stripe, with each stripe's
//! sheet normal and the world's up direction in the body frame. [`judge`] applies these rules.
//!
//! # 1. The floor ([`Floor`])
//! - **Two or more stripes with points:** one RANSAC plane ([`crate::fit::ransac_planes`],
//!   inlier distance `floor_inlier_m`, at least [`FLOOR_MIN_INLIERS`] inliers) over every
//!   stripe's finite points: the dominant plane of the profile, whatever its tilt. It is kept when
//!   its inliers lie on at least two stripes; a plane whose inliers all lie on one stripe is one
//!   of the many planes through that stripe's line, and the floor is then fitted as for one
//!   stripe, on the stripe with the most points.
//! - **One stripe with points:** its points all lie in its sheet, so a plane is not determined.
//!   The floor's line is fitted in the sheet ([`crate::fit::ransac_lines`] in the sheet's 2-D
//!   coordinates, basis e1 = body y, e2 = sheet normal × e1), and the floor is the plane through
//!   that line whose normal is closest to `up` (`up` less its component along the line,
//!   normalised). A slope along the line is seen; a tilt about the line's direction is not
//!   (one stripe cannot see it), and the floor is taken as level about the line. A line
//!   parallel to `up` (a wall) gives no floor.
//! - The normal points to the camera's side: the body origin (the camera) has a positive
//!   height, so `offset_m < 0` when the camera is above the floor; a camera on the plane takes
//!   the normal along `up`. Fewer than [`FLOOR_MIN_INLIERS`] inliers: no floor.
//! - The RANSAC draws come from `seed`: the same profile gives the same floor on every machine.
//!   `inliers` and `rms_m` describe the inliers' heights above the fitted floor.
//!
//! # 2. Column classes ([`Class`])
//! Per stripe and column: no point (NaN) → `gap`; no floor → every point is `unknown`; else with
//! h the point's signed height above the floor (+ towards the camera): h > `min_height_m` →
//! `obstacle`, h < −`min_depth_m` → `hole`, else `flat`.
//!
//! # 3. Segments ([`Segment`])
//! Along each stripe, runs of columns with equal class are cut. Then the shortest run shorter
//! than `min_run` columns is absorbed into a neighbour, repeatedly, until none is left or the
//! stripe is one run: into the run on both sides when the two have the same class (the three
//! become one), else into the longer neighbour (the left one on a tie); of equally short runs,
//! the leftmost goes first. A `gap` run at the image's left or right edge is never absorbed:
//! there the stripe leaves the surface, and it stays a `gap` segment however short. Each run
//! left is a segment; its points keep their own heights ([`Verdict::heights`]), and
//! [`Verdict::segment_of`] names the segment of every column.
//!
//! # 4. Segment fields
//! `points` counts the finite points of the segment; `y_min_m` / `y_max_m` are the least and
//! greatest body y of those points, widened to the edge with a neighbouring segment that has
//! points too: the camera and the projector look down, so a higher surface is seen up to its
//! edge and hides what lies lower behind it; the edge is the higher segment's outermost point,
//! and the lower segment reaches to it (floor hidden behind a box is floor, the part of a pit
//! its edge hides is pit); for a `gap` they are the y of the nearest finite
//! points outside it on each side (NaN on a side that has none: the gap reaches the image's edge
//! there). `height_m` is the median height of its points (NaN for `gap`, `unknown` or without a
//! floor); `peak_m` is the greatest height of an `obstacle` (its top, for clearance), the least
//! of a `hole` (its bottom), the median of a `flat` segment and NaN otherwise. Segments are
//! ordered by stripe, then column.
//!
//! # Parameters ([`VerdictParams`], the sensor's keys)
//! | key              | unit | default | valid range   | meaning                                     |
//! |------------------|------|---------|---------------|---------------------------------------------|
//! | `min_height_m`   | m    | 0.03    | > 0, finite   | higher above the floor: an obstacle         |
//! | `min_depth_m`    | m    | 0.03    | > 0, finite   | deeper below the floor: a hole              |
//! | `min_run_px`     | px   | 3       | ≥ 1           | shorter runs of columns are absorbed (1: none) |
//! | `floor_inlier_m` | m    | 0.01    | > 0, finite   | RANSAC's inlier distance for the floor      |
//!
//! # Files
//! `segments.csv` ([`segments_table`]): `stripe, segment, class, first_column, last_column,
//! points, y_min_m, y_max_m, width_m, height_m, peak_m`, one row per segment; `segment` is the
//! segment's index in the frame (the row's index, as in [`Verdict::segment_of`]) and
//! `width_m = y_max_m − y_min_m`. `floor.csv` ([`floor_table`]): `nx, ny, nz, offset_m, inliers,
//! rms_m, stripes`, one row, empty fields when no floor was fitted. NaN is an empty field.

use glam::{DVec2, DVec3};

use crate::error::{Error, Result};
use crate::fit::{ransac_lines, ransac_planes, RansacParams};
use crate::product::table::{Column, Table};

/// Where parameter errors point: the parameters come from the sensor's keys or from code.
const PARAMS_PATH: &str = "<command line>";

/// Fewest inliers a floor is fitted on (RANSAC's `min_inliers`).
pub const FLOOR_MIN_INLIERS: usize = 10;

/// A floor offset this small puts the camera on the plane, metres: the normal then follows `up`.
const ON_PLANE_M: f64 = 1e-9;

/// A line direction this close to `up` (the length of `up` less its component along the line)
/// leaves no floor normal.
const PARALLEL_TO_UP: f64 = 1e-6;

/// Verdict parameters (the sensor's keys `min_height_m`, `min_depth_m`, `min_run_px`,
/// `floor_inlier_m`; see the module's table).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VerdictParams {
    /// A point higher than this above the floor is an obstacle, metres (default 0.03; > 0).
    pub min_height_m: f64,
    /// A point deeper than this below the floor is in a hole, metres (default 0.03; > 0).
    pub min_depth_m: f64,
    /// Runs of fewer columns are absorbed into a neighbour (key `min_run_px`; default 3;
    /// at least 1, which absorbs nothing).
    pub min_run: usize,
    /// A point within this distance of a candidate floor is its inlier, metres (default 0.01;
    /// > 0).
    pub floor_inlier_m: f64,
}

impl VerdictParams {
    /// The defaults of the module's table.
    pub const DEFAULT: Self = Self { min_height_m: 0.03, min_depth_m: 0.03, min_run: 3, floor_inlier_m: 0.01 };

    /// Checks every field against its valid range; the error names the key.
    pub fn check(&self) -> Result<()> {
        let positive = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::config(PARAMS_PATH, key, format!("{v} is out of range: allowed a finite length above 0 m")))
            }
        };
        positive("min_height_m", self.min_height_m)?;
        positive("min_depth_m", self.min_depth_m)?;
        positive("floor_inlier_m", self.floor_inlier_m)?;
        if self.min_run < 1 {
            return Err(Error::config(PARAMS_PATH, "min_run_px", "0 is out of range: allowed 1 or more columns"));
        }
        Ok(())
    }
}

impl Default for VerdictParams {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// What a column (and a segment) of a stripe shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Class {
    /// On the floor, within `min_height_m` above and `min_depth_m` below it.
    Flat,
    /// Above the floor by more than `min_height_m`.
    Obstacle,
    /// Below the floor by more than `min_depth_m` (a negative obstacle).
    Hole,
    /// No stripe seen: off the surface, occluded, too dark, or beyond the image.
    Gap,
    /// A point, but no floor to measure it against.
    Unknown,
}

impl Class {
    /// The class's name in files: "flat", "obstacle", "hole", "gap", "unknown".
    pub fn name(self) -> &'static str {
        match self {
            Class::Flat => "flat",
            Class::Obstacle => "obstacle",
            Class::Hole => "hole",
            Class::Gap => "gap",
            Class::Unknown => "unknown",
        }
    }

    /// The class's code in images and messages: 0 flat, 1 obstacle, 2 hole, 3 gap, 4 unknown.
    pub fn code(self) -> u16 {
        match self {
            Class::Flat => 0,
            Class::Obstacle => 1,
            Class::Hole => 2,
            Class::Gap => 3,
            Class::Unknown => 4,
        }
    }
}

/// The fitted floor `n·p = offset_m` in the body frame, `n` unit and pointing to the camera's
/// side (the body origin has `n·0 − offset_m > 0`, i.e. `offset_m < 0` when the camera is above
/// the floor).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Floor {
    /// Unit normal n, towards the camera's side.
    pub normal: DVec3,
    /// Offset of the plane along n, metres (minus the camera's height above the floor).
    pub offset_m: f64,
    /// Points within `floor_inlier_m` of the floor that it was fitted on.
    pub inliers: usize,
    /// Root-mean-square height of those points above the fitted floor, metres.
    pub rms_m: f64,
    /// How many stripes had points the floor was fitted on (1: the floor came from one
    /// stripe's line and `up`).
    pub stripes: usize,
}

impl Floor {
    /// Signed height of body-frame point `p` above the floor, metres, + towards the camera.
    pub fn height(&self, p: DVec3) -> f64 {
        self.normal.dot(p) - self.offset_m
    }
}

/// A run of columns of one stripe with one class (see the module's rules 3 and 4).
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// The stripe's index.
    pub stripe: u32,
    /// What the segment shows.
    pub class: Class,
    /// First image column of the run.
    pub first_column: u32,
    /// Last image column of the run (inclusive).
    pub last_column: u32,
    /// Finite points in the run.
    pub points: usize,
    /// Least body y of its points, metres (a gap: the y of the nearest point outside it on
    /// that side; NaN where there is none).
    pub y_min_m: f64,
    /// Greatest body y of its points, metres (a gap: as `y_min_m`, on the other side).
    pub y_max_m: f64,
    /// Median height of its points above the floor, metres (NaN for a gap, unknown or without
    /// a floor).
    pub height_m: f64,
    /// Greatest height of an obstacle, least of a hole, median of a flat segment, metres; NaN
    /// otherwise.
    pub peak_m: f64,
}

impl Segment {
    /// Lateral extent `y_max_m − y_min_m`, metres (NaN when a side is unknown).
    pub fn width_m(&self) -> f64 {
        self.y_max_m - self.y_min_m
    }
}

/// The verdict on one frame's stripes.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    /// The fitted floor; `None` when too few points fit one.
    pub floor: Option<Floor>,
    /// Every stripe's segments, by stripe, then column.
    pub segments: Vec<Segment>,
    /// Per stripe, per column: signed height above the floor, metres (NaN: no point or no
    /// floor).
    pub heights: Vec<Vec<f64>>,
    /// Per stripe, per column: index into `segments`.
    pub segment_of: Vec<Vec<u32>>,
}

/// The verdict on `points[k][c]` (stripe k, column c, body frame, NaN where no stripe was seen)
/// from sheets with body-frame unit normals `sheet_normals[k]`, `up` the world's up direction in
/// the body frame (see the module's rules). The RANSAC draws come from `seed`. Errors for
/// parameters out of range, a normal count that differs from the stripe count, or an `up` of
/// no direction.
pub fn judge(
    points: &[Vec<DVec3>],
    sheet_normals: &[DVec3],
    up: DVec3,
    params: &VerdictParams,
    seed: u32,
) -> Result<Verdict> {
    params.check()?;
    if sheet_normals.len() != points.len() {
        let message =
            format!("{} sheet normals for {} stripes: give one per stripe", sheet_normals.len(), points.len());
        return Err(Error::config(PARAMS_PATH, "sheet_normals", message));
    }
    let up = up
        .try_normalize()
        .ok_or_else(|| Error::config(PARAMS_PATH, "up", format!("{up} has no direction: give a unit vector")))?;
    let floor = fit_floor(points, sheet_normals, up, params, seed)?;
    let mut v = Verdict { floor, segments: Vec::new(), heights: Vec::new(), segment_of: Vec::new() };
    for (k, row) in points.iter().enumerate() {
        let heights: Vec<f64> = row
            .iter()
            .map(|&p| match floor {
                Some(f) if p.is_finite() => f.height(p),
                _ => f64::NAN,
            })
            .collect();
        let classes: Vec<Class> =
            row.iter().zip(&heights).map(|(p, &h)| classify(p.is_finite(), h, floor.is_some(), params)).collect();
        let mut of = vec![0u32; row.len()];
        let first = v.segments.len();
        let runs = absorb(runs(&classes), params.min_run);
        for run in &runs {
            of[run.first..=run.last].fill(v.segments.len() as u32);
            v.segments.push(segment(k as u32, run, row, &heights));
        }
        meet(&mut v.segments[first..], &runs, row);
        v.heights.push(heights);
        v.segment_of.push(of);
    }
    Ok(v)
}

/// Rule 2: the class of a column with a point (`seen`) at height `h`.
fn classify(seen: bool, h: f64, has_floor: bool, params: &VerdictParams) -> Class {
    match (seen, has_floor) {
        (false, _) => Class::Gap,
        (true, false) => Class::Unknown,
        _ if h > params.min_height_m => Class::Obstacle,
        _ if h < -params.min_depth_m => Class::Hole,
        _ => Class::Flat,
    }
}

// ---------------------------------------------------------------------------------------------
// The floor
// ---------------------------------------------------------------------------------------------

/// Rule 1: the floor from the dominant plane of all stripes, or from one stripe's line and `up`.
fn fit_floor(
    points: &[Vec<DVec3>],
    sheet_normals: &[DVec3],
    up: DVec3,
    params: &VerdictParams,
    seed: u32,
) -> Result<Option<Floor>> {
    let counts: Vec<usize> = points.iter().map(|row| row.iter().filter(|p| p.is_finite()).count()).collect();
    if counts.iter().filter(|&&n| n > 0).count() >= 2 {
        if let Some(floor) = plane_floor(points, up, params, seed)? {
            return Ok(Some(floor));
        }
    }
    // The stripe with the most points, the first of equals.
    let best = (0..points.len()).filter(|&k| counts[k] > 0).max_by(|&a, &b| counts[a].cmp(&counts[b]).then(b.cmp(&a)));
    match best {
        Some(k) => line_floor(&points[k], sheet_normals[k], up, params, seed),
        None => Ok(None),
    }
}

/// The dominant plane over every stripe's finite points, when its inliers lie on two stripes
/// or more.
fn plane_floor(points: &[Vec<DVec3>], up: DVec3, params: &VerdictParams, seed: u32) -> Result<Option<Floor>> {
    let (mut all, mut stripe_of) = (Vec::new(), Vec::new());
    for (k, row) in points.iter().enumerate() {
        for &p in row.iter().filter(|p| p.is_finite()) {
            all.push(p);
            stripe_of.push(k);
        }
    }
    let ransac = RansacParams {
        inlier_m: params.floor_inlier_m,
        max_models: 1,
        min_inliers: FLOOR_MIN_INLIERS,
        ..RansacParams::PLANES
    };
    let Some(plane) = ransac_planes(&all, &ransac, seed)?.into_iter().next() else {
        return Ok(None);
    };
    let mut on_stripe = vec![false; points.len()];
    for &i in &plane.inliers {
        on_stripe[stripe_of[i]] = true;
    }
    let stripes = on_stripe.iter().filter(|&&b| b).count();
    if stripes < 2 {
        return Ok(None);
    }
    // fit's normal points from the origin to the plane; the floor's points back to the camera.
    let (normal, offset_m) = orient(-plane.fit.normal, -plane.fit.d_m, up);
    Ok(Some(floor_over(normal, offset_m, plane.inliers.iter().map(|&i| all[i]), stripes)))
}

/// The floor through one stripe's dominant line (in its sheet) whose normal is closest to `up`.
fn line_floor(
    row: &[DVec3],
    sheet_normal: DVec3,
    up: DVec3,
    params: &VerdictParams,
    seed: u32,
) -> Result<Option<Floor>> {
    let e1 = DVec3::Y;
    let Some((n, e2)) = sheet_normal.try_normalize().and_then(|n| Some((n, n.cross(e1).try_normalize()?))) else {
        return Ok(None); // a sheet across body y: no sheet of this sensor
    };
    let finite: Vec<DVec3> = row.iter().copied().filter(|p| p.is_finite()).collect();
    let flat: Vec<DVec2> = finite.iter().map(|p| DVec2::new(p.dot(e1), p.dot(e2))).collect();
    let ransac = RansacParams {
        inlier_m: params.floor_inlier_m,
        max_models: 1,
        min_inliers: FLOOR_MIN_INLIERS,
        ..RansacParams::LINES
    };
    let Some(line) = ransac_lines(&flat, &ransac, seed)?.into_iter().next() else {
        return Ok(None);
    };
    // The sheet's offset along its normal: the points' mean (they all lie in the sheet).
    let sheet_offset = finite.iter().map(|p| p.dot(n)).sum::<f64>() / finite.len() as f64;
    let (dir, foot) = (line.fit.direction(), line.fit.normal() * line.fit.r_m);
    let along = dir.x * e1 + dir.y * e2;
    let on_line = foot.x * e1 + foot.y * e2 + sheet_offset * n;
    let normal = up - up.dot(along) * along;
    if normal.length() < PARALLEL_TO_UP {
        return Ok(None);
    }
    let normal = normal.normalize();
    let (normal, offset_m) = orient(normal, normal.dot(on_line), up);
    Ok(Some(floor_over(normal, offset_m, line.inliers.iter().map(|&i| finite[i]), 1)))
}

/// Turns the plane `normal·p = offset` towards the camera (`offset < 0`), or along `up` when
/// the camera lies on it.
fn orient(normal: DVec3, offset: f64, up: DVec3) -> (DVec3, f64) {
    let flip = if offset.abs() <= ON_PLANE_M { normal.dot(up) < 0.0 } else { offset > 0.0 };
    if flip {
        (-normal, -offset)
    } else {
        (normal, offset)
    }
}

/// The floor `normal·p = offset_m` with the count and RMS height of `inliers`.
fn floor_over(normal: DVec3, offset_m: f64, inliers: impl Iterator<Item = DVec3>, stripes: usize) -> Floor {
    let mut floor = Floor { normal, offset_m, inliers: 0, rms_m: 0.0, stripes };
    let mut sum_sq = 0.0;
    for p in inliers {
        floor.inliers += 1;
        sum_sq += floor.height(p).powi(2);
    }
    floor.rms_m = (sum_sq / floor.inliers.max(1) as f64).sqrt();
    floor
}

// ---------------------------------------------------------------------------------------------
// Runs and segments
// ---------------------------------------------------------------------------------------------

/// Columns `first..=last` of one class.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Run {
    class: Class,
    first: usize,
    last: usize,
}

impl Run {
    fn len(&self) -> usize {
        self.last + 1 - self.first
    }
}

/// Maximal runs of equal class, left to right.
fn runs(classes: &[Class]) -> Vec<Run> {
    let mut out: Vec<Run> = Vec::new();
    for (c, &class) in classes.iter().enumerate() {
        match out.last_mut() {
            Some(run) if run.class == class => run.last = c,
            _ => out.push(Run { class, first: c, last: c }),
        }
    }
    out
}

/// Rule 3: absorbs the shortest run under `min_run` columns into a neighbour until none is
/// left or one run remains; gap runs at either end stay.
fn absorb(mut runs: Vec<Run>, min_run: usize) -> Vec<Run> {
    while runs.len() > 1 {
        let end = runs.len() - 1;
        let edge_gap = |i: usize, r: &Run| r.class == Class::Gap && (i == 0 || i == end);
        let shortest = runs
            .iter()
            .enumerate()
            .filter(|&(i, r)| r.len() < min_run && !edge_gap(i, r))
            .min_by_key(|(_, r)| r.len())
            .map(|(i, _)| i);
        let Some(i) = shortest else { break };
        let (first, last) = (runs[i].first, runs[i].last);
        let into_left = match (i.checked_sub(1), (i < end).then_some(i + 1)) {
            (Some(l), Some(r)) if runs[l].class == runs[r].class => {
                runs[l].last = runs[r].last;
                runs.drain(i..=r);
                continue;
            }
            (Some(l), Some(r)) => runs[l].len() >= runs[r].len(),
            (left, _) => left.is_some(),
        };
        runs.remove(i);
        if into_left {
            runs[i - 1].last = last;
        } else {
            runs[i].first = first;
        }
    }
    runs
}

/// Rule 4: the segment of `run` on stripe `stripe`.
fn segment(stripe: u32, run: &Run, row: &[DVec3], heights: &[f64]) -> Segment {
    let cols = run.first..=run.last;
    let ys: Vec<f64> = row[cols.clone()].iter().filter(|p| p.is_finite()).map(|p| p.y).collect();
    let mut hs: Vec<f64> = heights[cols].iter().copied().filter(|h| h.is_finite()).collect();
    hs.sort_by(f64::total_cmp);
    let median = median(&hs);
    let (y_min_m, y_max_m) = if run.class == Class::Gap {
        gap_sides(run, row)
    } else {
        (ys.iter().copied().fold(f64::NAN, f64::min), ys.iter().copied().fold(f64::NAN, f64::max))
    };
    let (height_m, peak_m) = match run.class {
        Class::Flat => (median, median),
        Class::Obstacle => (median, hs.last().copied().unwrap_or(f64::NAN)),
        Class::Hole => (median, hs.first().copied().unwrap_or(f64::NAN)),
        Class::Gap | Class::Unknown => (f64::NAN, f64::NAN),
    };
    Segment {
        stripe,
        class: run.class,
        first_column: run.first as u32,
        last_column: run.last as u32,
        points: ys.len(),
        y_min_m,
        y_max_m,
        height_m,
        peak_m,
    }
}

/// Rule 4's edges between neighbouring segments that both have points: the camera and the
/// projector look down on the surfaces, so a higher surface is seen up to its edge and hides
/// what lies lower behind it; the edge is the higher segment's outermost point, and the lower
/// segment reaches to it (the floor hidden behind a box is floor, the part of a pit its edge
/// hides is pit).
fn meet(segments: &mut [Segment], runs: &[Run], row: &[DVec3]) {
    let last_point = |r: &Run| (r.first..=r.last).rev().find(|&c| row[c].is_finite());
    let first_point = |r: &Run| (r.first..=r.last).find(|&c| row[c].is_finite());
    for i in 1..runs.len() {
        let gap = |s: &Segment| s.class == Class::Gap;
        if gap(&segments[i - 1]) || gap(&segments[i]) {
            continue;
        }
        let (Some(a), Some(b)) = (last_point(&runs[i - 1]), first_point(&runs[i])) else { continue };
        let edge = if segments[i - 1].height_m >= segments[i].height_m { row[a].y } else { row[b].y };
        for s in &mut segments[i - 1..=i] {
            s.y_min_m = s.y_min_m.min(edge);
            s.y_max_m = s.y_max_m.max(edge);
        }
    }
}

/// (y_min, y_max) of a gap: the y of the nearest finite points left and right of it. With one
/// side missing, the stripe's own direction (y falling or rising with the column) says which
/// of the two the other side gives.
fn gap_sides(run: &Run, row: &[DVec3]) -> (f64, f64) {
    let y = |c: Option<usize>| c.map_or(f64::NAN, |c: usize| row[c].y);
    let left = y((0..run.first).rev().find(|&c| row[c].is_finite()));
    let right = y((run.last + 1..row.len()).find(|&c| row[c].is_finite()));
    if left.is_finite() && right.is_finite() {
        return (left.min(right), left.max(right));
    }
    let first = row.iter().find(|p| p.is_finite()).map(|p| p.y);
    let last = row.iter().rev().find(|p| p.is_finite()).map(|p| p.y);
    let falling = match (first, last) {
        (Some(a), Some(b)) => a >= b,
        _ => true, // the camera's usual way: the image's right is body −y
    };
    if falling {
        (right, left)
    } else {
        (left, right)
    }
}

/// Median of sorted finite values; NaN when there are none.
fn median(sorted: &[f64]) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => sorted[n / 2],
        n => 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]),
    }
}

// ---------------------------------------------------------------------------------------------
// Files
// ---------------------------------------------------------------------------------------------

/// `segments.csv`: one row per segment (see the module's doc).
pub fn segments_table(v: &Verdict) -> Table {
    let s = &v.segments;
    let real = |name, f: fn(&Segment) -> f64| Column::fixed(name, 4, s.iter().map(f));
    Table::csv(vec![
        Column::int("stripe", s.iter().map(|s| s.stripe as i64)),
        Column::int("segment", 0..s.len() as i64),
        Column::text("class", s.iter().map(|s| s.class.name().to_string()).collect()),
        Column::int("first_column", s.iter().map(|s| s.first_column as i64)),
        Column::int("last_column", s.iter().map(|s| s.last_column as i64)),
        Column::int("points", s.iter().map(|s| s.points as i64)),
        real("y_min_m", |s| s.y_min_m),
        real("y_max_m", |s| s.y_max_m),
        real("width_m", Segment::width_m),
        real("height_m", |s| s.height_m),
        real("peak_m", |s| s.peak_m),
    ])
}

/// `floor.csv`: the floor's normal, offset and fit quality in one row, empty fields when no
/// floor was fitted.
pub fn floor_table(v: &Verdict) -> Table {
    let f = v.floor;
    let field = |value: fn(&Floor) -> f64| [f.as_ref().map_or(f64::NAN, value)];
    Table::csv(vec![
        Column::fixed("nx", 6, field(|f| f.normal.x)),
        Column::fixed("ny", 6, field(|f| f.normal.y)),
        Column::fixed("nz", 6, field(|f| f.normal.z)),
        Column::fixed("offset_m", 4, field(|f| f.offset_m)),
        Column::fixed("inliers", 0, field(|f| f.inliers as f64)),
        Column::fixed("rms_m", 5, field(|f| f.rms_m)),
        Column::fixed("stripes", 0, field(|f| f.stripes as f64)),
    ])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cpu::rng::{rng_key, rng_normal};
    use glam::DQuat;

    /// The projector's height above the camera, m.
    const BASELINE_M: f64 = 0.1;
    /// Columns of the synthetic stripes.
    const COLUMNS: usize = 120;
    /// Noise of every synthetic point along the floor's normal, m.
    const NOISE_M: f64 = 0.001;

    /// Body y seen by column `c`: 0.595 − 0.01 c (1 cm spacing, the image's right is −y).
    fn y_of(c: usize) -> f64 {
        0.595 - 0.01 * c as f64
    }

    /// The sheet pitched `pitch_deg` below body x: normal (sin a, 0, cos a).
    fn sheet_normal(pitch_deg: f64) -> DVec3 {
        let a = pitch_deg.to_radians();
        DVec3::new(a.sin(), 0.0, a.cos())
    }

    /// Where the sheet pitched `pitch_deg` (through the projector (0, 0, B), holding body y)
    /// meets the plane n·p = `offset` at lateral `y`: p = (0, y, B) + t (cos a, 0, −sin a) with
    /// t = (offset − n·(0, y, B)) / n·(cos a, 0, −sin a); 1 mm noise along n (stream `stripe`).
    fn hit(pitch_deg: f64, y: f64, n: DVec3, offset: f64, stripe: u32, c: usize) -> DVec3 {
        let a = pitch_deg.to_radians();
        let (o, d) = (DVec3::new(0.0, y, BASELINE_M), DVec3::new(a.cos(), 0.0, -a.sin()));
        let noise = NOISE_M * rng_normal(rng_key(5, 0, stripe, 0), c as u32) as f64;
        o + (offset - n.dot(o)) / n.dot(d) * d + noise * n
    }

    /// One stripe over the test scene, `n` the floor's normal (= up): the floor n·p = −0.8
    /// (0.8 m below the camera), a 10 cm box at y ∈ [0.1, 0.3] (top n·p = −0.7: columns 30..=49,
    /// y 0.295 to 0.105) and a 20 cm pit at y ∈ [−0.4, −0.2] (bottom n·p = −1.0: columns
    /// 80..=99, y −0.205 to −0.395). The camera, 0.8 m up, does not see the pit's bottom next to
    /// its near edge: the sight line over the edge at y = −0.2 reaches the bottom 0.2 m deeper
    /// at −0.2 · 1.0 / 0.8 = −0.25, so columns 80..=84 (y −0.205 to −0.245) are NaN.
    fn box_and_pit(pitch_deg: f64, n: DVec3, stripe: u32) -> Vec<DVec3> {
        (0..COLUMNS)
            .map(|c| match c {
                30..=49 => hit(pitch_deg, y_of(c), n, -0.7, stripe, c),
                80..=84 => DVec3::NAN,
                85..=99 => hit(pitch_deg, y_of(c), n, -1.0, stripe, c),
                _ => hit(pitch_deg, y_of(c), n, -0.8, stripe, c),
            })
            .collect()
    }

    /// The cuts of [`box_and_pit`] as (class, first column, last column).
    const BOX_AND_PIT: [(Class, u32, u32); 6] = [
        (Class::Flat, 0, 29),
        (Class::Obstacle, 30, 49),
        (Class::Flat, 50, 79),
        (Class::Gap, 80, 84),
        (Class::Hole, 85, 99),
        (Class::Flat, 100, 119),
    ];

    /// A stripe's segments as (class, first column, last column).
    fn runs_of(v: &Verdict, stripe: u32) -> Vec<(Class, u32, u32)> {
        v.segments.iter().filter(|s| s.stripe == stripe).map(|s| (s.class, s.first_column, s.last_column)).collect()
    }

    /// The checks on a box-and-pit stripe: floor normal within 0.5° of `normal` and offset −0.8 ± 2 mm;
    /// segments flat 0..=29, obstacle 30..=49, flat 50..=79, gap 80..=84, hole 85..=99, flat
    /// 100..=119; the obstacle 0.10 ± 0.005 high over y 0.1..0.3 ± 1 column (1 cm), the hole
    /// −0.20 ± 0.005 deep, the gap from y −0.195 (column 79) to −0.255 (column 85), so gap and
    /// hole together span y −0.195..−0.395, the pit ± 1 column; flat segments within 5 mm.
    fn check_box_and_pit(v: &Verdict, normal: DVec3, stripe: u32) {
        let floor = v.floor.expect("a floor");
        let tilt = floor.normal.angle_between(normal).to_degrees();
        assert!(tilt <= 0.5 && (floor.offset_m + 0.8).abs() <= 0.002, "{floor:?}: {tilt}°");
        assert_eq!(runs_of(v, stripe), BOX_AND_PIT, "stripe {stripe}");
        let s: Vec<&Segment> = v.segments.iter().filter(|s| s.stripe == stripe).collect();
        let (obstacle, gap, hole) = (s[1], s[3], s[4]);
        assert!((obstacle.height_m - 0.1).abs() <= 0.005 && obstacle.peak_m >= obstacle.height_m, "{obstacle:?}");
        assert!((obstacle.y_min_m - 0.1).abs() <= 0.01 && (obstacle.y_max_m - 0.3).abs() <= 0.01, "{obstacle:?}");
        assert_eq!(obstacle.points, 20);
        assert!((hole.height_m + 0.2).abs() <= 0.005 && hole.peak_m <= hole.height_m, "{hole:?}");
        assert!((gap.y_max_m - y_of(79)).abs() < 1e-3 && (gap.y_min_m - y_of(85)).abs() < 1e-3, "{gap:?}");
        assert!(gap.points == 0 && gap.height_m.is_nan() && gap.peak_m.is_nan(), "{gap:?}");
        assert!((gap.y_max_m + 0.2).abs() <= 0.01 && (hole.y_min_m + 0.4).abs() <= 0.01, "{gap:?} {hole:?}");
        for flat in [s[0], s[2], s[5]] {
            assert!(flat.height_m.abs() <= 0.005 && flat.peak_m == flat.height_m, "{flat:?}");
        }
        let row = &v.segment_of[stripe as usize];
        let first = v.segments.iter().position(|s| s.stripe == stripe).expect("segments") as u32;
        assert!(row[29] == first && row[30] == first + 1 && row[84] == first + 3 && row[119] == first + 5);
    }

    /// Three stripes (pitches 20°, 30°, 40°) over the box and the pit, level body (up = +z): the
    /// RANSAC plane over all stripes is the floor, fitted on the 80 floor columns of each of the
    /// 3 stripes (240 inliers, rms about the 1 mm noise), and each stripe is cut as
    /// [`check_box_and_pit`] says. The files: stripe 0's obstacle row and gap row by hand (the
    /// obstacle's points reach y 0.105 and 0.295 at columns 49 and 30, and as the higher surface
    /// it ends there; the gap's neighbours −0.255, −0.195, width 0.06).
    #[test]
    fn three_stripes_find_the_box_and_the_pit() {
        let pitches = [20.0, 30.0, 40.0];
        let points: Vec<Vec<DVec3>> = (0..3).map(|k| box_and_pit(pitches[k], DVec3::Z, k as u32)).collect();
        let normals: Vec<DVec3> = pitches.iter().map(|&p| sheet_normal(p)).collect();
        let v = judge(&points, &normals, DVec3::Z, &VerdictParams::default(), 1).expect("valid");
        for k in 0..3 {
            check_box_and_pit(&v, DVec3::Z, k);
        }
        let floor = v.floor.expect("a floor");
        assert!(floor.stripes == 3 && floor.inliers == 240 && floor.rms_m < 0.002, "{floor:?}");
        assert_eq!(v.segments.len(), 18);

        let text = segments_table(&v).text();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines[0],
            "stripe,segment,class,first_column,last_column,points,y_min_m,y_max_m,width_m,height_m,peak_m"
        );
        assert!(lines[2].starts_with("0,1,obstacle,30,49,20,0.1050,0.2950,0.1900,"), "{}", lines[2]);
        let height: f64 = lines[2].split(',').nth(9).and_then(|h| h.parse().ok()).expect("a height");
        assert!((height - v.segments[1].height_m).abs() < 1e-4, "{}", lines[2]);
        assert_eq!(lines[4], "0,3,gap,80,84,0,-0.2550,-0.1950,0.0600,,");
        assert!(lines[18].starts_with("2,17,flat,100,119,20,"), "{}", lines[18]);
        let floor_text = floor_table(&v).text();
        let fields: Vec<&str> = floor_text.lines().nth(1).expect("a row").split(',').collect();
        assert_eq!(floor_text.lines().next(), Some("nx,ny,nz,offset_m,inliers,rms_m,stripes"));
        assert_eq!((fields[4], fields[6]), ("240", "3"));
        assert!((fields[3].parse::<f64>().expect("a number") + 0.8).abs() <= 0.002, "{floor_text}");
    }

    /// One stripe (pitch 30°, the middle of three; the other two see nothing) with the body
    /// pitched 10° and rolled 5° (up = R_x(5°) R_y(10°) z ≈ (0.174, −0.086, 0.981) in the body
    /// frame): a plane is undetermined, so the floor comes from the stripe's line in its sheet
    /// and `up`. The roll shows in the line's direction in the sheet, which the normal must
    /// follow to be within 0.5° of up; the cuts are those of [`check_box_and_pit`], and the
    /// blind stripes are one gap each.
    ///
    /// Then a floor sloping 8° sideways under a level body, n = (0, −sin 8°, cos 8°) =
    /// (0, −0.13917, 0.99027): the stripe's floor line runs along D ∝ sheet normal × n =
    /// (cos 30° sin 8°, −sin 30° cos 8°, −sin 30° sin 8°) → D = (0.23435, −0.96269, −0.13530);
    /// up less its part along D (up·D = −0.13530) is (0.03171, −0.13025, 0.98169), normalised
    /// (0.0320, −0.1315, 0.9908): 7.8° from up and 1.9° from the true slope, which one stripe
    /// cannot tell apart. The cuts stay those of the box and the pit.
    #[test]
    fn one_stripe_floor_from_its_line_and_up() {
        let up = DQuat::from_rotation_x(5f64.to_radians()) * DQuat::from_rotation_y(10f64.to_radians()) * DVec3::Z;
        let points = vec![vec![DVec3::NAN; COLUMNS], box_and_pit(30.0, up, 1), vec![DVec3::NAN; COLUMNS]];
        let normals = [sheet_normal(20.0), sheet_normal(30.0), sheet_normal(40.0)];
        let v = judge(&points, &normals, up, &VerdictParams::default(), 2).expect("valid");
        let floor = v.floor.expect("a floor");
        assert!(floor.stripes == 1 && floor.inliers == 80, "{floor:?}");
        check_box_and_pit(&v, up, 1);
        assert_eq!(runs_of(&v, 0), [(Class::Gap, 0, 119)]);
        assert_eq!(runs_of(&v, 2), [(Class::Gap, 0, 119)]);
        // The fixture can fail a wrong line: a floor along the sheet's axis (body y) would be
        // up less its y component, about 4.9° off up.
        assert!((up - up.y * DVec3::Y).angle_between(up).to_degrees() > 4.0);

        // A floor sloping 8° sideways (n = R_x(8°) z, level body, up = z). One stripe cannot
        // see the whole slope: the floor comes out as the plane through the stripe's line
        // closest to up (see the test's doc), between the slope and level.
        let slope = DQuat::from_rotation_x(8f64.to_radians()) * DVec3::Z;
        let points = vec![box_and_pit(30.0, slope, 0)];
        let v = judge(&points, &normals[1..2], DVec3::Z, &VerdictParams::default(), 2).expect("valid");
        let floor = v.floor.expect("a floor");
        let want = DVec3::new(0.0320, -0.1315, 0.9908).normalize();
        assert!(floor.normal.angle_between(want).to_degrees() <= 0.5 && floor.stripes == 1, "{floor:?}");
        assert_eq!(runs_of(&v, 0), BOX_AND_PIT);
    }

    /// A floor of two stripes (pitches 25°, 35°; level) where stripe 0 has one column (40)
    /// 5 cm up, two dropped columns (70, 71) and no stripe in its last column (119). With
    /// `min_run` 3 the one-column obstacle and the two-column gap are absorbed into the flat run
    /// around them (its point keeps its 5 cm height), while the edge gap stays: flat 0..=118,
    /// gap 119. With `min_run` 1 all runs stand.
    #[test]
    fn short_runs_are_absorbed_but_edge_gaps_stay() {
        let mut points: Vec<Vec<DVec3>> = [25.0, 35.0]
            .iter()
            .enumerate()
            .map(|(k, &p)| (0..COLUMNS).map(|c| hit(p, y_of(c), DVec3::Z, -0.8, k as u32, c)).collect())
            .collect();
        points[0][40] = hit(25.0, y_of(40), DVec3::Z, -0.75, 0, 40);
        for c in [70, 71, 119] {
            points[0][c] = DVec3::NAN;
        }
        let normals = [sheet_normal(25.0), sheet_normal(35.0)];
        let v = judge(&points, &normals, DVec3::Z, &VerdictParams::default(), 3).expect("valid");
        assert_eq!(runs_of(&v, 0), [(Class::Flat, 0, 118), (Class::Gap, 119, 119)]);
        assert_eq!(runs_of(&v, 1), [(Class::Flat, 0, 119)]);
        assert!((v.heights[0][40] - 0.05).abs() <= 0.005 && v.heights[0][70].is_nan(), "{:?}", &v.heights[0][38..72]);
        assert_eq!((v.segment_of[0][40], v.segment_of[0][119], v.segment_of[1][0]), (0, 1, 2));
        assert_eq!(v.segments[0].points, 117);
        let edge = &v.segments[1];
        assert!(edge.y_min_m.is_nan() && (edge.y_max_m - y_of(118)).abs() < 1e-3, "{edge:?}");

        let every = VerdictParams { min_run: 1, ..VerdictParams::default() };
        let v = judge(&points, &normals, DVec3::Z, &every, 3).expect("valid");
        use Class::*;
        let want = [(Flat, 0, 39), (Obstacle, 40, 40), (Flat, 41, 69), (Gap, 70, 71), (Flat, 72, 118), (Gap, 119, 119)];
        assert_eq!(runs_of(&v, 0), want);
    }

    /// Nothing seen: no floor, each stripe one gap segment over its 50 columns with no points,
    /// no y and no heights, and `floor.csv` a row of empty fields. Six points on one stripe are
    /// under the 10 a floor needs: no floor, and they are one `unknown` segment between gaps.
    #[test]
    fn nothing_seen_gives_gaps_and_no_floor() {
        let points = vec![vec![DVec3::NAN; 50]; 3];
        let normals = [sheet_normal(20.0), sheet_normal(30.0), sheet_normal(40.0)];
        let v = judge(&points, &normals, DVec3::Z, &VerdictParams::default(), 4).expect("valid");
        assert_eq!(v.floor, None);
        assert_eq!(v.segments.len(), 3);
        for (k, s) in v.segments.iter().enumerate() {
            assert_eq!((s.stripe, s.class, s.first_column, s.last_column, s.points), (k as u32, Class::Gap, 0, 49, 0));
            assert!(s.y_min_m.is_nan() && s.y_max_m.is_nan() && s.height_m.is_nan() && s.peak_m.is_nan());
            assert!(v.heights[k].iter().all(|h| h.is_nan()) && v.segment_of[k] == vec![k as u32; 50]);
        }
        assert_eq!(floor_table(&v).text(), "nx,ny,nz,offset_m,inliers,rms_m,stripes\n,,,,,,\n");

        let few: Vec<Vec<DVec3>> = vec![(0..50)
            .map(|c| if (10..16).contains(&c) { hit(30.0, y_of(c), DVec3::Z, -0.8, 0, c) } else { DVec3::NAN })
            .collect()];
        let v = judge(&few, &normals[..1], DVec3::Z, &VerdictParams::default(), 4).expect("valid");
        assert_eq!(v.floor, None);
        assert_eq!(runs_of(&v, 0), [(Class::Gap, 0, 9), (Class::Unknown, 10, 15), (Class::Gap, 16, 49)]);
        assert!(v.heights[0].iter().all(|h| h.is_nan()) && v.segments[1].height_m.is_nan());
    }

    /// A floor tilted 10° from up (normal n = R(10° about (0.6, 0.8, 0)) z = (0.8 sin 10°,
    /// −0.6 sin 10°, cos 10°), n·p = −0.8) under three stripes (20°, 30°, 40°): the plane is
    /// fitted with its tilt (within 0.5° of n, offset ± 2 mm), and every stripe is flat. Taken
    /// level through the camera's 0.8 m, the stripes' floor points (x from 1.0 to 2.5 m) would
    /// lie up to sin 10° · 0.8 · 1.5 ≈ 0.2 m off it.
    #[test]
    fn a_tilted_floor_keeps_its_tilt() {
        let n = DQuat::from_axis_angle(DVec3::new(0.6, 0.8, 0.0), 10f64.to_radians()) * DVec3::Z;
        let pitches = [20.0, 30.0, 40.0];
        let points: Vec<Vec<DVec3>> = pitches
            .iter()
            .enumerate()
            .map(|(k, &p)| (0..COLUMNS).map(|c| hit(p, y_of(c), n, -0.8, k as u32, c)).collect())
            .collect();
        let normals: Vec<DVec3> = pitches.iter().map(|&p| sheet_normal(p)).collect();
        let v = judge(&points, &normals, DVec3::Z, &VerdictParams::default(), 5).expect("valid");
        let floor = v.floor.expect("a floor");
        assert!(floor.normal.angle_between(n).to_degrees() <= 0.5, "{floor:?}");
        assert!(floor.normal.angle_between(DVec3::Z).to_degrees() >= 9.5, "{floor:?}");
        assert!((floor.offset_m + 0.8).abs() <= 0.002 && floor.stripes == 3, "{floor:?}");
        for k in 0..3 {
            assert_eq!(runs_of(&v, k), [(Class::Flat, 0, 119)], "stripe {k}");
        }
    }

    /// Out-of-range parameters and mismatched inputs are Config errors naming the key.
    #[test]
    fn bad_parameters_name_the_key() {
        let key = |r: Result<Verdict>| match r {
            Err(Error::Config { key, .. }) => key,
            other => panic!("not a Config error: {other:?}"),
        };
        let d = VerdictParams::default();
        let run = |p: VerdictParams| judge(&[], &[], DVec3::Z, &p, 0);
        assert_eq!(key(run(VerdictParams { min_height_m: 0.0, ..d })), "min_height_m");
        assert_eq!(key(run(VerdictParams { min_depth_m: f64::NAN, ..d })), "min_depth_m");
        assert_eq!(key(run(VerdictParams { min_run: 0, ..d })), "min_run_px");
        assert_eq!(key(run(VerdictParams { floor_inlier_m: -0.01, ..d })), "floor_inlier_m");
        assert_eq!(key(judge(&[vec![]], &[], DVec3::Z, &d, 0)), "sheet_normals");
        assert_eq!(key(judge(&[], &[], DVec3::ZERO, &d, 0)), "up");
        assert_eq!(run(d).expect("valid").segments, vec![]);
    }
}
