//! Rigid poses (REP 103: x forward, y left, z up), roll/pitch/yaw, and trajectories.

use std::path::Path;

use glam::{DQuat, DVec3, EulerRot};

use crate::error::{Error, Result};

/// The world frame's name (in bags and transforms).
pub const WORLD: &str = "world";
/// The rig's frame's name.
pub const BASE_LINK: &str = "base_link";

/// Largest coordinate accepted in a pose, m: far beyond any scene, well within f32.
pub const MAX_COORDINATE_M: f64 = 1e7;

/// A rigid transform: rotate, then translate. Maps body coordinates to the parent frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Translation, metres.
    pub translation: DVec3,
    /// Rotation (unit quaternion).
    pub rotation: DQuat,
}

impl Default for Pose {
    fn default() -> Self {
        Pose::IDENTITY
    }
}

impl Pose {
    /// The identity pose.
    pub const IDENTITY: Pose = Pose { translation: DVec3::ZERO, rotation: DQuat::IDENTITY };

    /// Pose from a translation (m) and roll, pitch, yaw (rad): R = Rz(yaw)·Ry(pitch)·Rx(roll).
    /// Positive pitch tips the x axis down.
    pub fn from_rpy(translation: [f64; 3], rpy: [f64; 3]) -> Pose {
        Pose {
            translation: DVec3::from(translation),
            rotation: DQuat::from_euler(EulerRot::ZYX, rpy[2], rpy[1], rpy[0]),
        }
    }

    /// Composition: `self ∘ child` (child expressed in self's frame).
    pub fn compose(&self, child: &Pose) -> Pose {
        Pose {
            translation: self.translation + self.rotation * child.translation,
            rotation: (self.rotation * child.rotation).normalize(),
        }
    }

    /// The inverse transform (parent coordinates to body).
    pub fn inverse(&self) -> Pose {
        let r = self.rotation.inverse();
        Pose { translation: -(r * self.translation), rotation: r }
    }

    /// The world directions of a camera's optical axes at this (body) pose, as shader vec4s
    /// (w 0): image right (body −y), image down (body −z), forward (body x).
    pub fn optical_axes(&self) -> [[f32; 4]; 3] {
        [DVec3::NEG_Y, DVec3::NEG_Z, DVec3::X].map(|v| {
            let w = self.rotation * v;
            [w.x as f32, w.y as f32, w.z as f32, 0.0]
        })
    }

    /// Transforms a point from body to parent coordinates.
    pub fn transform_point(&self, p: DVec3) -> DVec3 {
        self.translation + self.rotation * p
    }

    /// Roll, pitch, yaw in radians (inverse of [`Pose::from_rpy`]).
    pub fn rpy(&self) -> [f64; 3] {
        let (yaw, pitch, roll) = self.rotation.to_euler(EulerRot::ZYX);
        [roll, pitch, yaw]
    }

    /// Linear interpolation of position and slerp of rotation, `s` in 0..1.
    pub fn lerp(&self, other: &Pose, s: f64) -> Pose {
        Pose {
            translation: self.translation.lerp(other.translation, s),
            rotation: self.rotation.slerp(other.rotation, s).normalize(),
        }
    }

    /// Quaternion as [x, y, z, w] (TUM / ROS order).
    pub fn quat_xyzw(&self) -> [f64; 4] {
        let q = self.rotation;
        [q.x, q.y, q.z, q.w]
    }
}

/// Velocities of a rigid body, both in the world frame: `linear` of its origin (m/s) and
/// `angular` (rad/s, the axis times the rate).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    /// Velocity of the body's origin, m/s.
    pub linear: DVec3,
    /// Angular velocity, rad/s.
    pub angular: DVec3,
}

impl Twist {
    /// At rest.
    pub const ZERO: Twist = Twist { linear: DVec3::ZERO, angular: DVec3::ZERO };

    /// Velocity of the world point `p` fixed to the body whose origin is at `origin`.
    pub fn point_velocity(&self, origin: DVec3, p: DVec3) -> DVec3 {
        self.linear + self.angular.cross(p - origin)
    }

    /// The twist of a frame mounted at `mount` on a body at `pose` moving with this twist
    /// (same angular velocity; the mount's origin sweeps around the body's).
    pub fn of_mount(&self, pose: &Pose, mount: &Pose) -> Twist {
        let origin = pose.transform_point(mount.translation);
        Twist { linear: self.point_velocity(pose.translation, origin), angular: self.angular }
    }

