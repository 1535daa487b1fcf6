//! Wheel encoders and odometry of a differential-drive base. The rig is the base: `base_link`
//! sits at the middle of the wheel axle, x forward, and the wheels turn as the rig's trajectory
//! makes them (no rays). Each frame the encoders' counts are read, the motion since the last
//! frame is decoded from them, perturbed by the lectures' odometry motion model, and added to
//! the pose.
//!
//! **Wheels.** Between frames the trajectory is followed in `substeps` chords. A chord of the
//! footprint (x, y, heading θ) with forward part f (along the mid-chord heading) and turn Δθ
//! moves the left wheel f − Δθ·B/2 and the right one f + Δθ·B/2 over the ground, B the
//! effective track. A wheel of radius r that slips by s turns (1 + s)·travel/r. Sideways
//! motion moves no wheel: a differential drive cannot make it, so the run warns, with the
//! times, where the trajectory asks for more than `sideways_tolerance_m_s`.
//!
//! **Encoders.** `ticks_per_rev` lines per wheel revolution. Quadrature decoding counts every
//! edge of both channels, 4 counts per line, up or down by their phase: the count is
//! ⌊4·lines turned⌋. Single-channel counting counts the rising edges of channel A, 1 per line,
//! and takes the direction from the motor command: forward the edge at phase 0 counts up,
//! backward the one at phase ½ counts down, so a wheel that reverses loses up to one line.
//!
//! **Odometry.** The counts since the last frame give each wheel's travel with the nominal
//! radius, ℓ and r, and the step is the arc they drive: Δθ = (r − ℓ)/b, δrot1 = δrot2 = Δθ/2,
//! δtrans the arc's chord ((ℓ + r)/2 · sin(Δθ/2)/(Δθ/2)), with the nominal track b. The
//! lectures' noise model then perturbs each part with zero-mean Gaussian noise:
//!
//! δ̂rot1 = δrot1 + ε(α1·|δrot1| + α2·|δtrans|),
//! δ̂trans = δtrans + ε(α3·|δtrans| + α4·|δrot1 + δrot2|),
//! δ̂rot2 = δrot2 + ε(α1·|δrot2| + α2·|δtrans|),
//!
//! where ε(b) has variance b (the model's subscript read as the variance: then the variance of
//! a path grows with its length and turning, however finely it is cut into frames; read as the
//! standard deviation, a run at twice the frame rate would drift less). A base driving
//! backward has δtrans < 0 with small rotations (not δrot1 = ±π). The pose is
//! x += δ̂trans·cos(θ + δ̂rot1), y += δ̂trans·sin(θ + δ̂rot1), θ += δ̂rot1 + δ̂rot2, and its
//! covariance follows the same model linearised: Σ ← G·Σ·Gᵀ + V·M·Vᵀ (G, V the Jacobians in
//! the state and the motion, M the three variances). Noise is keyed on (seed, frame, sensor),
//! so a frame's draw does not depend on where a run started.
//!
//! **Systematic drift** (UMBmark's two dominant errors, Borenstein & Feng 1996): the actual
//! wheel radii differ from the nominal by `radius_error` (relative, left and right) and the
//! effective track by `track_error`, and the wheels slip by `slip`; the odometry decodes with
//! the nominal values, so it drifts from the truth even without noise.
//!
//! **Frames.** The `odom` frame is the base's footprint at the run's first frame (x, y, heading;
//! its height the base's then). The bag's `/odom` (`nav_msgs/msg/Odometry`) holds the pose in
//! `odom` with the propagated covariance (x, y, yaw; z, roll and pitch, which a planar base
//! does not measure, 1e6) and the twist in `base_link` (v and ω of the last step, variances
//! M/Δt²). `/tf` carries `odom` → `base_link` (the odometry) and `world` → `odom` (the truth
//! composed with the odometry's inverse), so `world` → `base_link` through them is still the
//! ground truth, and `base_link` keeps one parent as tf2 requires. `/ground_truth/odom` stays.
//!
//! | key | unit | default | allowed | meaning |
//! |---|---|---|---|---|
//! | `preset` | – | `generic` | `generic`, `turtlebot3_burger` | the base whose values are the defaults of the keys below; `turtlebot3_burger`: r 33 mm, track 160 mm, 4096 counts/rev of its XL430 servos |
//! | `wheel_radius_m` | m | 0.05; 0.033 (turtlebot3_burger) | 0.001 to 10 | nominal wheel radius |
//! | `track_width_m` | m | 0.3; 0.16 (turtlebot3_burger) | 0.01 to 20 | nominal distance between the wheels' contact points |
//! | `ticks_per_rev` | lines | 1024 | 1 to 10000000 | encoder lines per wheel revolution |
//! | `counting` | – | `quadrature` | `quadrature`, `single` | `quadrature`: 4 counts per line; `single`: 1 per line |
//! | `alpha` | rad, rad²/m, m, m²/rad | [0.002, 0.0005, 0.0005, 0.0001] | 4 numbers, each 0 to 10 | α1…α4 of the noise model (variances per unit of motion) |
//! | `radius_error` | – | [0, 0] | 2 numbers, each -0.5 to 0.5 | left, right: actual radius / nominal − 1 |
//! | `track_error` | – | 0 | -0.5 to 0.5 | effective track / nominal − 1 |
//! | `slip` | – | [0, 0] | 2 numbers, each 0 to 1 | left, right: extra wheel turn per ground travel |
//! | `substeps` | – | 20 | 1 to 10000 | trajectory chords per frame |
//! | `sideways_tolerance_m_s` | m/s | 0.01 | 0 to 1000 | sideways speed above which the run warns |
//!
//! The mount must be the identity (the sensor is the base), and a rig has at most one.
//! Files per frame: `odometry.json` (time, counts, the pose in `odom` and in the world, its
//! covariance, the twist), `ticks.csv` (time_s, left, right: the counts so far) and
//! `odometry.txt` (the pose in the world, TUM); once every frame is written, the run's
//! `ticks.csv` and `odometry.txt` beside them hold every frame's row.

