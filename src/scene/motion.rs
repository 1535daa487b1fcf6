//! How an `[[object]]` moves: it stands still, follows timed poses (keyframes or a TUM file,
//! interpolated as the rig's trajectory is), or moves at a constant linear and angular
//! velocity from its pose at t = 0, or is driven by a glTF animation. A motion gives the object's world pose and twist at any
//! time, from which its surface points' velocities and the optical flow follow.

use glam::{DQuat, DVec3};

use crate::pose::{Pose, Trajectory, Twist};
use crate::scene::animation::Track;

/// An object's motion.
#[derive(Debug, Clone, PartialEq)]
pub enum Motion {
    /// At one pose always.
    Still(Pose),
    /// Timed poses, interpolated (held before the first and after the last).
    Path(Trajectory),
    /// From `start` at t = 0, moving at `twist` (world frame: the origin's velocity and the
    /// angular velocity about it) for all time.
    Constant {
        /// The pose at t = 0.
        start: Pose,
        /// The constant twist.
        twist: Twist,
    },
    /// A glTF node driven by an animation of its file, looping.
    Animated(std::sync::Arc<Track>),
}

impl Motion {
    /// Whether the object ever moves.
    pub fn moves(&self) -> bool {
        match self {
            Motion::Still(_) => false,
            Motion::Path(t) => t.then != Twist::ZERO || t.keyframes.windows(2).any(|w| w[0].1 != w[1].1),
            Motion::Constant { twist, .. } => *twist != Twist::ZERO,
            Motion::Animated(track) => track.moves(),
        }
    }

    /// What the manifest calls it.
    pub fn kind(&self) -> &'static str {
        match self {
            Motion::Still(_) => "still",
            Motion::Path(_) => "timed poses",
            Motion::Constant { .. } => "constant velocity",
            Motion::Animated(_) => "animation",
        }
    }

    /// The world pose at time `t` (s).
    pub fn pose_at(&self, t: f64) -> Pose {
        match self {
            Motion::Still(p) => *p,
            Motion::Path(tr) => tr.pose_at(t),
            Motion::Constant { start, twist } => {
                let turn = DQuat::from_scaled_axis(twist.angular * t);
                Pose {
                    translation: start.translation + twist.linear * t,
                    rotation: (turn * start.rotation).normalize(),
                }
            }
            Motion::Animated(track) => track.pose_at(t),
        }
    }

    /// The twist at time `t` (s), world frame.
    pub fn twist_at(&self, t: f64) -> Twist {
        match self {
            Motion::Still(_) => Twist::ZERO,
            Motion::Path(tr) => tr.twist_at(t),
            Motion::Constant { twist, .. } => *twist,
            Motion::Animated(track) => track.twist_at(t),
        }
    }

    /// The object's scale at time `t` along its own axes, relative to its triangles' (1 but
    /// for an animated scale).
    pub fn scale_at(&self, t: f64) -> DVec3 {
        match self {
            Motion::Animated(track) => track.scale_at(t),
            _ => DVec3::ONE,
        }
    }

    /// The world velocity at time `t` of the point fixed to the object that is at world `p`:
    /// v + ω × r, plus r's growth under an animated scale.
    pub fn point_velocity(&self, t: f64, p: DVec3) -> DVec3 {
        let pose = self.pose_at(t);
        let v = self.twist_at(t).point_velocity(pose.translation, p);
        match self {
            Motion::Animated(track) => {
                let local = pose.rotation.inverse() * (p - pose.translation);
                v + pose.rotation * (local * track.scale_rate(t) / track.scale_at(t))
            }
            _ => v,
        }
    }

    /// Where the point fixed to the object that is at world `p` at time `t0` is at time `t1`.
    pub fn carry(&self, t0: f64, t1: f64, p: DVec3) -> DVec3 {
        let (a, b) = (self.pose_at(t0), self.pose_at(t1));
        let local = a.inverse().transform_point(p) / self.scale_at(t0) * self.scale_at(t1);
        b.transform_point(local)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A constant twist turns about the object's own origin while it moves: after 2 s at
    /// 1 m/s along x and 90°/s about z, the object is at x = 2, turned 180°; a point 1 m ahead
    /// of it at t = 0 is then 1 m behind; its velocity at t = 0 is v + ω × r = (1, π/2, 0).
    #[test]
    fn constant_motion_turns_about_its_origin() {
        let m = Motion::Constant {
            start: Pose::IDENTITY,
            twist: Twist { linear: DVec3::X, angular: DVec3::Z * std::f64::consts::FRAC_PI_2 },
        };
        let p = m.pose_at(2.0);
        assert!((p.translation - DVec3::new(2.0, 0.0, 0.0)).length() < 1e-12);
        assert!((m.carry(0.0, 2.0, DVec3::X) - DVec3::new(1.0, 0.0, 0.0)).length() < 1e-12);
        let v = m.point_velocity(0.0, DVec3::X);
        assert!((v - DVec3::new(1.0, std::f64::consts::FRAC_PI_2, 0.0)).length() < 1e-12);
        assert!(m.moves() && !Motion::Still(Pose::IDENTITY).moves());
    }
}
