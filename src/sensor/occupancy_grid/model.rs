//! The inverse sensor models: Murphy's sonar model (Regions I and II, Bayes' rule) and the
//! log-odds beam model, as the increments the grid's passes add.

use super::layout::{fixed, AXIS, SUB};

/// Murphy's sonar model for a cell at distance `r` and angle `alpha` (rad) off the axis of a
/// reading `s` (m) of a cone of half-angle `beta` and maximum range `big_r`, with tolerance
/// `tol` (lecture 000, "Converting Sonar Reading to Probability"): with
/// v = ((R − r)/R + (β − α)/β)/2, region I (|r − s| ≤ tol) gives P(s | occupied) =
/// v · `max_occupied`, region II (r < s − tol) P(s | empty) = v; outside both, or off the cone,
/// none. Returns P(s | occupied), its complement being P(s | empty).
pub fn murphy(r: f64, alpha: f64, s: f64, big_r: f64, beta: f64, tol: f64, max_occupied: f64) -> Option<f64> {
    if alpha.abs() > beta || r > big_r {
        return None;
    }
    let v = ((big_r - r) / big_r + (beta - alpha.abs()) / beta) / 2.0;
    if (r - s).abs() <= tol {
        Some(v * max_occupied)
    } else if r < s - tol {
        Some(1.0 - v)
    } else {
        None
    }
}

/// One reading fused into a cell's P(occupied) `prior` by Bayes' rule, P(O | s) =
/// P(s | O) P(O) / (P(s | O) P(O) + P(s | E) P(E)), from `p_s_occupied` = P(s | O).
pub fn bayes(prior: f64, p_s_occupied: f64) -> f64 {
    let o = p_s_occupied * prior;
    o / (o + (1.0 - p_s_occupied) * (1.0 - prior))
}

/// The log-odds a reading adds in Bayes' rule: ln(P(s | O) / P(s | E)), the probability kept
/// within [1 − `max_occupied`, `max_occupied`] (region II's v reaches 0 at the cone's edge at
/// the maximum range, which would make it certain).
pub fn murphy_log_odds(p_s_occupied: f64, max_occupied: f64) -> f64 {
    let p = p_s_occupied.clamp(1.0 - max_occupied, max_occupied);
    (p / (1.0 - p)).ln()
}

/// ln(p / (1 − p)).
pub fn logit(p: f64) -> f64 {
    (p / (1.0 - p)).ln()
}

/// A cone source's Murphy table for the passes: its half-angle's bound on tan α · 256
/// (`tan_max`), rows of whole cells of distance (`rows`), and the fixed-point increments of
/// region I then region II, `rows × (tan_max + 1)` each. A cell's row is its distance in whole
/// cells (its centre taken half a cell on) and its column ⌊256 · tan α⌋ (taken at the middle of
/// the column), so the table gives the model at the cell's own r and α to within a cell and
/// 1/256 of tan α.
pub struct MurphyTable {
    /// The greatest column.
    pub tan_max: u32,
    /// Rows of each region.
    pub rows: u32,
    /// Region I's increments, then region II's.
    pub values: Vec<i32>,
}

/// The Murphy table of a source of half-angle `beta` (rad), maximum range `big_r` (m), on cells
/// of `res` (m), with `max_occupied`. Region I's value does not depend on the reading, nor
/// region II's: the reading only sets where each region lies.
pub fn murphy_table(beta: f64, big_r: f64, res: f64, max_occupied: f64) -> MurphyTable {
    let tan_max = tan_bound(beta);
    let rows = (big_r / res).ceil() as u32 + 1;
    let cols = tan_max + 1;
    let mut values = vec![0; (2 * rows * cols) as usize];
    for region in 0..2u32 {
        for row in 0..rows {
            for q in 0..cols {
                let r = ((row as f64 + 0.5) * res).min(big_r);
                let alpha = ((q as f64 + 0.5) / 256.0).atan().min(beta);
                let v = ((big_r - r) / big_r + (beta - alpha) / beta) / 2.0;
                let p_occ = if region == 0 { v * max_occupied } else { 1.0 - v };
                values[((region * rows + row) * cols + q) as usize] = fixed(murphy_log_odds(p_occ, max_occupied));
            }
        }
    }
    MurphyTable { tan_max, rows, values }
}

