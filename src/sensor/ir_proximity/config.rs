//! The ir proximity's configuration: its keys, presets and their checks.
use super::curve::{Curve, GP2Y0A02YK_CM_V, GP2Y0A21YK_CM_V};
use super::twin::{MAX_CURVE, MAX_RAYS};
use crate::cpu::rng::{rng_key, rng_uniform};
use crate::error::Result;
use crate::keys::table::{at_least, int, key_table, num, Allowed};
use crate::keys::Ctx;
use crate::sensor::shared::transducers::{TransducerKeys, Transducers};

/// The frame word of the phase draws' RNG key (not a frame index: phases do not change
/// with the frame).
const PHASE_STREAM: u32 = 0x5ca1_ab1e;

key_table! {
    /// The IR proximity sensor's keys (`kind = "ir_proximity"`).
    pub struct IrProximityKeys("ir_proximity") {
        preset: String, "–", "`sharp_gp2y0a21yk`",
            Allowed::Text("`sharp_gp2y0a21yk` (10–80 cm), `sharp_gp2y0a02yk` (20–150 cm, b 19.8 mm)"),
            "the part whose values are the defaults";
        baseline_m: f64, "m", "0.020 (sharp_gp2y0a21yk)", num(0.0, 0.5),
            "emitter to receiver lens centre b, along the transducer's y";
        beam_half_angle_deg: f64, "°", "2", num(0.0, 30.0), "half-angle of the emitter's cone";
        rays: u32, "–", "16", int(1, MAX_RAYS as i64), "rays per transducer; transducers × rays ≤ 4 194 304";
        min_range_m: f64, "m", "0.10 (sharp_gp2y0a21yk)", num(0.0, 10.0), "nearest distance of the datasheet range (the bag's `min_range`)";
        max_range_m: f64, "m", "0.80 (sharp_gp2y0a21yk)", num(0.0, 10.0),
            "farthest distance: P_ref's card, +inf below V(max); > `min_range_m`, beyond the curve's peak";
        curve: Vec<[f64; 2]>, "m, V", "datasheet points (the preset's)", Allowed::Points { lo: 0.0, hi: f64::INFINITY },
            "`[[d_m, v], …]`: 2 to 255 points, d > 0 strictly increasing, v ≤ 5.5, not rising after the peak";
        fold_back_v: f64, "V", "0", num(0.0, 5.5), "the curve's voltage at 0 m; below its peak";
        no_return_v: f64, "V", "0.25", num(0.0, 5.5), "output without a reading; < the curve's last voltage";
        noise_v: f64, "V", "0.01", num(0.0, 1.0), "σ of the output's Gaussian noise";
        min_signal: f64, "–", "0.1", num(0.0, 1e6), "least S = Σ P / P_ref of a reading";
        period_s: f64, "s", "0.0383", num(1e-4, 10.0), "measurement period T";
        phase_s: f64, "s", "from the seed", at_least(0.0), "one phase for every transducer; < `period_s`";
        ..transducers: TransducerKeys;
    }
}

/// Validated IR proximity parameters (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct IrProximityConfig {
    /// Preset name.
    pub preset: String,
    /// Emitter-to-receiver lens distance, m.
    pub baseline_m: f64,
    /// Emitter cone half-angle, °.
    pub beam_half_angle_deg: f64,
    /// Rays per transducer.
    pub rays: u32,
    /// Least distance of the datasheet range, m.
    pub min_range_m: f64,
    /// Greatest distance of the datasheet range, m.
    pub max_range_m: f64,
    /// Curve points after 0 m (distance m, V).
    pub curve_m_v: Vec<[f64; 2]>,
    /// The curve's voltage at 0 m, V.
    pub fold_back_v: f64,
    /// Output without a reading, V.
    pub no_return_v: f64,
    /// Output noise σ, V.
    pub noise_v: f64,
    /// Least relative signal of a reading.
    pub min_signal: f64,
    /// Measurement period, s.
    pub period_s: f64,
    /// One phase for every transducer, s (none: drawn from the seed).
    pub phase_s: Option<f64>,
    /// A single transducer at the mount, a ring or an array (x = beam axis).
    pub transducers: Transducers,
}

fn cm_to_m(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    points.iter().map(|p| [p[0] / 100.0, p[1]]).collect()
}