use std::f64::consts::{PI, TAU};

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::cpu::rng::{rng_key, rng_normal};
use crate::engine::Engine;
use crate::error::Result;
use crate::keys::table::{int, key_table, num, numbers, Allowed};
use crate::keys::Ctx;
use crate::output::Series;
use crate::pose::{Pose, Trajectory};
use crate::pose::{BASE_LINK, WORLD};
use crate::product::table::{Column, Table};
use crate::product::topic::Estimate;
use crate::product::{Product, Topic};
use crate::sensor::plugin::{Capture, FrameCtx, Gives, Sensor, SensorConfig};

/// How the encoders are counted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Counting {
    /// Both channels' edges, 4 counts per line, direction from their phase.
    Quadrature,
    /// Channel A's rising edges, 1 count per line, direction from the motor command.
    Single,
}

impl crate::keys::table::KeyValue for Counting {}

key_table! {
    /// The wheel odometry's keys (`kind = "odometry"`).
    pub struct OdometryKeys("odometry") {
        preset: String, "–", "`generic`", Allowed::Text("`generic`, `turtlebot3_burger`"),
            "the base whose values are the defaults of the keys below; `turtlebot3_burger`: r 33 mm, track 160 mm, \
             4096 counts/rev of its XL430 servos";
        wheel_radius_m: f64, "m", "0.05; 0.033 (turtlebot3_burger)", num(0.001, 10.0), "nominal wheel radius";
        track_width_m: f64, "m", "0.3; 0.16 (turtlebot3_burger)", num(0.01, 20.0),
            "nominal distance between the wheels' contact points";
        ticks_per_rev: u32, "lines", "1024", int(1, 10_000_000), "encoder lines per wheel revolution";
        counting: Counting, "–", "`quadrature`", Allowed::Choice(&["quadrature", "single"]),
            "`quadrature`: 4 counts per line; `single`: 1 per line";
        alpha: [f64; 4], "rad, rad²/m, m, m²/rad", "[0.002, 0.0005, 0.0005, 0.0001]", numbers(0.0, 10.0, 4, 4),
            "α1…α4 of the noise model (variances per unit of motion)";
        radius_error: [f64; 2], "–", "[0, 0]", numbers(-0.5, 0.5, 2, 2),
            "left, right: actual radius / nominal − 1";
        track_error: f64, "–", "0", num(-0.5, 0.5), "effective track / nominal − 1";
        slip: [f64; 2], "–", "[0, 0]", numbers(0.0, 1.0, 2, 2), "left, right: extra wheel turn per ground travel";
        substeps: u32, "–", "20", int(1, 10_000), "trajectory chords per frame";
        sideways_tolerance_m_s: f64, "m/s", "0.01", num(0.0, 1e3), "sideways speed above which the run warns";
    }
}

