//! Triangulating IR proximity sensors (SHARP GP2Y0A21YK, GP2Y0A02YK): an IR LED sends a narrow
//! beam out along the transducer's x axis, a lens images the lit spot onto a position-sensitive
//! detector (PSD) beside it, and the spot's position on the PSD, a triangulation of its depth,
//! sets an analog output voltage that falls with distance. Single transducers, rings and arrays
//! ([`Transducers`]). Passes in `shaders/ir_proximity.wgsl` (`rangesim.ir_proximity.*`).
//!
//! **Geometry.** In a transducer's frame (x = beam axis) the emitter lens centre sits at
//! y = −b/2 and the receiver's at y = +b/2, b the baseline between the lens centres. The
//! datasheets' outline drawings give it ("dimensions marked ★ are the lens centre positions"):
//! 20 ± 0.1 mm for the GP2Y0A21YK, 19.8 ± 0.1 mm for the GP2Y0A02YK.
//!
//! **Beam.** A cone of half-angle `beam_half_angle_deg` (2° by default: an assumption, the
//! datasheets do not give it) sampled by `rays` rays on a deterministic Vogel (golden-angle)
//! spiral over the cone's disk, ray k at radius tan(half)·√(k/(n−1)) and azimuth k·2.39996323
//! rad, ray 0 exactly on the axis, no jitter. Each ray's closest hit is checked for visibility
//! from the receiver lens (a shadow ray, as the light striper's).
//!
//! **Received power and the triangulated depth.** Ray i hits at p_i (normal n, material
//! reflectivity ρ, specularity s, specular exponent m); with r the receiver, R_i = |p_i − r|,
//! cos_r = |n·(r − p_i)|/R_i and lobe = max(reflect(dir_i, n)·(r − p_i)/R_i, 0)^m, the receiver
//! gets P_i = (1/n_rays)·ρ·((1 − s)·cos_r + s·lobe)/R_i² (the angular form of the lidar's echo
//! amplitude). Diffuse light comes from the spot itself, triangulated at its depth along the
//! axis from the emitter e, z_i = (p_i − e)·x; specular light comes from the emitter's mirror
//! image, at z_i + (p_i − r)·x (about 2·z_i for a mirror facing the sensor). The PSD reads the
//! power-weighted centroid of the spot, 1/z_eff = Σ P_ik/z_ik / Σ P_ik over the rays and their
//! diffuse and specular parts: the reading does not depend on reflectivity, mixes at edges, and
//! a mirror at normal incidence reads about twice its distance.
//!
//! **Signal and dropout.** S = Σ P / P_ref with P_ref = 0.9/max_range², the power from the
//! datasheets' test object (Kodak R-27 white card, reflectance 90 %) facing the sensor at its
//! maximum range. S < `min_signal` gives no reading: a very dark surface, or a slanted
//! mirror-like one whose lobe misses the receiver.
//!
//! **Voltage.** V(z_eff) from the curve: linear in distance between its points, the first of
//! which is (0 m, `fold_back_v`). The datasheets sketch the curve falling back below its peak
//! toward 0 V at contact; this model draws that fold-back branch as a straight line from the
//! peak to `fold_back_v` at 0 cm: it is a model, not digitised points. Beyond the last point
//! (d_last, V_last), V = V_far + (V_last − V_far)·d_last/d with V_far = `no_return_v` (0.25 V,
//! the datasheets' least output at maximum range); no reading (a dropout or nothing hit)
//! outputs `no_return_v`. Gaussian noise of σ = `noise_v` (0.01 V: an assumption, the
//! datasheets give none) is added, keyed on (seed, frame, sensor, transducer): drawn per frame,
//! as a driver samples the output, so a reading held between completions varies by it.
//!
//! **The distance a user computes** ([`Curve::distance`], as a driver would): the far branch
//! (peak to last point, and its tail) inverted by linear interpolation; a voltage above the peak
//! gives the peak's distance, one below V(`max_range_m`) +inf (out of range, REP 117). A surface
//! nearer than the peak therefore reads as a farther one (the fold-back ambiguity).
//!
//! **Timing.** Both parts complete a measurement every 38.3 ± 9.6 ms (the datasheets' timing
//! chart): `period_s` = 0.0383. The sensors are powered before the run and free-running:
//! transducer j completes measurements at t = φ_j + k·T for every integer k, φ_j uniform in
//! [0, T) from (seed, sensor, j) unless `phase_s` sets one phase for all. A frame at time t
//! reports the last measurement completed at or before t, t_k = φ + ⌊(t − φ)/T⌋·T
//! (`measured_at_s`), which saw the scene at the rig pose of its middle, t_k − T/2. Stateless:
//! no history frames. Bag messages are stamped at the frame time, when a driver samples the
//! analog output.
//!
//! | key | unit | default (`sharp_gp2y0a21yk`) | allowed |
//! |---|---|---|---|
//! | `preset` | – | `sharp_gp2y0a21yk` | `sharp_gp2y0a21yk` (10–80 cm), `sharp_gp2y0a02yk` (20–150 cm, b 19.8 mm) |
//! | `baseline_m` | m | 0.020 | 0..0.5: emitter to receiver lens centre, along transducer y |
//! | `beam_half_angle_deg` | ° | 2 | 0..30 |
//! | `rays` | – | 16 | 1..4096 per transducer (and ≤ 4 194 304 in all) |
//! | `min_range_m`, `max_range_m` | m | 0.10, 0.80 | 0 ≤ min < max ≤ 10, max beyond the curve's peak |
//! | `curve` | [m, V] | datasheet points | `[[d_m, v], …]`: ≥ 2 points, d > 0 strictly increasing, v 0..5.5, not rising after the peak |
//! | `fold_back_v` | V | 0 | 0..5.5: the curve's value at 0 m |
//! | `no_return_v` | V | 0.25 | 0..5.5, below the curve's last voltage |
//! | `noise_v` | V | 0.01 | 0..1: σ of the output |
//! | `min_signal` | – | 0.1 | 0..1e6: least S = Σ P / P_ref of a reading |
//! | `period_s` | s | 0.0383 | 1e-4..10 |
//! | `phase_s` | s | from the seed | 0 ≤ phase < period |
//! | `ring`, `array` | – | one transducer | see [`Transducers`] |
//!
//! Curves (distance cm → V), from the datasheets' figure "Analog output voltage vs distance to
//! reflective object" as digitised by the SharpIRLib project (github.com/nlamprian/SharpIRLib,
//! `curve_fitting/datasheet_points_GP2Y0A21YK.csv` and `datasheet_points_GP2Y0A02YK0F.csv`):
//! see [`GP2Y0A21YK_CM_V`] and [`GP2Y0A02YK_CM_V`]. They agree with the datasheets' tables:
//! GP2Y0A21YK V_O at 80 cm 0.25/0.4/0.55 V (min/typ/max) and ΔV_O (80 → 10 cm)
//! 1.65/1.9/2.15 V, so V(10 cm) ≈ 2.3 V; GP2Y0A02YK V_O at 150 cm 0.25/0.4/0.55 V and ΔV_O
//! (150 → 20 cm) 1.8/2.05/2.3 V.
//!
//! Files per frame: `readings.csv` (index, voltage_v, distance_m, true_depth_m, signal,
//! measured_at_s; `inf` where there is no distance or the axis meets nothing) and
//! `readings.json` (the same, null for inf, with the sensor's parameters). Bag: `/<name>/range`,
//! one `sensor_msgs/Range` (INFRARED) per transducer in frame `<name>_<i>`.

