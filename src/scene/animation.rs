//! glTF animations driving nodes (glTF 2.0 §3.11): each animated node's translation, rotation
//! and scale sampled from its channels (`STEP`, `LINEAR` with spherical interpolation of the
//! rotation, `CUBICSPLINE` with the file's in and out tangents), looping over the animation's
//! length, and the node's world transform at any time through its chain of ancestors. A mesh
//! node whose world transform the animation moves becomes a moving instance whose motion is
//! its [`Track`]: a pose and a scale along the node's axes (a transform that shears cannot be
//! an instance's, and is refused). Sampling runs in f64, so that the velocities derived from
//! it are clean.

use glam::{DMat4, DQuat, DVec3, DVec4};

use crate::pose::{Pose, Twist};

/// How a channel interpolates between its keyframes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interpolation {
    /// The value of the keyframe at or before the time.
    Step,
    /// Linear (translation, scale) or spherical linear (rotation).
    Linear,
    /// Cubic Hermite with the file's tangents; values are (in-tangent, value, out-tangent).
    CubicSpline,
}

/// One animated property of a node: keyframe times (s, increasing) and values.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel<T> {
    /// Keyframe times, s.
    pub times: Vec<f64>,
    /// One value per time, or three (in-tangent, value, out-tangent) for `CubicSpline`.
    pub values: Vec<T>,
    /// The interpolation.
    pub interpolation: Interpolation,
}

/// A value a channel can animate.
pub trait Animatable: Copy {
    /// Linear interpolation at `s` in 0..1 (spherical for rotations).
    fn lerp(a: Self, b: Self, s: f64) -> Self;
    /// Cubic Hermite from `v0` (out-tangent `b0`) to `v1` (in-tangent `a1`) at `s`, over `dt` s.
    fn hermite(v0: Self, b0: Self, v1: Self, a1: Self, s: f64, dt: f64) -> Self;
}

/// The Hermite basis (glTF 2.0 Appendix C) at `s`.
fn basis(s: f64) -> [f64; 4] {
    let (s2, s3) = (s * s, s * s * s);
    [2.0 * s3 - 3.0 * s2 + 1.0, s3 - 2.0 * s2 + s, -2.0 * s3 + 3.0 * s2, s3 - s2]
}

impl Animatable for DVec3 {
    fn lerp(a: Self, b: Self, s: f64) -> Self {
        a.lerp(b, s)
    }

    fn hermite(v0: Self, b0: Self, v1: Self, a1: Self, s: f64, dt: f64) -> Self {
        let [h0, h1, h2, h3] = basis(s);
        v0 * h0 + b0 * (h1 * dt) + v1 * h2 + a1 * (h3 * dt)
    }
}

impl Animatable for DQuat {
    fn lerp(a: Self, b: Self, s: f64) -> Self {
        a.slerp(b, s)
    }

    fn hermite(v0: Self, b0: Self, v1: Self, a1: Self, s: f64, dt: f64) -> Self {
        let [h0, h1, h2, h3] = basis(s);
        let v = |q: DQuat| DVec4::from(q);
        let q = v(v0) * h0 + v(b0) * (h1 * dt) + v(v1) * h2 + v(a1) * (h3 * dt);
        DQuat::from_vec4(q).normalize()
    }
}

impl<T: Animatable> Channel<T> {
    /// The value at time `t` (s): the first value before the first keyframe, the last after
    /// the last.
    pub fn sample(&self, t: f64) -> T {
        let cubic = self.interpolation == Interpolation::CubicSpline;
        let value = |k: usize| if cubic { self.values[3 * k + 1] } else { self.values[k] };
        let n = self.times.len();
        if n == 1 || t <= self.times[0] {
            return value(0);
        }
        if t >= self.times[n - 1] {
            return value(n - 1);
        }
        let k = self.times.partition_point(|&x| x <= t) - 1;
        let dt = self.times[k + 1] - self.times[k];
        let s = (t - self.times[k]) / dt;
        match self.interpolation {
            Interpolation::Step => value(k),
            Interpolation::Linear => T::lerp(value(k), value(k + 1), s),
            Interpolation::CubicSpline => T::hermite(
                self.values[3 * k + 1],
                self.values[3 * k + 2],
                self.values[3 * k + 4],
                self.values[3 * k + 3],
                s,
                dt,
            ),
        }
    }