/// Validated odometry parameters (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct OdometryConfig {
    /// Preset name.
    pub preset: String,
    /// Nominal wheel radius, m.
    pub wheel_radius_m: f64,
    /// Nominal track (wheel separation), m.
    pub track_width_m: f64,
    /// Encoder lines per wheel revolution.
    pub ticks_per_rev: u32,
    /// Counting.
    pub counting: Counting,
    /// α1…α4 of the noise model.
    pub alpha: [f64; 4],
    /// Actual / nominal radius − 1, left and right.
    pub radius_error: [f64; 2],
    /// Effective / nominal track − 1.
    pub track_error: f64,
    /// Slip ratio, left and right.
    pub slip: [f64; 2],
    /// Trajectory chords per frame.
    pub substeps: u32,
    /// Sideways speed that warns, m/s.
    pub sideways_tolerance_m_s: f64,
}

impl OdometryConfig {
    /// A generic base: 5 cm wheels 30 cm apart, 1024-line quadrature encoders, moderate noise.
    pub fn generic() -> OdometryConfig {
        OdometryConfig {
            preset: "generic".into(),
            wheel_radius_m: 0.05,
            track_width_m: 0.3,
            ticks_per_rev: 1024,
            counting: Counting::Quadrature,
            alpha: [0.002, 0.0005, 0.0005, 0.0001],
            radius_error: [0.0; 2],
            track_error: 0.0,
            slip: [0.0; 2],
            substeps: 20,
            sideways_tolerance_m_s: 0.01,
        }
    }

    /// TurtleBot3 Burger: 33 mm wheels, 160 mm track, 4096 counts per revolution (the 12-bit
    /// position of its Dynamixel XL430-W250 wheel servos, as 1024 lines in quadrature).
    pub fn turtlebot3_burger() -> OdometryConfig {
        OdometryConfig {
            preset: "turtlebot3_burger".into(),
            wheel_radius_m: 0.033,
            track_width_m: 0.160,
            ..Self::generic()
        }
    }

    /// Parses and validates the keys of a `[[sensor]]` table.
    pub fn parse(table: toml::Table, ctx: &Ctx) -> Result<OdometryConfig> {
        let k = OdometryKeys::read(table, ctx)?;
        let mut c = match k.preset.as_deref() {
            None | Some("generic") => Self::generic(),
            Some("turtlebot3_burger") => Self::turtlebot3_burger(),
            Some(p) => {
                return Err(ctx.err("preset", format!("unknown preset {p:?}; expected generic or turtlebot3_burger")))
            }
        };
        c.wheel_radius_m = k.wheel_radius_m.unwrap_or(c.wheel_radius_m);
        c.track_width_m = k.track_width_m.unwrap_or(c.track_width_m);
        c.track_error = k.track_error.unwrap_or(c.track_error);
        c.sideways_tolerance_m_s = k.sideways_tolerance_m_s.unwrap_or(c.sideways_tolerance_m_s);
        c.ticks_per_rev = k.ticks_per_rev.unwrap_or(c.ticks_per_rev);
        c.substeps = k.substeps.unwrap_or(c.substeps);
        c.counting = k.counting.unwrap_or(c.counting);
        c.alpha = k.alpha.unwrap_or(c.alpha);
        c.radius_error = k.radius_error.unwrap_or(c.radius_error);
        c.slip = k.slip.unwrap_or(c.slip);
        Ok(c)
    }

    /// Encoder counts per wheel revolution.
    pub fn counts_per_rev(&self) -> f64 {
        match self.counting {
            Counting::Quadrature => 4.0 * self.ticks_per_rev as f64,
            Counting::Single => self.ticks_per_rev as f64,
        }
    }

    /// Ground travel of one count with the nominal radius, m.
    pub fn metres_per_count(&self) -> f64 {
        TAU * self.wheel_radius_m / self.counts_per_rev()
    }

