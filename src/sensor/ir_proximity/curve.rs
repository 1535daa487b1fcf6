//! The output-voltage curves of the IR proximity sensors (the datasheets' points) and their
//! inversion, the distance a user computes from a voltage (see `sensor::ir_proximity`).

/// GP2Y0A21YK datasheet points, cm → V (SharpIRLib's digitisation; range 10–80 cm).
#[rustfmt::skip]
pub const GP2Y0A21YK_CM_V: [[f64; 2]; 38] = [
    [6.0, 3.11], [8.0, 2.73], [10.0, 2.28], [12.0, 2.03], [14.0, 1.76], [16.0, 1.57], [18.0, 1.45],
    [20.0, 1.31], [22.0, 1.22], [24.0, 1.12], [26.0, 1.04], [28.0, 0.98], [30.0, 0.92],
    [32.0, 0.88], [34.0, 0.84], [36.0, 0.80], [38.0, 0.76], [40.0, 0.73], [42.0, 0.70],
    [44.0, 0.67], [46.0, 0.64], [48.0, 0.62], [50.0, 0.59], [52.0, 0.57], [54.0, 0.55],
    [56.0, 0.54], [58.0, 0.52], [60.0, 0.50], [62.0, 0.49], [64.0, 0.47], [66.0, 0.46],
    [68.0, 0.45], [70.0, 0.44], [72.0, 0.43], [74.0, 0.42], [76.0, 0.41], [78.0, 0.40],
    [80.0, 0.39],
];

/// GP2Y0A02YK datasheet points, cm → V (SharpIRLib's digitisation; range 20–150 cm).
#[rustfmt::skip]
pub const GP2Y0A02YK_CM_V: [[f64; 2]; 68] = [
    [16.0, 2.69], [18.0, 2.61], [20.0, 2.53], [22.0, 2.41], [24.0, 2.30], [26.0, 2.16],
    [28.0, 2.10], [30.0, 2.00], [32.0, 1.92], [34.0, 1.83], [36.0, 1.71], [38.0, 1.64],
    [40.0, 1.54], [42.0, 1.46], [44.0, 1.42], [46.0, 1.35], [48.0, 1.30], [50.0, 1.23],
    [52.0, 1.20], [54.0, 1.16], [56.0, 1.11], [58.0, 1.08], [60.0, 1.05], [62.0, 1.03],
    [64.0, 1.00], [66.0, 0.95], [68.0, 0.92], [70.0, 0.90], [72.0, 0.88], [74.0, 0.86],
    [76.0, 0.85], [78.0, 0.83], [80.0, 0.81], [82.0, 0.80], [84.0, 0.77], [86.0, 0.76],
    [88.0, 0.73], [90.0, 0.71], [92.0, 0.70], [94.0, 0.69], [96.0, 0.67], [98.0, 0.66],
    [100.0, 0.65], [102.0, 0.64], [104.0, 0.64], [106.0, 0.63], [108.0, 0.61], [110.0, 0.60],
    [112.0, 0.59], [114.0, 0.57], [116.0, 0.56], [118.0, 0.56], [120.0, 0.55], [122.0, 0.54],
    [124.0, 0.54], [126.0, 0.53], [128.0, 0.53], [130.0, 0.51], [132.0, 0.50], [134.0, 0.49],
    [136.0, 0.49], [138.0, 0.49], [140.0, 0.48], [142.0, 0.47], [144.0, 0.46], [146.0, 0.45],
    [148.0, 0.44], [150.0, 0.44],
];

/// An output-voltage curve: (distance m, V) points, the first at 0 m, and the far asymptote.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// Points by increasing distance, the first (0, fold-back voltage).
    pub points: Vec<[f64; 2]>,
    /// Voltage the curve falls toward far away (`no_return_v`), V.
    pub v_far: f64,
}

impl Curve {
    /// The index of the peak: the first point of the largest voltage.
    pub fn peak(&self) -> usize {
        let max = self.points.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max);
        self.points.iter().position(|p| p[1] == max).unwrap_or(0)
    }

    /// V(d): linear between points, V_far + (V_last − V_far)·d_last/d beyond the last.
    pub fn voltage(&self, d: f64) -> f64 {
        for w in self.points.windows(2) {
            let (a, b) = (w[0], w[1]);
            if d <= b[0] {
                return a[1] + (b[1] - a[1]) * ((d - a[0]) / (b[0] - a[0]));
            }
        }
        let l = self.points[self.points.len() - 1];
        self.v_far + (l[1] - self.v_far) * (l[0] / d)
    }

    /// The distance a user reads from voltage `v`: the far branch (peak, later points, tail)
    /// inverted by linear interpolation; above the peak, the peak's distance; below
    /// V(`max_range_m`), +inf. Voltages within [`VOLT_EPS`] count as equal (the passes' output
    /// is f32), and a voltage of a flat stretch of the curve (the GP2Y0A02YK's 148 and 150 cm
    /// both 0.44 V) reads the middle of that stretch.
    pub fn distance(&self, v: f64, max_range_m: f64) -> f64 {
        let far = &self.points[self.peak()..];
        if v >= far[0][1] {
            return far[0][0];
        }
        if v.is_nan() || v < self.voltage(max_range_m) - VOLT_EPS {
            return f64::INFINITY;
        }
        let Some(i) = far.iter().position(|p| p[1] <= v + VOLT_EPS) else {
            let l = far[far.len() - 1];
            return l[0] * (l[1] - self.v_far) / (v - self.v_far);
        };
        if far[i][1] >= v - VOLT_EPS {
            let k = (i..far.len()).take_while(|&k| far[k][1] >= v - VOLT_EPS).last().unwrap_or(i);
            return 0.5 * (far[i][0] + far[k][0]);
        }
        let (a, b) = (far[i - 1], far[i]);
        a[0] + (b[0] - a[0]) * ((a[1] - v) / (a[1] - b[1]))
    }
}

/// Voltages this close count as equal when a reading is inverted, V (far below the curves'
/// 0.01 V steps, above the f32 rounding of the passes' output).
pub const VOLT_EPS: f64 = 1e-6;