impl IrProximityConfig {
    /// SHARP GP2Y0A21YK: 10–80 cm, 20 mm baseline.
    pub fn sharp_gp2y0a21yk() -> IrProximityConfig {
        IrProximityConfig {
            preset: "sharp_gp2y0a21yk".into(),
            baseline_m: 0.020,
            beam_half_angle_deg: 2.0,
            rays: 16,
            min_range_m: 0.10,
            max_range_m: 0.80,
            curve_m_v: cm_to_m(&GP2Y0A21YK_CM_V),
            fold_back_v: 0.0,
            no_return_v: 0.25,
            noise_v: 0.01,
            min_signal: 0.1,
            period_s: 0.0383,
            phase_s: None,
            transducers: Transducers::default(),
        }
    }

    /// SHARP GP2Y0A02YK: 20–150 cm, 19.8 mm baseline.
    pub fn sharp_gp2y0a02yk() -> IrProximityConfig {
        IrProximityConfig {
            preset: "sharp_gp2y0a02yk".into(),
            baseline_m: 0.0198,
            min_range_m: 0.20,
            max_range_m: 1.50,
            curve_m_v: cm_to_m(&GP2Y0A02YK_CM_V),
            ..Self::sharp_gp2y0a21yk()
        }
    }

    /// The voltage curve in force.
    pub fn curve(&self) -> Curve {
        let mut points = vec![[0.0, self.fold_back_v]];
        points.extend_from_slice(&self.curve_m_v);
        Curve { points, v_far: self.no_return_v }
    }

    /// Received power of the reference card (90 % white facing the sensor at max range), 1/m².
    pub fn p_ref(&self) -> f64 {
        0.9 / (self.max_range_m * self.max_range_m)
    }

    /// Parses and validates the keys of a `[[sensor]]` table.
    pub fn parse(table: toml::Table, ctx: &Ctx) -> Result<IrProximityConfig> {
        let k = IrProximityKeys::read(table, ctx)?;
        let mut c = match k.preset.as_deref() {
            None | Some("sharp_gp2y0a21yk") => Self::sharp_gp2y0a21yk(),
            Some("sharp_gp2y0a02yk") => Self::sharp_gp2y0a02yk(),
            Some(p) => {
                return Err(
                    ctx.err("preset", format!("unknown preset {p:?}; expected sharp_gp2y0a21yk or sharp_gp2y0a02yk"))
                )
            }
        };
        c.baseline_m = k.baseline_m.unwrap_or(c.baseline_m);
        c.beam_half_angle_deg = k.beam_half_angle_deg.unwrap_or(c.beam_half_angle_deg);
        c.rays = k.rays.unwrap_or(c.rays);
        if let Some(points) = k.curve {
            c.curve_m_v = check_curve(points, ctx)?;
        }
        c.fold_back_v = k.fold_back_v.unwrap_or(c.fold_back_v);
        c.no_return_v = k.no_return_v.unwrap_or(c.no_return_v);
        let top = c.curve_m_v.iter().fold(f64::NEG_INFINITY, |m, p| m.max(p[1]));
        if c.fold_back_v >= top {
            return Err(ctx.err(
                "fold_back_v",
                format!(
                    "{} V must be below the curve's peak voltage ({top} V): it is the fold-back at 0 m",
                    c.fold_back_v
                ),
            ));
        }
        let last = c.curve_m_v[c.curve_m_v.len() - 1];
        if c.no_return_v >= last[1] {
            return Err(ctx.err(
                "no_return_v",
                format!("{} V must be below the curve's last voltage ({} V at {} m)", c.no_return_v, last[1], last[0]),
            ));
        }
        c.min_range_m = k.min_range_m.unwrap_or(c.min_range_m);
        c.max_range_m = k.max_range_m.unwrap_or(c.max_range_m);
        if c.min_range_m >= c.max_range_m {
            return Err(
                ctx.err("max_range_m", format!("{} m must be beyond min_range_m ({} m)", c.max_range_m, c.min_range_m))
            );
        }
        let peak = c.curve().points[c.curve().peak()][0];
        if c.max_range_m <= peak {
            return Err(
                ctx.err("max_range_m", format!("{} m must be beyond the curve's peak at {peak} m", c.max_range_m))
            );
        }
        c.noise_v = k.noise_v.unwrap_or(c.noise_v);
        c.min_signal = k.min_signal.unwrap_or(c.min_signal);
        c.period_s = k.period_s.unwrap_or(c.period_s);
        if let Some(p) = k.phase_s {
            if p >= c.period_s {
                return Err(
                    ctx.err("phase_s", format!("{p} is out of range: allowed 0 ≤ phase_s < period_s ({})", c.period_s))
                );
            }
            c.phase_s = Some(p);
        }
        c.transducers = Transducers::parse(k.transducers, ctx)?;
        if c.transducers.count() as u64 * c.rays as u64 > 1 << 22 {
            return Err(ctx.err(
                "rays",
                format!("{} transducers × {} rays is more than 4 194 304 rays", c.transducers.count(), c.rays),
            ));
        }
        Ok(c)
    }