    /// Where `trajectory` moves the base sideways between `t0` and `t1` (s) faster than
    /// [`OdometryConfig::sideways_tolerance_m_s`]: (start, end, largest sideways speed) of each
    /// stretch, sampled every 1/(rate · substeps) s (at most a million samples).
    pub fn sideways(&self, trajectory: &Trajectory, t0: f64, t1: f64, rate_hz: f64) -> Vec<(f64, f64, f64)> {
        let n = (((t1 - t0) * rate_hz * self.substeps as f64).ceil() as usize).clamp(1, 1_000_000);
        let dt = (t1 - t0) / n as f64;
        let mut out: Vec<(f64, f64, f64)> = Vec::new();
        if dt <= 0.0 {
            return out;
        }
        let mut open = false;
        for k in 0..n {
            let (ta, tb) = (t0 + dt * k as f64, t0 + dt * (k + 1) as f64);
            let chord = Chord::between(&trajectory.pose_at(ta), &trajectory.pose_at(tb));
            let speed = chord.lateral.abs() / dt;
            if speed > self.sideways_tolerance_m_s {
                match out.last_mut() {
                    Some(last) if open => {
                        last.1 = tb;
                        last.2 = last.2.max(speed);
                    }
                    _ => out.push((ta, tb, speed)),
                }
                open = true;
            } else {
                open = false;
            }
        }
        out
    }
}

/// The base's footprint on the floor: position and heading (of body x projected on the plane).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Planar {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// Heading, rad.
    pub theta: f64,
}

impl Planar {
    /// The footprint of `pose`.
    pub fn of(pose: &Pose) -> Planar {
        let f = pose.rotation * DVec3::X;
        Planar { x: pose.translation.x, y: pose.translation.y, theta: f.y.atan2(f.x) }
    }

    /// The pose of the footprint at height `z`.
    pub fn pose(&self, z: f64) -> Pose {
        Pose::from_rpy([self.x, self.y, z], [0.0, 0.0, self.theta])
    }
}

/// `a` wrapped into (−π, π].
fn wrap(a: f64) -> f64 {
    let w = a.rem_euclid(TAU);
    if w > PI {
        w - TAU
    } else {
        w
    }
}

/// One chord of the trajectory in the base's frame: forward and sideways travel along the
/// mid-chord heading, and the turn.
#[derive(Debug, Clone, Copy)]
struct Chord {
    forward: f64,
    lateral: f64,
    turn: f64,
}

impl Chord {
    fn between(a: &Pose, b: &Pose) -> Chord {
        let (pa, pb) = (Planar::of(a), Planar::of(b));
        let turn = wrap(pb.theta - pa.theta);
        let mid = pa.theta + turn / 2.0;
        let (dx, dy) = (pb.x - pa.x, pb.y - pa.y);
        Chord { forward: dx * mid.cos() + dy * mid.sin(), lateral: -dx * mid.sin() + dy * mid.cos(), turn }
    }
}

/// One step of the odometry motion model: turn δrot1, drive δtrans, turn δrot2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    /// δrot1, rad.
    pub rot1: f64,
    /// δtrans, m (negative backward).
    pub trans: f64,
    /// δrot2, rad.
    pub rot2: f64,
}

impl Motion {
    /// The arc that wheel travels `left` and `right` (m) drive on track `track` (m).
    pub fn from_wheels(left: f64, right: f64, track: f64) -> Motion {
        let turn = (right - left) / track;
        let half = turn / 2.0;
        let sinc = if half.abs() < 1e-9 { 1.0 - half * half / 6.0 } else { half.sin() / half };
        Motion { rot1: half, trans: (left + right) / 2.0 * sinc, rot2: half }
    }

    /// Variances of (δrot1, δtrans, δrot2) under the noise model with `alpha`.
    pub fn variances(&self, alpha: &[f64; 4]) -> [f64; 3] {
        let (r1, t, r2) = (self.rot1.abs(), self.trans.abs(), self.rot2.abs());
        [
            alpha[0] * r1 + alpha[1] * t,
            alpha[2] * t + alpha[3] * (self.rot1 + self.rot2).abs(),
            alpha[0] * r2 + alpha[1] * t,
        ]
    }

    /// `p` moved by this step.
    pub fn apply(&self, p: Planar) -> Planar {
        let h = p.theta + self.rot1;
        Planar { x: p.x + self.trans * h.cos(), y: p.y + self.trans * h.sin(), theta: wrap(h + self.rot2) }
    }