    /// This twist with both vectors in the frame of a body at `pose` (Rᵀv, Rᵀω).
    pub fn in_frame(&self, pose: &Pose) -> Twist {
        let back = pose.rotation.inverse();
        Twist { linear: back * self.linear, angular: back * self.angular }
    }

    /// For a sensor whose twist in its own frame ([`Twist::in_frame`]) this is, the velocity of
    /// the surface point at sensor-frame position `q` that moves at `surface` (sensor frame;
    /// zero for the static world): the time derivative of `q`, `surface` − (v + ω × q).
    pub fn seen_from(&self, q: DVec3, surface: DVec3) -> DVec3 {
        surface - (self.linear + self.angular.cross(q))
    }
}

/// Timestamped keyframe poses of the rig, interpolated between keyframes, held before the
/// first and, unless it moves on at a twist ([`Trajectory::then`]), after the last.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trajectory {
    /// (time s, pose), strictly increasing in time; empty means the rig stays at the origin.
    pub keyframes: Vec<(f64, Pose)>,
    /// The twist (world frame) the rig keeps after the last keyframe: zero for a trajectory
    /// that ends there; a rig stepped pose by pose ([`Trajectory::step`]) keeps its last
    /// step's, so that a frame's own sweep (a scan, a rolling shutter) sees it move on.
    pub then: Twist,
}

impl Trajectory {
    /// A trajectory through `keyframes` that ends at the last.
    pub fn new(keyframes: Vec<(f64, Pose)>) -> Trajectory {
        Trajectory { keyframes, then: Twist::ZERO }
    }

    /// Adds the pose `pose` at time `t` (after the last keyframe's), the rig moving on from it
    /// at `then`, or (`None`) at the velocities of the step to it (at rest after a first pose).
    /// Errors when `t` is not after the last keyframe.
    pub fn step(&mut self, t: f64, pose: Pose, then: Option<Twist>) -> std::result::Result<(), String> {
        if !t.is_finite() {
            return Err(format!("time {t} is not a finite number of seconds"));
        }
        if let Some(&(last, _)) = self.keyframes.last() {
            if t <= last {
                return Err(format!("time {t} s is not after the last pose's ({last} s)"));
            }
        }
        self.keyframes.push((t, pose));
        let n = self.keyframes.len();
        self.then = then.unwrap_or_else(|| if n < 2 { Twist::ZERO } else { self.twist_at(self.keyframes[n - 2].0) });
        Ok(())
    }

    /// Rig pose at time `t` (s).
    pub fn pose_at(&self, t: f64) -> Pose {
        let k = &self.keyframes;
        match k.len() {
            0 => Pose::IDENTITY,
            _ if t <= k[0].0 => k[0].1,
            n if t == k[n - 1].0 || (t > k[n - 1].0 && self.then == Twist::ZERO) => k[n - 1].1,
            n if t > k[n - 1].0 => {
                let (t0, p0) = k[n - 1];
                let dt = t - t0;
                Pose {
                    translation: p0.translation + self.then.linear * dt,
                    rotation: (DQuat::from_scaled_axis(self.then.angular * dt) * p0.rotation).normalize(),
                }
            }
            _ => {
                let i = k.partition_point(|(kt, _)| *kt <= t);
                let (t0, p0) = k[i - 1];
                let (t1, p1) = k[i];
                p0.lerp(&p1, (t - t0) / (t1 - t0))
            }
        }
    }