    /// Whether it ever changes its value (a cubic one may between equal keyframe values).
    fn varies(&self) -> bool
    where
        T: PartialEq,
    {
        let v0 = self.sample(self.times[0]);
        let cubic = self.interpolation == Interpolation::CubicSpline;
        let mids = self.times.windows(2).map(|w| 0.5 * (w[0] + w[1])).filter(|_| cubic);
        self.times.iter().copied().chain(mids).any(|t| self.sample(t) != v0)
    }
}

/// A node's own transform: at rest, and the channels of the animation that target it.
#[derive(Debug, Clone, PartialEq)]
pub struct Level {
    /// Translation at rest.
    pub translation: DVec3,
    /// Rotation at rest.
    pub rotation: DQuat,
    /// Scale at rest.
    pub scale: DVec3,
    /// The node's transform as a matrix, when the file gives one (such a node is never
    /// animated: glTF animates TRS nodes only).
    pub matrix: Option<DMat4>,
    /// Animated translation.
    pub translation_channel: Option<Channel<DVec3>>,
    /// Animated rotation.
    pub rotation_channel: Option<Channel<DQuat>>,
    /// Animated scale.
    pub scale_channel: Option<Channel<DVec3>>,
}

impl Level {
    /// A node at rest with no channel.
    pub fn rest(translation: DVec3, rotation: DQuat, scale: DVec3) -> Level {
        Level {
            translation,
            rotation,
            scale,
            matrix: None,
            translation_channel: None,
            rotation_channel: None,
            scale_channel: None,
        }
    }

    /// The node's transform relative to its parent at animation time `t`.
    fn at(&self, t: f64) -> DMat4 {
        if let Some(m) = self.matrix {
            return m;
        }
        let tr = self.translation_channel.as_ref().map_or(self.translation, |c| c.sample(t));
        let r = self.rotation_channel.as_ref().map_or(self.rotation, |c| c.sample(t).normalize());
        let s = self.scale_channel.as_ref().map_or(self.scale, |c| c.sample(t));
        DMat4::from_scale_rotation_translation(s, r, tr)
    }

    /// Whether an animation channel targets it.
    pub fn animated(&self) -> bool {
        self.translation_channel.is_some() || self.rotation_channel.is_some() || self.scale_channel.is_some()
    }

    /// Every keyframe time of its channels.
    fn times(&self) -> impl Iterator<Item = f64> + '_ {
        let t = self.translation_channel.iter().flat_map(|c| c.times.iter());
        let r = self.rotation_channel.iter().flat_map(|c| c.times.iter());
        let s = self.scale_channel.iter().flat_map(|c| c.times.iter());
        t.chain(r).chain(s).copied()
    }
}

/// An animated node's world motion: the chain of node transforms from a root of the file to
/// the node, the animation's length (it loops), and the placement of the file in the world.
/// The node's frame in the world is the rigid part of the placed chain; its scale at t = 0 is
/// in the instance's triangles, and its scale relative to that ([`Track::scale_at`]) scales
/// the instance over time.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    /// The file's name of the animation.
    pub animation: String,
    /// The node's label, for messages.
    pub node: String,
    /// Root first, the node last.
    pub levels: Vec<Level>,
    /// Length of the animation, s (its last keyframe time).
    pub duration: f64,
    /// File frame to world (the entry's placement and up axis).
    pub to_world: DMat4,
}

/// Time step of the velocity's central difference, s.
const DIFF_S: f64 = 1e-4;

impl Track {
    /// Animation time of scene time `t`: the animation loops from t = 0.
    fn looped(&self, t: f64) -> f64 {
        if self.duration > 0.0 {
            t.rem_euclid(self.duration)
        } else {
            0.0
        }
    }