    /// The covariance of (x, y, θ) after this step from `p` with covariance `cov`, linearised:
    /// G·Σ·Gᵀ + V·M·Vᵀ.
    pub fn propagate(&self, p: Planar, cov: &[[f64; 3]; 3], alpha: &[f64; 4]) -> [[f64; 3]; 3] {
        let h = p.theta + self.rot1;
        let (s, c) = h.sin_cos();
        let g = [[1.0, 0.0, -self.trans * s], [0.0, 1.0, self.trans * c], [0.0, 0.0, 1.0]];
        let v = [[-self.trans * s, c, 0.0], [self.trans * c, s, 0.0], [1.0, 0.0, 1.0]];
        let m = self.variances(alpha);
        let mut out = [[0.0; 3]; 3];
        for (i, row) in out.iter_mut().enumerate() {
            for (j, o) in row.iter_mut().enumerate() {
                let mut sum = 0.0;
                for a in 0..3 {
                    for b in 0..3 {
                        sum += g[i][a] * cov[a][b] * g[j][b];
                    }
                    sum += v[i][a] * m[a] * v[j][a];
                }
                *o = sum;
            }
        }
        out
    }
}

/// One wheel's encoder: the lines turned so far and the count.
#[derive(Debug, Clone, Copy, Default)]
struct Encoder {
    lines: f64,
    count: i64,
}

impl Encoder {
    /// Turns the wheel by `d` lines and counts the edges passed.
    fn turn(&mut self, d: f64, counting: Counting) {
        let (a0, a1) = (self.lines, self.lines + d);
        self.lines = a1;
        self.count = match counting {
            Counting::Quadrature => (4.0 * a1).floor() as i64,
            Counting::Single if a1 >= a0 => self.count + (a1.floor() - a0.floor()) as i64,
            Counting::Single => self.count - ((a0 - 0.5).floor() - (a1 - 0.5).floor()) as i64,
        };
    }
}

/// The integrator's state after a frame.
#[derive(Debug, Clone)]
struct State {
    /// Time of the frame, s.
    t: f64,
    /// The `odom` frame in the world.
    origin: Pose,
    encoders: [Encoder; 2],
    /// The pose in `odom`.
    est: Planar,
    cov: [[f64; 3]; 3],
}

/// One frame of odometry.
#[derive(Debug, Clone, PartialEq)]
pub struct OdomFrame {
    /// Frame time, s.
    pub time_s: f64,
    /// Encoder counts so far, left and right.
    pub ticks: [i64; 2],
    /// The pose in `odom`.
    pub pose: Planar,
    /// The pose in the world (the `odom` frame composed with it).
    pub world: Pose,
    /// Covariance of (x, y, θ) in `odom`.
    pub covariance: [[f64; 3]; 3],
    /// Forward speed and turn rate of the last step (noisy), m/s and rad/s.
    pub twist: [f64; 2],
    /// Variances of the twist, (m/s)² and (rad/s)².
    pub twist_variance: [f64; 2],
}

/// Wheel encoders and their odometry, integrating from the run's first frame.
#[derive(Debug)]
pub struct Odometry {
    cfg: OdometryConfig,
    state: Option<State>,
}

impl Odometry {
    /// A base at rest before its first frame.
    pub fn new(cfg: OdometryConfig) -> Odometry {
        Odometry { cfg, state: None }
    }

    /// Advances to frame `frame` at `time_s` along `trajectory` (the first call starts the
    /// `odom` frame there). Noise is keyed on (`seed`, `frame`, `sensor`).
    pub fn step(&mut self, trajectory: &Trajectory, frame: u32, time_s: f64, seed: u64, sensor: u32) -> OdomFrame {
        let c = &self.cfg;
        let Some(state) = &mut self.state else {
            let truth = trajectory.pose_at(time_s);
            let origin = Planar::of(&truth).pose(truth.translation.z);
            let s = State {
                t: time_s,
                origin,
                encoders: [Encoder::default(); 2],
                est: Planar::default(),
                cov: [[0.0; 3]; 3],
            };
            let out = Self::frame(&s, [0.0; 2], [0.0; 2]);
            self.state = Some(s);
            return out;
        };
        let before = state.encoders.map(|e| e.count);
        let track = c.track_width_m * (1.0 + c.track_error);
        let lines_per_m = |w: usize| {
            (1.0 + c.slip[w]) / (TAU * c.wheel_radius_m * (1.0 + c.radius_error[w])) * c.ticks_per_rev as f64
        };
        let n = c.substeps;
        let dt = time_s - state.t;
        let mut a = trajectory.pose_at(state.t);
        for k in 1..=n {
            let b = trajectory.pose_at(state.t + dt * k as f64 / n as f64);
            let chord = Chord::between(&a, &b);
            let travel = [chord.forward - chord.turn * track / 2.0, chord.forward + chord.turn * track / 2.0];
            for (w, e) in state.encoders.iter_mut().enumerate() {
                e.turn(travel[w] * lines_per_m(w), c.counting);
            }
            a = b;
        }
        let m = c.metres_per_count();
        let d = [0, 1].map(|w| (state.encoders[w].count - before[w]) as f64 * m);
        let motion = Motion::from_wheels(d[0], d[1], c.track_width_m);
        let var = motion.variances(&c.alpha);
        let key = rng_key((seed ^ (seed >> 32)) as u32, frame, sensor, 0);
        let e = [0, 1, 2].map(|i| var[i].sqrt() * rng_normal(key, i as u32) as f64);
        let noisy = Motion { rot1: motion.rot1 + e[0], trans: motion.trans + e[1], rot2: motion.rot2 + e[2] };
        state.cov = motion.propagate(state.est, &state.cov, &c.alpha);
        state.est = noisy.apply(state.est);
        state.t = time_s;
        let inv = if dt > 0.0 { 1.0 / dt } else { 0.0 };
        let twist = [noisy.trans * inv, (noisy.rot1 + noisy.rot2) * inv];
        Self::frame(state, twist, [var[1] * inv * inv, (var[0] + var[2]) * inv * inv])
    }