    /// Reads a trajectory in TUM format (`t tx ty tz qx qy qz qw` per line, seconds, metres
    /// and a unit quaternion; `#` starts a comment; spaces, tabs or commas separate). Times
    /// must increase strictly; quaternions within 1 % of unit length are normalised.
    pub fn read_tum(path: &Path) -> Result<Trajectory> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::parse_tum(&text).map_err(|m| Error::format(path, m))
    }

    /// Parses TUM text (see [`Trajectory::read_tum`]); the error names the line.
    pub fn parse_tum(text: &str) -> std::result::Result<Trajectory, String> {
        let mut keyframes: Vec<(f64, Pose)> = Vec::new();
        for (n, line) in text.lines().enumerate() {
            let line = line.split('#').next().unwrap_or("");
            let fields: Vec<&str> =
                line.split(|c: char| c.is_whitespace() || c == ',').filter(|f| !f.is_empty()).collect();
            if fields.is_empty() {
                continue;
            }
            let at = format!("line {}", n + 1);
            if fields.len() != 8 {
                return Err(format!("{at}: expected 8 numbers (t tx ty tz qx qy qz qw), found {}", fields.len()));
            }
            let v: Vec<f64> = fields
                .iter()
                .map(|f| f.parse::<f64>().ok().filter(|v| v.is_finite()))
                .collect::<Option<_>>()
                .ok_or_else(|| format!("{at}: every field must be a finite number"))?;
            if let Some((prev, _)) = keyframes.last() {
                if v[0] <= *prev {
                    return Err(format!("{at}: time {} does not increase (previous {prev})", v[0]));
                }
            }
            if v[1..4].iter().any(|c| c.abs() > MAX_COORDINATE_M) {
                return Err(format!("{at}: coordinates must be within ±{} m", MAX_COORDINATE_M));
            }
            let q = DQuat::from_xyzw(v[4], v[5], v[6], v[7]);
            if (q.length() - 1.0).abs() > 0.01 {
                return Err(format!("{at}: the quaternion has length {:.4}; expected a unit quaternion", q.length()));
            }
            keyframes.push((v[0], Pose { translation: DVec3::new(v[1], v[2], v[3]), rotation: q.normalize() }));
        }
        if keyframes.is_empty() {
            return Err("no poses: expected lines of `t tx ty tz qx qy qz qw`".into());
        }
        Ok(Trajectory::new(keyframes))
    }

    /// The rig's twist at time `t` (s): the world-frame velocities of the segment that holds
    /// `t` (a keyframe time belongs to the segment it starts). Interpolation is linear in
    /// position and a slerp in rotation, so each segment moves at a constant linear and angular
    /// velocity; before the first keyframe the rig rests, after the last it keeps
    /// [`Trajectory::then`].
    pub fn twist_at(&self, t: f64) -> Twist {
        let k = &self.keyframes;
        match k.last() {
            Some(&(last, _)) if t >= last => return self.then,
            _ if k.len() < 2 || t < k[0].0 => return Twist::ZERO,
            _ => {}
        }
        let i = k.partition_point(|(kt, _)| *kt <= t);
        let ((t0, p0), (t1, p1)) = (k[i - 1], k[i]);
        let dt = t1 - t0;
        // slerp takes the short way: the relative rotation with a non-negative w.
        let mut rel = p1.rotation * p0.rotation.inverse();
        if rel.w < 0.0 {
            rel = -rel;
        }
        let (axis, angle) = rel.normalize().to_axis_angle();
        Twist { linear: (p1.translation - p0.translation) / dt, angular: axis * (angle / dt) }
    }

    /// Time of the first keyframe (0 when there is none).
    pub fn start(&self) -> f64 {
        self.keyframes.first().map_or(0.0, |k| k.0)
    }

    /// Time from first to last keyframe, s.
    pub fn duration(&self) -> f64 {
        match (self.keyframes.first(), self.keyframes.last()) {
            (Some(a), Some(b)) => b.0 - a.0,
            _ => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    /// Yaw 90° turns body x (forward) into world y; pitch +90° turns x into −z (down).
    #[test]
    fn rpy_convention() {
        let yaw = Pose::from_rpy([0.0; 3], [0.0, 0.0, FRAC_PI_2]);
        assert!((yaw.transform_point(DVec3::X) - DVec3::Y).length() < 1e-12);
        let pitch = Pose::from_rpy([0.0; 3], [0.0, FRAC_PI_2, 0.0]);
        assert!((pitch.transform_point(DVec3::X) - DVec3::NEG_Z).length() < 1e-12);
        let roll = Pose::from_rpy([0.0; 3], [FRAC_PI_2, 0.0, 0.0]);
        assert!((roll.transform_point(DVec3::Y) - DVec3::Z).length() < 1e-12);
        let p = Pose::from_rpy([1.0, 2.0, 3.0], [0.1, -0.2, 0.3]);
        let rpy = p.rpy();
        assert!((rpy[0] - 0.1).abs() < 1e-12 && (rpy[1] + 0.2).abs() < 1e-12 && (rpy[2] - 0.3).abs() < 1e-12);
    }

    /// Halfway between (0,0,0, yaw 0) at t=0 and (2,0,0, yaw 90°) at t=2: (1,0,0), yaw 45°.
    #[test]
    fn trajectory_interpolates_and_clamps() {
        let tr =
            Trajectory::new(vec![(0.0, Pose::IDENTITY), (2.0, Pose::from_rpy([2.0, 0.0, 0.0], [0.0, 0.0, FRAC_PI_2]))]);
        let mid = tr.pose_at(1.0);
        assert!((mid.translation - DVec3::new(1.0, 0.0, 0.0)).length() < 1e-12);
        assert!((mid.rpy()[2] - FRAC_PI_2 / 2.0).abs() < 1e-12);
        assert_eq!(tr.pose_at(-1.0), tr.keyframes[0].1);
        assert_eq!(tr.pose_at(5.0), tr.keyframes[1].1);
    }

    /// A path stepped pose by pose goes through each pose exactly at its time and, after the
    /// last, moves on at the last step's twist (or the one given): from yaw 0.3 at (1, 2) to
    /// yaw 0.5 at (1.5, 2) in 0.5 s is 1 m/s along x and 0.4 rad/s about z.
    #[test]
    fn a_stepped_path_moves_on_at_its_last_twist() {
        let mut tr = Trajectory::default();
        let a = Pose::from_rpy([1.0, 2.0, 0.0], [0.0, 0.0, 0.3]);
        tr.step(0.0, a, None).unwrap();
        assert_eq!((tr.then, tr.pose_at(0.5)), (Twist::ZERO, a), "one pose: at rest");
        let b = Pose::from_rpy([1.5, 2.0, 0.0], [0.0, 0.0, 0.5]);
        tr.step(0.5, b, None).unwrap();
        assert_eq!(tr.pose_at(0.5), b);
        let later = tr.pose_at(1.0);
        assert!((later.translation - DVec3::new(2.0, 2.0, 0.0)).length() < 1e-12);
        assert!((later.rpy()[2] - 0.7).abs() < 1e-12);
        assert!((tr.then.linear - DVec3::X).length() < 1e-12 && (tr.then.angular.z - 0.4).abs() < 1e-12);
        assert_eq!(tr.twist_at(0.7), tr.then);
        assert!(tr.step(0.5, b, None).unwrap_err().contains("not after"));
        assert!(tr.step(f64::NAN, b, None).is_err());
        let up = Twist { linear: DVec3::Y, angular: DVec3::ZERO };
        tr.step(1.0, b, Some(up)).unwrap();
        assert!((tr.pose_at(2.0).translation - (b.translation + DVec3::Y)).length() < 1e-12);
    }

    /// The twist is the derivative of the pose: a static point's sensor-frame position, moved
    /// by a small step of the trajectory (central differences), changes at the relative
    /// velocity; a 90° turn in 2 s is π/4 rad/s about z.
    #[test]
    fn twist_is_the_derivative_of_the_pose() {
        let tr = Trajectory::new(vec![
            (0.0, Pose::IDENTITY),
            (2.0, Pose::from_rpy([2.0, 1.0, 0.5], [0.1, -0.2, FRAC_PI_2])),
            (3.0, Pose::from_rpy([2.0, 3.0, 0.5], [0.0, 0.0, 3.0])),
        ]);
        let w = tr.twist_at(1.0);
        assert!((w.linear - DVec3::new(1.0, 0.5, 0.25)).length() < 1e-12);
        let z = Trajectory::new(vec![(0.0, Pose::IDENTITY), (2.0, Pose::from_rpy([0.0; 3], [0.0, 0.0, FRAC_PI_2]))]);
        assert!((z.twist_at(0.5).angular - DVec3::new(0.0, 0.0, FRAC_PI_2 / 2.0)).length() < 1e-12);
        assert_eq!(z.twist_at(2.0), Twist::ZERO, "at rest after the last keyframe");
        let mount = Pose::from_rpy([0.3, -0.1, 0.8], [0.0, 0.2, 0.4]);
        let p = DVec3::new(4.0, -2.0, 1.5);
        for t in [0.3, 1.7, 2.4] {
            let at = |t: f64| tr.pose_at(t).compose(&mount);
            let h = 1e-6;
            let q = |t: f64| at(t).inverse().transform_point(p);
            let numeric = (q(t + h) - q(t - h)) / (2.0 * h);
            let twist = tr.twist_at(t).of_mount(&tr.pose_at(t), &mount);
            let analytic = twist.in_frame(&at(t)).seen_from(q(t), DVec3::ZERO);
            assert!((numeric - analytic).length() < 1e-6, "t {t}: {numeric} vs {analytic}");
        }
    }
}