/// ⌊256 · tan β⌋: the greatest column of a cone of half-angle `beta` (a cell is in the cone
/// when its ⌊256 · tan α⌋ is at most this).
pub fn tan_bound(beta: f64) -> u32 {
    (256.0 * beta.tan()).floor().max(0.0) as u32
}

/// A unit direction (x, y) as the passes' integer axis, of length [`AXIS`].
pub fn axis(x: f64, y: f64) -> [i32; 2] {
    let n = (x * x + y * y).sqrt().max(1e-12);
    [(x / n * AXIS).round() as i32, (y / n * AXIS).round() as i32]
}

/// A distance in metres as sub-cells of cells of `res`, rounded.
pub fn sub_cells(m: f64, res: f64) -> i64 {
    (m / res * SUB as f64).round() as i64
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The lecture's worked example: R = 10, β = 15°, a reading s = 6, tolerance 0.5, a cell on
    /// the axis (α = 0) at r = 3.5 < 6 − 0.5: region II, P(s | E) = ((10 − 3.5)/10 + (15 −
    /// 0)/15)/2 = (0.65 + 1)/2 = 0.825, P(s | O) = 0.175. On Mars (P(O) = 0.75): P(E | s) =
    /// 0.825 · 0.25 / (0.825 · 0.25 + 0.175 · 0.75) = 0.20625 / 0.3375 = 0.6111. The lecture
    /// rounds P(s | E) to 0.83 first and gets 0.62. In log-odds: ln 3 + ln(0.175/0.825) =
    /// 1.0986 − 1.5506 = −0.4520, P(O) = 0.3889.
    #[test]
    fn the_lectures_worked_example() {
        let beta = 15f64.to_radians();
        let p = murphy(3.5, 0.0, 6.0, 10.0, beta, 0.5, 0.98).unwrap();
        assert!((p - 0.175).abs() < 1e-12, "{p}");
        let empty = 1.0 - bayes(0.75, p);
        assert!((empty - 0.20625 / 0.3375).abs() < 1e-12, "{empty}");
        assert!((empty - 0.62).abs() < 0.01, "the lecture's 0.62: {empty}");
        let with_lecture_rounding: f64 = 0.83 * 0.25 / (0.83 * 0.25 + 0.17 * 0.75);
        assert!((with_lecture_rounding - 0.62).abs() < 0.005);
        let l = logit(0.75) + murphy_log_odds(p, 0.98);
        assert!((l - (-0.4520)).abs() < 1e-4, "{l}");
        assert!((1.0 / (1.0 + (-l).exp()) - (1.0 - empty)).abs() < 1e-12);
        // Region I at the reading, on the axis: v = (0.4 + 1)/2 = 0.7, P(s | O) = 0.686.
        assert!((murphy(6.0, 0.0, 6.0, 10.0, beta, 0.5, 0.98).unwrap() - 0.686).abs() < 1e-12);
        // Beyond s + tol, or off the cone: no evidence.
        assert!(murphy(6.6, 0.0, 6.0, 10.0, beta, 0.5, 0.98).is_none());
        assert!(murphy(3.5, 16f64.to_radians(), 6.0, 10.0, beta, 0.5, 0.98).is_none());
    }

    /// The table at the example's cell: row ⌊3.5 / 0.05⌋ = 70 (r taken at 70.5 cells = 3.525
    /// m), column 0 (α = atan(0.5/256) = 0.00195 rad): v = ((10 − 3.525)/10 + (β −
    /// 0.00195)/β)/2 = (0.6475 + 0.99254)/2 = 0.82002 (the exact cell's 0.825 less half a
    /// cell's and half a column's worth), and the increment its ln((1 − v)/v) in fixed point.
    #[test]
    fn the_table_holds_the_model() {
        let beta = 15f64.to_radians();
        let t = murphy_table(beta, 10.0, 0.05, 0.98);
        assert_eq!(t.tan_max, (256.0 * beta.tan()).floor() as u32);
        assert_eq!(t.tan_max, 68);
        let cols = t.tan_max + 1;
        let v = ((10.0 - 3.525) / 10.0 + (beta - (0.5f64 / 256.0).atan()) / beta) / 2.0;
        assert!((v - 0.82002).abs() < 1e-5, "{v}");
        let at = t.values[((t.rows + 70) * cols) as usize];
        assert_eq!(at, fixed(((1.0 - v) / v).ln()));
    }
}