    fn frame(s: &State, twist: [f64; 2], twist_variance: [f64; 2]) -> OdomFrame {
        OdomFrame {
            time_s: s.t,
            ticks: s.encoders.map(|e| e.count),
            pose: s.est,
            world: s.origin.compose(&s.est.pose(0.0)),
            covariance: s.cov,
            twist,
            twist_variance,
        }
    }
}

/// Value given to the variances of what a planar base does not measure (z, roll, pitch, and
/// the sideways, vertical and tilting rates).
pub const UNMEASURED_VARIANCE: f64 = 1e6;

impl OdomFrame {
    /// `/odom` (pose in `odom`, twist in `base_link`) and `/tf` (`world` → `odom`, `odom` →
    /// `base_link`), `truth` the rig's world pose.
    pub fn topics(&self, truth: &Pose) -> Vec<Topic> {
        let est = self.pose.pose(0.0);
        let s = &self.covariance;
        let mut pose_cov = [0.0; 36];
        for (i, a) in [0usize, 1, 5].iter().enumerate() {
            for (j, b) in [0usize, 1, 5].iter().enumerate() {
                pose_cov[a * 6 + b] = s[i][j];
            }
        }
        for k in [2, 3, 4] {
            pose_cov[k * 7] = UNMEASURED_VARIANCE;
        }
        let mut twist_cov = [0.0; 36];
        twist_cov[0] = self.twist_variance[0];
        twist_cov[35] = self.twist_variance[1];
        for k in [1, 2, 3, 4] {
            twist_cov[k * 7] = UNMEASURED_VARIANCE;
        }
        let motion = Estimate {
            frame: ODOM.into(),
            child: BASE_LINK.into(),
            pose: est,
            pose_covariance: pose_cov,
            linear: [self.twist[0], 0.0, 0.0],
            angular: [0.0, 0.0, self.twist[1]],
            twist_covariance: twist_cov,
        };
        let world_odom = truth.compose(&est.inverse());
        let transforms = vec![(WORLD.into(), ODOM.into(), world_odom), (ODOM.into(), BASE_LINK.into(), est)];
        vec![Topic::Odometry { topic: "/odom", motion }, Topic::Transforms { topic: "/tf", transforms }]
    }

    /// `ticks.csv`'s rows of `frames`: the time and the counts so far.
    pub fn ticks(frames: &[OdomFrame]) -> Table {
        Table::csv(vec![
            Column::fixed("time_s", 6, frames.iter().map(|f| f.time_s)),
            Column::int("left", frames.iter().map(|f| f.ticks[0])),
            Column::int("right", frames.iter().map(|f| f.ticks[1])),
        ])
    }

    /// `odometry.txt`'s rows of `frames`: the estimate in the world frame, as TUM has it.
    pub fn tum(frames: &[OdomFrame]) -> Table {
        let t = |i: usize| frames.iter().map(move |f| f.world.translation[i]);
        let q = |i: usize| frames.iter().map(move |f| f.world.quat_xyzw()[i]);
        let mut columns = vec![Column::fixed("timestamp", 9, frames.iter().map(|f| f.time_s))];
        columns.extend(["tx", "ty", "tz"].into_iter().enumerate().map(|(i, name)| Column::fixed(name, 6, t(i))));
        columns.extend(["qx", "qy", "qz", "qw"].into_iter().enumerate().map(|(i, name)| Column::fixed(name, 6, q(i))));
        Table { separator: ' ', header: crate::product::table::Header::Comment, columns }
    }

