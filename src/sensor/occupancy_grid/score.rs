//! Scores of a map against the truth: accuracy, precision and recall (exact and within one cell), entropy.
//!
//! A cell of the map is *predicted occupied* when it is observed and P(occupied) > 0.5, and
//! *predicted free* when it is observed and P ≤ 0.5; an unobserved cell predicts nothing. Then
//!
//! - `accuracy`: observed cells whose prediction equals the truth / observed cells;
//! - `precision`: TP / predicted occupied, TP = the predicted occupied cells truly occupied;
//! - `recall`: TP / truly occupied cells of the whole grid (unobserved ones count as missed);
//! - `precision_within_1`: predicted occupied cells with a truly occupied cell in their 3 × 3
//!   neighbourhood (themselves included) / predicted occupied;
//! - `recall_within_1`: truly occupied cells with a predicted occupied cell in their 3 × 3
//!   neighbourhood / truly occupied;
//! - `entropy_bits`: Σ over all cells of H(P) = −P log₂ P − (1 − P) log₂(1 − P), bits
//!   (unobserved cells at their P, which the caller gives as the prior);
//! - `mean_entropy_bits`: `entropy_bits` / cells.
//!
//! A ratio whose denominator is 0 (nothing observed, nothing predicted occupied, nothing truly
//! occupied, no cells) is 0.0.

use super::grid::GridSpec;

/// A map's scores against the truth; the module's doc defines them.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Score {
    /// Cells of the grid.
    pub cells: u64,
    /// Cells observed at least once.
    pub observed: u64,
    /// Fraction of the observed cells whose prediction equals the truth, 0..1.
    pub accuracy: f64,
    /// Fraction of the predicted occupied cells that are truly occupied, 0..1.
    pub precision: f64,
    /// Fraction of the truly occupied cells (all of the grid) predicted occupied, 0..1.
    pub recall: f64,
    /// Fraction of the predicted occupied cells within one cell of a truly occupied one, 0..1.
    pub precision_within_1: f64,
    /// Fraction of the truly occupied cells within one cell of a predicted occupied one, 0..1.
    pub recall_within_1: f64,
    /// Total binary entropy of P(occupied) over all cells, bits.
    pub entropy_bits: f64,
    /// `entropy_bits` per cell, bits (0..1).
    pub mean_entropy_bits: f64,
    /// Truly occupied cells.
    pub true_occupied: u64,
    /// Cells predicted occupied (observed, P > 0.5).
    pub predicted_occupied: u64,
}

/// `num / den`, 0.0 when `den` is 0.
fn ratio(num: u64, den: u64) -> f64 {
    if den == 0 {
        0.0
    } else {
        num as f64 / den as f64
    }
}

/// The binary entropy of `p` (clamped to 0..1), bits; 0 at 0 and 1.
fn entropy_bits(p: f64) -> f64 {
    let p = p.clamp(0.0, 1.0);
    let term = |q: f64| if q > 0.0 { -q * q.log2() } else { 0.0 };
    term(p) + term(1.0 - p)
}

/// Whether any cell of the 3 × 3 neighbourhood of (i, j) (clipped to the grid) is `set`.
fn near(spec: &GridSpec, i: u32, j: u32, set: impl Fn(usize) -> bool) -> bool {
    let (i0, i1) = (i.saturating_sub(1), (i + 1).min(spec.width - 1));
    let (j0, j1) = (j.saturating_sub(1), (j + 1).min(spec.height - 1));
    (j0..=j1).any(|jj| (i0..=i1).any(|ii| set(spec.index(ii, jj))))
}

/// Scores the map (`p_occupied` and `observed` per cell) against `truth`, all three in
/// [`GridSpec::index`] order; definitions in the module's doc.
///
/// # Panics
/// If a slice's length is not `spec.cells()` (a caller's bug, not a user's input).
pub fn score(spec: &GridSpec, truth: &[bool], p_occupied: &[f32], observed: &[bool]) -> Score {
    let n = spec.cells();
    assert!(
        truth.len() == n && p_occupied.len() == n && observed.len() == n,
        "score: truth, p_occupied and observed must have {n} cells each"
    );
    let predicted = |k: usize| observed[k] && p_occupied[k] > 0.5;
    let (mut seen, mut correct, mut tp, mut pred, mut real, mut tp_near, mut recalled_near) = (0, 0, 0, 0, 0, 0, 0);
    let mut entropy = 0.0;
    for j in 0..spec.height {
        for i in 0..spec.width {
            let k = spec.index(i, j);
            entropy += entropy_bits(p_occupied[k] as f64);
            if observed[k] {
                seen += 1;
                correct += u64::from(predicted(k) == truth[k]);
            }
            if predicted(k) {
                pred += 1;
                tp += u64::from(truth[k]);
                tp_near += u64::from(near(spec, i, j, |m| truth[m]));
            }
            if truth[k] {
                real += 1;
                recalled_near += u64::from(near(spec, i, j, predicted));
            }
        }
    }
    Score {
        cells: n as u64,
        observed: seen,
        accuracy: ratio(correct, seen),
        precision: ratio(tp, pred),
        recall: ratio(tp, real),
        precision_within_1: ratio(tp_near, pred),
        recall_within_1: ratio(recalled_near, real),
        entropy_bits: entropy,
        mean_entropy_bits: if n == 0 { 0.0 } else { entropy / n as f64 },
        true_occupied: real,
        predicted_occupied: pred,
    }
}