    /// Transducer j's measurement phase, s: `phase_s`, or uniform in [0, T) from (seed, sensor, j).
    pub fn phase(&self, seed: u64, sensor: u32, j: u32) -> f64 {
        self.phase_s.unwrap_or_else(|| {
            let key = rng_key(fold_seed(seed), PHASE_STREAM, sensor, j);
            rng_uniform(key, 0) as f64 * self.period_s
        })
    }

    /// When the last measurement of phase `phase` completed at or before `t_s`, s:
    /// φ + ⌊(t − φ)/T⌋·T (to 1e-9 of a period, so a frame on a completion sees it).
    pub fn measured_at(&self, phase: f64, t_s: f64) -> f64 {
        phase + ((t_s - phase) / self.period_s + 1e-9).floor() * self.period_s
    }
}

/// The run seed as the passes' 32-bit key word.
pub(super) fn fold_seed(seed: u64) -> u32 {
    (seed ^ (seed >> 32)) as u32
}

/// Validates a `curve` key: 2 to 255 points, distances > 0 and strictly increasing, volts
/// finite in 0..5.5, not rising after the peak (the branch a user inverts).
fn check_curve(points: Vec<[f64; 2]>, ctx: &Ctx) -> Result<Vec<[f64; 2]>> {
    let bad = |msg: String| Err(ctx.err("curve", msg));
    if points.len() < 2 || points.len() >= MAX_CURVE as usize {
        return bad(format!("{} points: give 2 to {} [distance_m, volts] pairs", points.len(), MAX_CURVE - 1));
    }
    for (i, p) in points.iter().enumerate() {
        if !(p[0].is_finite() && p[0] > 0.0) {
            return bad(format!("point {i}: distance {} m must be finite and > 0", p[0]));
        }
        if i > 0 && p[0] <= points[i - 1][0] {
            return bad(format!("point {i}: distance {} m must be beyond the previous {} m", p[0], points[i - 1][0]));
        }
        if !(p[1].is_finite() && (0.0..=5.5).contains(&p[1])) {
            return bad(format!("point {i}: {} V is out of range: allowed 0 to 5.5", p[1]));
        }
    }
    let max = points.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max);
    let peak = points.iter().position(|p| p[1] == max).unwrap_or(0);
    if let Some(i) = (peak + 1..points.len()).find(|&i| points[i][1] > points[i - 1][1]) {
        return bad(format!(
            "point {i}: {} V rises after the peak ({max} V): the far branch must not rise",
            points[i][1]
        ));
    }
    Ok(points)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn near(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    /// Measurement times: φ = 0.01 s, T = 0.0383 s. A frame at t = 0.1 reports k =
    /// ⌊0.09/0.0383⌋ = 2, t_k = 0.01 + 2·0.0383 = 0.0866 s; a frame exactly on a completion
    /// (t = 0.0866) reports it; at t = 0 the measurement completed before the run,
    /// 0.01 − 0.0383 = −0.0283 s. Drawn phases lie in [0, T) and differ by transducer.
    #[test]
    fn measurement_times() {
        let cfg = IrProximityConfig::sharp_gp2y0a21yk();
        assert!(near(cfg.measured_at(0.01, 0.1), 0.0866, 1e-12));
        assert!(near(cfg.measured_at(0.01, 0.0866), 0.0866, 1e-12));
        assert!(near(cfg.measured_at(0.01, 0.0), -0.0283, 1e-12));
        let phases: Vec<f64> = (0..8).map(|j| cfg.phase(7, 1, j)).collect();
        assert!(phases.iter().all(|p| (0.0..0.0383).contains(p)), "{phases:?}");
        assert!(phases.windows(2).all(|w| w[0] != w[1]));
        assert_eq!(cfg.phase(7, 1, 3), phases[3]);
    }
}

#[cfg(test)]
mod curve_tests {
    use super::super::curve::*;
    use super::IrProximityConfig;