    /// The node's placed world matrix at animation time `ta` (s, not looped).
    fn matrix(&self, ta: f64) -> DMat4 {
        self.levels.iter().fold(self.to_world, |m, l| m * l.at(ta))
    }

    /// The node's world pose at animation time `ta` and the scale it carries.
    fn pose_scale(&self, ta: f64) -> (Pose, DVec3) {
        let (s, r, t) = self.matrix(ta).to_scale_rotation_translation();
        (Pose { translation: t, rotation: r.normalize() }, s)
    }

    /// The node's world pose at scene time `t` (s).
    pub fn pose_at(&self, t: f64) -> Pose {
        self.pose_scale(self.looped(t)).0
    }

    /// The node's scale at t = 0 (its frame's, in the world): what its instance's triangles
    /// carry.
    pub fn scale(&self) -> DVec3 {
        self.pose_scale(0.0).1
    }

    /// The node's scale at scene time `t` relative to its scale at t = 0 (per axis of its
    /// frame): what its instance is scaled by then.
    pub fn scale_at(&self, t: f64) -> DVec3 {
        self.pose_scale(self.looped(t)).1 / self.scale()
    }

    /// The rate of change of [`Track::scale_at`] at `t`, per second.
    pub fn scale_rate(&self, t: f64) -> DVec3 {
        let ta = self.looped(t);
        let (a, b) = ((ta - DIFF_S).max(0.0), (ta + DIFF_S).min(self.duration.max(0.0)));
        if b <= a {
            return DVec3::ZERO;
        }
        (self.pose_scale(b).1 - self.pose_scale(a).1) / self.scale() / (b - a)
    }

    /// Its twist at scene time `t` (world frame: the origin's velocity and the angular
    /// velocity), by a central difference of the sampled poses within the loop.
    pub fn twist_at(&self, t: f64) -> Twist {
        let ta = self.looped(t);
        let (a, b) = ((ta - DIFF_S).max(0.0), (ta + DIFF_S).min(self.duration.max(0.0)));
        if b <= a {
            return Twist::ZERO;
        }
        let (pa, pb) = (self.pose_scale(a).0, self.pose_scale(b).0);
        let turn = pb.rotation * pa.rotation.inverse();
        let turn = if turn.w < 0.0 { -turn } else { turn };
        Twist { linear: (pb.translation - pa.translation) / (b - a), angular: turn.to_scaled_axis() / (b - a) }
    }

    /// Whether the node ever moves.
    pub fn moves(&self) -> bool {
        self.duration > 0.0
            && self.levels.iter().any(|l| {
                l.translation_channel.as_ref().is_some_and(Channel::varies)
                    || l.rotation_channel.as_ref().is_some_and(Channel::varies)
                    || l.scale_channel.as_ref().is_some_and(Channel::varies)
            })
    }