    fn json(&self) -> serde_json::Value {
        let t = self.world.translation;
        serde_json::json!({
            "time_s": self.time_s,
            "ticks": { "left": self.ticks[0], "right": self.ticks[1] },
            "odom": { "x_m": self.pose.x, "y_m": self.pose.y, "yaw_rad": self.pose.theta },
            "covariance_x_y_yaw": self.covariance,
            "world": { "translation": [t.x, t.y, t.z], "quaternion_xyzw": self.world.quat_xyzw() },
            "twist": { "linear_x_m_s": self.twist[0], "angular_z_rad_s": self.twist[1],
                       "variance": self.twist_variance },
        })
    }
}

/// The odometry's frame.
pub const ODOM: &str = "odom";

impl SensorConfig for OdometryConfig {
    fn kind(&self) -> &'static str {
        "odometry"
    }

    fn keys(&self) -> serde_json::Map<String, serde_json::Value> {
        OdometryKeys {
            preset: Some(self.preset.clone()),
            wheel_radius_m: Some(self.wheel_radius_m),
            track_width_m: Some(self.track_width_m),
            ticks_per_rev: Some(self.ticks_per_rev),
            counting: Some(self.counting),
            alpha: Some(self.alpha),
            radius_error: Some(self.radius_error),
            track_error: Some(self.track_error),
            slip: Some(self.slip),
            substeps: Some(self.substeps),
            sideways_tolerance_m_s: Some(self.sideways_tolerance_m_s),
        }
        .to_json()
    }

    fn derived(&self) -> serde_json::Value {
        serde_json::json!({
            "counts_per_rev": self.counts_per_rev(), "metres_per_count": self.metres_per_count(), "odom_frame": ODOM,
        })
    }

    fn outputs(&self) -> Vec<String> {
        ["odometry.json", "ticks.csv", "odometry.txt"].iter().map(|s| s.to_string()).collect()
    }

    fn history_frames(&self) -> u32 {
        u32::MAX
    }

    fn gives(&self) -> Gives {
        Gives::Estimate
    }

    fn series(&self) -> Vec<Series> {
        vec![
            Series { file: "ticks.csv".into(), from: "ticks.csv".into(), header: OdomFrame::ticks(&[]).header() },
            Series { file: "odometry.txt".into(), from: "odometry.txt".into(), header: OdomFrame::tum(&[]).header() },
        ]
    }

    fn check_mount(&self, mount: &Pose, ctx: &Ctx) -> Result<()> {
        if mount.translation.length() > 1e-12 || mount.rotation.angle_between(glam::DQuat::IDENTITY) > 1e-12 {
            return Err(ctx.err(
                "translation",
                "the odometry is the base itself (base_link): give it no translation or rotation",
            ));
        }
        Ok(())
    }

    fn parents_base_link(&self) -> bool {
        true
    }

    fn warnings(&self, name: &str, trajectory: &Trajectory, t0: f64, t1: f64, rate_hz: f64) -> Vec<String> {
        let stretches = self.sideways(trajectory, t0, t1, rate_hz);
        if stretches.is_empty() {
            return Vec::new();
        }
        let list: Vec<String> =
            stretches.iter().take(5).map(|(a, b, v)| format!("t = {a:.3}–{b:.3} s (up to {v:.3} m/s)")).collect();
        let more = if stretches.len() > 5 { format!(" and {} more", stretches.len() - 5) } else { String::new() };
        vec![format!(
            "odometry {name:?}: the trajectory moves the base sideways, which a differential drive cannot, at {}{more}; \
             its wheels see only the forward motion and turning there",
            list.join(", ")
        )]
    }

    fn build(&self, _engine: Engine) -> Result<Box<dyn Sensor>> {
        Ok(Box::new(Odometry::new(self.clone())))
    }
}