    fn near(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    /// Each datasheet point is reproduced exactly at its distance, for both presets.
    #[test]
    fn datasheet_points_are_reproduced() {
        for (cfg, table) in [
            (IrProximityConfig::sharp_gp2y0a21yk(), &GP2Y0A21YK_CM_V[..]),
            (IrProximityConfig::sharp_gp2y0a02yk(), &GP2Y0A02YK_CM_V[..]),
        ] {
            let c = cfg.curve();
            for p in table {
                assert!(
                    near(c.voltage(p[0] / 100.0), p[1], 1e-12),
                    "{}: V({} cm) = {}",
                    cfg.preset,
                    p[0],
                    c.voltage(p[0] / 100.0)
                );
            }
        }
    }

    /// Linear between points: V(11 cm) = (2.28 + 2.03)/2 = 2.155 V; beyond the last point,
    /// V(1.6 m) = 0.25 + (0.39 − 0.25)·0.8/1.6 = 0.32 V; at contact the fold-back's 0 V.
    #[test]
    fn curve_interpolates_and_extends() {
        let c = IrProximityConfig::sharp_gp2y0a21yk().curve();
        assert!(near(c.voltage(0.11), 2.155, 1e-12));
        assert!(near(c.voltage(1.6), 0.32, 1e-12));
        assert!(near(c.voltage(0.0), 0.0, 1e-12));
        assert_eq!(c.points[c.peak()], [0.06, 3.11]);
    }

    /// Inversion round-trips over the GP2Y0A21YK's range (its far branch falls strictly), to
    /// the 1e-6 V that count as equal (2e-6 m at its flattest 0.5 V/m). On the GP2Y0A02YK's
    /// flat stretches the middle is read (102 and 104 cm both 0.64 V: 103 cm), whose voltage
    /// is the same. Above the peak: the peak's 6 cm; below V(80 cm) = 0.39 V: +inf.
    #[test]
    fn inversion_round_trips() {
        let cfg = IrProximityConfig::sharp_gp2y0a21yk();
        let c = cfg.curve();
        for i in 0..=700 {
            let d = 0.10 + 0.001 * i as f64;
            let back = c.distance(c.voltage(d), cfg.max_range_m);
            assert!(near(back, d, 3e-6), "21YK: {d} → {} V → {back}", c.voltage(d));
        }
        assert_eq!(c.distance(3.5, 0.8), 0.06);
        assert!(near(c.distance(0.39, 0.8), 0.8, 1e-12));
        assert!(near(c.distance(0.39_f32 as f64, 0.8), 0.8, 1e-6), "the f32 of 0.39 V is 80 cm");
        assert_eq!(c.distance(0.389, 0.8), f64::INFINITY);
        assert_eq!(c.distance(0.25, 0.8), f64::INFINITY);
        let cfg = IrProximityConfig::sharp_gp2y0a02yk();
        let c = cfg.curve();
        for i in 0..=1300 {
            let d = 0.20 + 0.001 * i as f64;
            let back = c.distance(c.voltage(d), cfg.max_range_m);
            assert!(near(c.voltage(back), c.voltage(d), 2e-6), "02YK: {d} → {back}");
        }
        assert!(near(c.distance(0.64, 1.5), 1.03, 1e-12));
        assert!(near(c.distance(0.44, 1.5), 1.49, 1e-12));
        assert!(near(c.distance(0.645, 1.5), 1.01, 1e-12));
    }

    /// A curve reaching past its last point: with max_range_m = 1.2 m beyond the 0.8 m of the
    /// last point, V(1.2 m) = 0.25 + 0.14·0.8/1.2 = 0.34333 V inverts on the tail,
    /// d = 0.8·0.14/(V − 0.25) = 1.2 m.
    #[test]
    fn inversion_on_the_tail() {
        let c = IrProximityConfig::sharp_gp2y0a21yk().curve();
        assert!(near(c.distance(c.voltage(1.2), 1.2), 1.2, 1e-9));
        assert_eq!(c.distance(c.voltage(1.3), 1.2), f64::INFINITY);
    }

    /// The fold-back ambiguity: 3 cm lies on the branch from (0, 0 V) to the peak (6 cm,
    /// 3.11 V), V(3 cm) = 3.11·3/6 = 1.555 V. Between 16 cm (1.57 V) and 18 cm (1.45 V) the far
    /// branch has the same voltage at 16 + 2·(1.57 − 1.555)/(1.57 − 1.45) = 16.25 cm, which is
    /// what a user reads.
    #[test]
    fn fold_back_reads_farther() {
        let cfg = IrProximityConfig::sharp_gp2y0a21yk();
        let c = cfg.curve();
        assert!(near(c.voltage(0.03), 1.555, 1e-12));
        assert!(near(c.distance(1.555, cfg.max_range_m), 0.1625, 1e-12));
        assert!(near(c.voltage(0.1625), 1.555, 1e-12));
    }
}