impl Score {
    /// The CSV header of [`Score::csv_row`]: `frame`, `time_s`, then the fields in order.
    pub fn csv_header() -> &'static str {
        "frame,time_s,cells,observed,accuracy,precision,recall,precision_within_1,recall_within_1,\
         entropy_bits,mean_entropy_bits,true_occupied,predicted_occupied"
    }

    /// One CSV line (no newline) of this score at frame `frame`, time `time_s` (s).
    pub fn csv_row(&self, frame: u32, time_s: f64) -> String {
        format!(
            "{frame},{time_s},{},{},{},{},{},{},{},{},{},{},{}",
            self.cells,
            self.observed,
            self.accuracy,
            self.precision,
            self.recall,
            self.precision_within_1,
            self.recall_within_1,
            self.entropy_bits,
            self.mean_entropy_bits,
            self.true_occupied,
            self.predicted_occupied
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 4 × 3 grid, rows from j = 0 (bottom); `X` truly occupied, each cell's P with `?` for
    /// unobserved (P = 0.5, the prior):
    ///
    /// ```text
    /// j=2:  0.0    0.5    ?     ?X
    /// j=1:  0.1    0.6    ?     ?
    /// j=0:  0.9X   0.4X   0.2   0.7
    /// ```
    ///
    /// Observed 8 of 12. Predicted occupied (P > 0.5): (0,0), (1,1), (3,0) = 3; of them only
    /// (0,0) is true: precision 1/3; truly occupied (0,0), (1,0), (3,2) = 3: recall 1/3.
    /// Correct observed cells: (0,0) occ, (2,0), (0,1), (0,2), (1,2) (P = 0.5 is free) free =
    /// 5, wrong (1,0), (3,0), (1,1): accuracy 5/8 = 0.625. Within one cell: (0,0) is itself
    /// true, (1,1) touches (0,0) and (1,0), (3,0)'s neighbours (2..3, 0..1) hold none: 2/3;
    /// (0,0) itself and (1,0) (beside (0,0)) are recalled, (3,2)'s neighbours (2..3, 1..2) are
    /// unobserved: 2/3. Entropy: H(0.1) = 0.1·3.321928 + 0.9·0.152003 = 0.468996,
    /// H(0.2) = 0.2·2.321928 + 0.8·0.321928 = 0.721928, H(0.3) = 0.3·1.736966 + 0.7·0.514573 =
    /// 0.881291, H(0.4) = 0.4·1.321928 + 0.6·0.736966 = 0.970951, H(0.5) = 1, H(0) = 0; the
    /// cells hold 0.9, 0.1 (2 × H(0.1)), 0.4, 0.6 (2 × H(0.4)), 0.2, 0.7, and five at 0.5:
    /// 0.937991 + 1.941901 + 0.721928 + 0.881291 + 5 = 9.483111 bits, / 12 = 0.790259.
    #[test]
    fn four_by_three_by_hand() {
        let spec = GridSpec { origin: [0.0, 0.0], resolution_m: 1.0, width: 4, height: 3, z_min_m: 0.0, z_max_m: 1.0 };
        #[rustfmt::skip]
        let p: [f32; 12] = [
            0.9, 0.4, 0.2, 0.7,
            0.1, 0.6, 0.5, 0.5,
            0.0, 0.5, 0.5, 0.5,
        ];
        #[rustfmt::skip]
        let observed = [
            true, true, true, true,
            true, true, false, false,
            true, true, false, false,
        ];
        let mut truth = [false; 12];
        for (i, j) in [(0, 0), (1, 0), (3, 2)] {
            truth[spec.index(i, j)] = true;
        }
        let s = score(&spec, &truth, &p, &observed);
        assert_eq!((s.cells, s.observed, s.true_occupied, s.predicted_occupied), (12, 8, 3, 3));
        let close = |a: f64, b: f64| (a - b).abs() < 2e-6;
        assert!(close(s.accuracy, 0.625), "{s:?}");
        assert!(close(s.precision, 1.0 / 3.0) && close(s.recall, 1.0 / 3.0), "{s:?}");
        assert!(close(s.precision_within_1, 2.0 / 3.0) && close(s.recall_within_1, 2.0 / 3.0), "{s:?}");
        assert!(close(s.entropy_bits, 9.483111) && close(s.mean_entropy_bits, 0.790259), "{s:?}");

        let row = s.csv_row(3, 0.3);
        assert!(row.starts_with("3,0.3,12,8,0.625,"), "{row}");
        assert!(row.ends_with(",3,3"), "{row}");
        assert_eq!(row.split(',').count(), Score::csv_header().split(',').count());
    }

    /// Nothing observed, nothing true, every P at 0.5: every ratio has a zero denominator and
    /// is 0.0; the entropy is 1 bit per cell, 12 in all.
    #[test]
    fn empty_denominators_are_zero() {
        let spec = GridSpec { origin: [0.0, 0.0], resolution_m: 1.0, width: 4, height: 3, z_min_m: 0.0, z_max_m: 1.0 };
        let s = score(&spec, &[false; 12], &[0.5; 12], &[false; 12]);
        assert_eq!(
            (s.accuracy, s.precision, s.recall, s.precision_within_1, s.recall_within_1),
            (0.0, 0.0, 0.0, 0.0, 0.0)
        );
        assert_eq!((s.entropy_bits, s.mean_entropy_bits), (12.0, 1.0));
    }
}