impl Sensor for Odometry {
    fn capture(&mut self, ctx: &FrameCtx) -> Result<Capture> {
        let f = self.step(ctx.trajectory, ctx.frame, ctx.time_s, ctx.seed, ctx.sensor_index);
        let frames = std::slice::from_ref(&f);
        let products = vec![
            Product::Json { kind: "odometry".into(), value: f.json() },
            Product::Table { kind: "ticks".into(), table: OdomFrame::ticks(frames) },
            Product::Table { kind: "odometry".into(), table: OdomFrame::tum(frames) },
        ];
        let topics = if ctx.bag { f.topics(&ctx.trajectory.pose_at(ctx.time_s)) } else { Vec::new() };
        Ok(Capture { products, topics, readings: None, estimate: Some(f.world) })
    }

    fn reset(&mut self) {
        self.state = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Wheels 1 m and 1.2 m over a 0.4 m track: Δθ = 0.5 rad, an arc of 1.1 m (radius 2.2 m)
    /// whose chord is 2·2.2·sin(0.25) = 1.088577 m, turned 0.25 rad before and after.
    #[test]
    fn wheel_arc() {
        let m = Motion::from_wheels(1.0, 1.2, 0.4);
        assert!((m.rot1 - 0.25).abs() < 1e-12 && (m.rot2 - 0.25).abs() < 1e-12);
        assert!((m.trans - 1.088_577).abs() < 1e-6, "{}", m.trans);
        let p = m.apply(Planar::default());
        // The arc's end: radius 2.2 m about (0, 2.2): (2.2 sin 0.5, 2.2 (1 − cos 0.5)).
        assert!((p.x - 2.2 * 0.5f64.sin()).abs() < 1e-9 && (p.y - 2.2 * (1.0 - 0.5f64.cos())).abs() < 1e-9);
        assert!((p.theta - 0.5).abs() < 1e-12);
    }

    /// Quadrature counts ⌊4·lines⌋ both ways; single-channel counts a line forward at phase 0
    /// and back at phase ½, so 1.2 lines forward then 0.5 back reads 1 (not 0.7 lines' worth),
    /// and 0.3 more back (0.4 lines) reads 0; 1 more back (−0.6 lines, past −½) reads −1.
    #[test]
    fn encoder_counting() {
        let mut q = Encoder::default();
        q.turn(1.2, Counting::Quadrature);
        assert_eq!(q.count, 4);
        q.turn(-0.5, Counting::Quadrature);
        assert_eq!(q.count, 2);
        let mut s = Encoder::default();
        s.turn(1.2, Counting::Single);
        assert_eq!(s.count, 1);
        s.turn(-0.5, Counting::Single);
        assert_eq!(s.count, 1);
        s.turn(-0.3, Counting::Single);
        assert_eq!(s.count, 0);
        s.turn(-1.0, Counting::Single);
        assert_eq!(s.count, -1, "past phase ½ of line −1");
    }

    /// A step straight ahead of 1 m from heading 0 with Σ = 0 and α = (0, 0, 0.01, 0): only the
    /// translation is uncertain, var = 0.01 m²/m · 1 m along x.
    #[test]
    fn covariance_of_a_straight_step() {
        let m = Motion { rot1: 0.0, trans: 1.0, rot2: 0.0 };
        let c = m.propagate(Planar::default(), &[[0.0; 3]; 3], &[0.0, 0.0, 0.01, 0.0]);
        assert!((c[0][0] - 0.01).abs() < 1e-15 && c[1][1].abs() < 1e-15 && c[2][2].abs() < 1e-15, "{c:?}");
        // A turning uncertainty (α1) of 0.01 rad² on δrot1 = 0.1 rad before a 2 m step spreads
        // y by (2 m)²·α1·|δrot1|·cos²(0.1).
        let m = Motion { rot1: 0.1, trans: 2.0, rot2: 0.0 };
        let c = m.propagate(Planar::default(), &[[0.0; 3]; 3], &[0.01, 0.0, 0.0, 0.0]);
        assert!((c[1][1] - 4.0 * 0.001 * 0.1f64.cos().powi(2)).abs() < 1e-12, "{c:?}");
    }

    #[test]
    fn wrap_angles() {
        assert!((wrap(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap(-0.5) + 0.5).abs() < 1e-12);
        assert!((wrap(TAU + 0.25) - 0.25).abs() < 1e-12);
    }
}

/// The scene file's `kind = "odometry"`.
pub const KIND: crate::sensor::plugin::Kind = crate::sensor::plugin::Kind {
    name: "odometry",
    parse: |table, ctx| Ok(Box::new(OdometryConfig::parse(table, ctx)?)),
    keys: &OdometryKeys::TABLE,
    shaders: &[],
};