pub mod layout;
pub mod twin;

mod casts;
mod curve;
mod sensor;

use serde::Deserialize;

pub use curve::{Curve, GP2Y0A02YK_CM_V, GP2Y0A21YK_CM_V, VOLT_EPS};
pub use sensor::{IrProximity, Reading};

use crate::cpu::rng::{rng_key, rng_uniform};
use crate::engine::Engine;
use crate::error::Result;
use crate::keys::Ctx;
use crate::pose::Pose;
use crate::sensor::ir_proximity::twin::{MAX_CURVE, MAX_RAYS};
use crate::sensor::plugin::{Sensor, SensorConfig};
use crate::sensor::shared::transducers::{Ring, Transducers};

/// The frame word of the phase draws' RNG key (not a frame index: phases do not change
/// with the frame).
const PHASE_STREAM: u32 = 0x5ca1_ab1e;

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct IrKeys {
    preset: Option<String>,
    baseline_m: Option<f64>,
    beam_half_angle_deg: Option<f64>,
    rays: Option<u32>,
    min_range_m: Option<f64>,
    max_range_m: Option<f64>,
    curve: Option<Vec<[f64; 2]>>,
    fold_back_v: Option<f64>,
    no_return_v: Option<f64>,
    noise_v: Option<f64>,
    min_signal: Option<f64>,
    period_s: Option<f64>,
    phase_s: Option<f64>,
    ring: Option<Ring>,
    array: Option<Vec<toml::Table>>,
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
        let k: IrKeys = ctx.parse(toml::Value::Table(table))?;
        let mut c = match k.preset.as_deref() {
            None | Some("sharp_gp2y0a21yk") => Self::sharp_gp2y0a21yk(),
            Some("sharp_gp2y0a02yk") => Self::sharp_gp2y0a02yk(),
            Some(p) => {
                return Err(
                    ctx.err("preset", format!("unknown preset {p:?}; expected sharp_gp2y0a21yk or sharp_gp2y0a02yk"))
                )
            }
        };
        ctx.set(&mut c.baseline_m, k.baseline_m, "baseline_m", 0.0, 0.5)?;
        ctx.set(&mut c.beam_half_angle_deg, k.beam_half_angle_deg, "beam_half_angle_deg", 0.0, 30.0)?;
        ctx.set(&mut c.rays, k.rays, "rays", 1.0, MAX_RAYS as f64)?;
        if let Some(points) = k.curve {
            c.curve_m_v = check_curve(points, ctx)?;
        }
        ctx.set(&mut c.fold_back_v, k.fold_back_v, "fold_back_v", 0.0, 5.5)?;
        ctx.set(&mut c.no_return_v, k.no_return_v, "no_return_v", 0.0, 5.5)?;
        let last = c.curve_m_v[c.curve_m_v.len() - 1];
        if c.no_return_v >= last[1] {
            return Err(ctx.err(
                "no_return_v",
                format!("{} V must be below the curve's last voltage ({} V at {} m)", c.no_return_v, last[1], last[0]),
            ));
        }
        ctx.set(&mut c.min_range_m, k.min_range_m, "min_range_m", 0.0, 10.0)?;
        ctx.set(&mut c.max_range_m, k.max_range_m, "max_range_m", 0.0, 10.0)?;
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
        ctx.set(&mut c.noise_v, k.noise_v, "noise_v", 0.0, 1.0)?;
        ctx.set(&mut c.min_signal, k.min_signal, "min_signal", 0.0, 1e6)?;
        ctx.set(&mut c.period_s, k.period_s, "period_s", 1e-4, 10.0)?;
        if let Some(p) = k.phase_s {
            if !(p.is_finite() && p >= 0.0 && p < c.period_s) {
                return Err(
                    ctx.err("phase_s", format!("{p} is out of range: allowed 0 ≤ phase_s < period_s ({})", c.period_s))
                );
            }
            c.phase_s = Some(p);
        }
        c.transducers = Transducers::parse(k.ring, k.array, ctx)?;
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
fn fold_seed(seed: u64) -> u32 {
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

impl SensorConfig for IrProximityConfig {
    fn kind(&self) -> &'static str {
        "ir_proximity"
    }

    fn describe(&self) -> serde_json::Value {
        serde_json::json!({
            "preset": self.preset, "baseline_m": self.baseline_m,
            "beam_half_angle_deg": self.beam_half_angle_deg, "rays": self.rays,
            "min_range_m": self.min_range_m, "max_range_m": self.max_range_m,
            "curve_m_v": self.curve().points, "no_return_v": self.no_return_v, "noise_v": self.noise_v,
            "min_signal": self.min_signal, "period_s": self.period_s, "phase_s": self.phase_s,
            "ring": self.transducers.ring, "transducers": self.transducers.count(),
        })
    }

    fn outputs(&self) -> Vec<String> {
        ["readings.csv", "readings.json"].iter().map(|s| s.to_string()).collect()
    }

    fn frames(&self, name: &str) -> Vec<(String, Pose)> {
        self.transducers.frames(name)
    }

    fn build(&self, engine: Engine) -> Result<Box<dyn Sensor>> {
        Ok(Box::new(IrProximity::new(engine, self.clone())?))
    }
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

/// The scene file's `kind = "ir_proximity"`.
pub const KIND: crate::sensor::plugin::Kind = crate::sensor::plugin::Kind {
    name: "ir_proximity",
    parse: |table, ctx| Ok(Box::new(IrProximityConfig::parse(table, ctx)?)),
    shaders: &[&layout::SHADER],
};
