//! Triangulating IR proximity sensors (SHARP GP2Y0A21YK, GP2Y0A02YK): an IR LED sends a narrow
//! beam out along the transducer's x axis, a lens images the lit spot onto a position-sensitive
//! detector (PSD) beside it, and the spot's position on the PSD, a triangulation of its depth,
//! sets an analog output voltage that falls with distance. Single transducers, rings and arrays
//! ([`Transducers`]). Passes in `src/sensor/ir_proximity/ir_proximity.wgsl` (`rangesim.ir_proximity.*`).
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
//! | key | unit | default | allowed | meaning |
//! |---|---|---|---|---|
//! | `preset` | – | `sharp_gp2y0a21yk` | `sharp_gp2y0a21yk` (10–80 cm), `sharp_gp2y0a02yk` (20–150 cm, b 19.8 mm) | the part whose values are the defaults |
//! | `baseline_m` | m | 0.020 (sharp_gp2y0a21yk) | 0 to 0.5 | emitter to receiver lens centre b, along the transducer's y |
//! | `beam_half_angle_deg` | ° | 2 | 0 to 30 | half-angle of the emitter's cone |
//! | `rays` | – | 16 | 1 to 4096 | rays per transducer; transducers × rays ≤ 4 194 304 |
//! | `min_range_m` | m | 0.10 (sharp_gp2y0a21yk) | 0 to 10 | nearest distance of the datasheet range (the bag's `min_range`) |
//! | `max_range_m` | m | 0.80 (sharp_gp2y0a21yk) | 0 to 10 | farthest distance: P_ref's card, +inf below V(max); > `min_range_m`, beyond the curve's peak |
//! | `curve` | m, V | datasheet points (the preset's) | `[[x, y], …]`, each ≥ 0 | `[[d_m, v], …]`: 2 to 255 points, d > 0 strictly increasing, v ≤ 5.5, not rising after the peak |
//! | `fold_back_v` | V | 0 | 0 to 5.5 | the curve's voltage at 0 m; below its peak |
//! | `no_return_v` | V | 0.25 | 0 to 5.5 | output without a reading; < the curve's last voltage |
//! | `noise_v` | V | 0.01 | 0 to 1 | σ of the output's Gaussian noise |
//! | `min_signal` | – | 0.1 | 0 to 1000000 | least S = Σ P / P_ref of a reading |
//! | `period_s` | s | 0.0383 | 0.0001 to 10 | measurement period T |
//! | `phase_s` | s | from the seed | ≥ 0 | one phase for every transducer; < `period_s` |
//! | `ring` | – | none | a table of ring keys: `count`, `radius_m`, `height_m`, `start_deg` | transducers evenly spaced on a circle, facing outward (not with `array`; with neither, one at the mount) |
//! | `array` | – | none | tables of pose keys: `translation`, `rotation_deg`, `rotation` | 1 to 256 transducers at explicit poses in the sensor frame, x along the beam (not with `ring`) |
//!
//! The `ring` and `array` keys place the transducers ([`Transducers`]; their own keys in
//! [`crate::sensor::shared::transducers`]).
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
//! measured_at_s, class, instance; `inf` where there is no distance or the axis meets nothing;
//! class and instance are the surface's on the beam axis, 0 for none) and
//! `readings.json` (the same, null for inf, with the sensor's parameters). Bag: `/<name>/range`,
//! one `sensor_msgs/Range` (INFRARED) per transducer in frame `<name>_<i>`.

mod casts;
mod config;
mod curve;
pub mod layout;
mod sensor;
pub mod twin;

pub use config::{IrProximityConfig, IrProximityKeys};
pub use curve::{Curve, GP2Y0A02YK_CM_V, GP2Y0A21YK_CM_V, VOLT_EPS};
pub use sensor::{IrProximity, Reading};

/// The scene file's `kind = "ir_proximity"`.
pub const KIND: crate::sensor::plugin::Kind = crate::sensor::plugin::Kind {
    name: "ir_proximity",
    parse: |table, ctx| Ok(Box::new(IrProximityConfig::parse(table, ctx)?)),
    keys: &IrProximityKeys::TABLE,
    shaders: &[&layout::SHADER],
};