    /// Checks that the node's placed transform is a translation, a rotation and a scale along
    /// its own axes at every keyframe time and between them (a non-uniform scale under a
    /// turning parent shears, which an instance cannot), to 1e-5 of its size. Returns the
    /// first time it is not.
    pub fn check_affine(&self) -> std::result::Result<(), f64> {
        let mut times: Vec<f64> = self.levels.iter().flat_map(Level::times).collect();
        times.push(0.0);
        times.sort_by(f64::total_cmp);
        let mids: Vec<f64> = times.windows(2).map(|w| 0.5 * (w[0] + w[1])).collect();
        for t in times.into_iter().chain(mids) {
            let m = self.matrix(t);
            let (s, r, tr) = m.to_scale_rotation_translation();
            let back = DMat4::from_scale_rotation_translation(s, r, tr);
            let size = s.abs().max_element().max(1e-9);
            let off = (0..4).map(|c| (m.col(c) - back.col(c)).abs().max_element()).fold(0.0, f64::max);
            if off > 1e-5 * size.max(1.0) {
                return Err(t);
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn channel<T>(times: &[f64], values: Vec<T>, interpolation: Interpolation) -> Channel<T> {
        Channel { times: times.to_vec(), values, interpolation }
    }

    /// The three interpolations against values worked out by hand.
    #[test]
    fn channels_interpolate_as_gltf_defines() {
        let x = |v: f64| DVec3::new(v, 0.0, 0.0);
        let step = channel(&[0.0, 1.0, 2.0], vec![x(0.0), x(4.0), x(6.0)], Interpolation::Step);
        assert_eq!(step.sample(0.99), x(0.0));
        assert_eq!(step.sample(1.5), x(4.0));
        assert_eq!(step.sample(5.0), x(6.0));
        let linear = channel(&[0.0, 1.0, 2.0], vec![x(0.0), x(4.0), x(6.0)], Interpolation::Linear);
        assert!((linear.sample(0.25) - x(1.0)).length() < 1e-12);
        assert!((linear.sample(1.5) - x(5.0)).length() < 1e-12);
        assert_eq!(linear.sample(-1.0), x(0.0));
        // Cubic: from 0 (out-tangent 0) to 1 (in-tangent 0) over 2 s is the smoothstep
        // 3s² − 2s³: 0.5 at the middle, 0.15625 at a quarter.
        let zero = x(0.0);
        let cubic = channel(&[0.0, 2.0], vec![zero, x(0.0), zero, zero, x(1.0), zero], Interpolation::CubicSpline);
        assert!((cubic.sample(1.0) - x(0.5)).length() < 1e-12);
        assert!((cubic.sample(0.5) - x(0.15625)).length() < 1e-12);
        // With tangents 1 m/s at both ends the cubic is the straight line x = t/2·… : the
        // Hermite of (0, 0.5 m/s) to (1, 0.5 m/s) over 2 s is linear.
        let half = x(0.5);
        let line = channel(&[0.0, 2.0], vec![half, x(0.0), half, half, x(1.0), half], Interpolation::CubicSpline);
        assert!((line.sample(0.5) - x(0.25)).length() < 1e-12);
        // Rotation: a quarter turn about z, slerped half way, is an eighth.
        let q = channel(
            &[0.0, 1.0],
            vec![DQuat::IDENTITY, DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2)],
            Interpolation::Linear,
        );
        let half_way = q.sample(0.5);
        assert!(half_way.angle_between(DQuat::from_rotation_z(std::f64::consts::FRAC_PI_4)) < 1e-12);
    }

    /// A node turning about z at 90°/s under a parent 2 m along x, looping every 4 s: its
    /// pose and twist follow, and the loop restarts it.
    #[test]
    fn a_track_composes_its_chain_and_loops() {
        let rest = |t: DVec3| Level::rest(t, DQuat::IDENTITY, DVec3::ONE);
        let mut spin = rest(DVec3::ZERO);
        let quarter = |k: f64| DQuat::from_rotation_z(k * std::f64::consts::FRAC_PI_2);
        spin.rotation_channel = Some(channel(
            &[0.0, 1.0, 2.0, 3.0, 4.0],
            (0..5).map(|k| quarter(k as f64)).collect(),
            Interpolation::Linear,
        ));
        let track = Track {
            animation: "spin".into(),
            node: "node 1".into(),
            levels: vec![rest(DVec3::new(2.0, 0.0, 0.0)), spin],
            duration: 4.0,
            to_world: DMat4::IDENTITY,
        };
        assert!(track.moves() && track.check_affine().is_ok());
        let p = track.pose_at(1.5);
        assert!((p.translation - DVec3::new(2.0, 0.0, 0.0)).length() < 1e-12);
        assert!(p.rotation.angle_between(quarter(1.5)) < 1e-9);
        assert!(track.pose_at(5.5).rotation.angle_between(quarter(1.5)) < 1e-9, "loops");
        let w = track.twist_at(1.5);
        assert!((w.angular - DVec3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2)).length() < 1e-6, "{w:?}");
        assert!(w.linear.length() < 1e-9);
    }
}
