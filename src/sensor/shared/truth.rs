//! Ground truth of what a sensor saw: the class and instance of the surface a ray hit (from
//! the triangle, `Hit.prim`), that surface point's velocity relative to the sensor (from the
//! rig's trajectory: the world stands still, so a point moves against the sensor as the sensor
//! moves, and an `[[object]]`'s points move with it too), and for images the optical flow to
//! the next frame (where each pixel's world point, carried by its object's motion, images
//! then). Every sensor labels its readings through this one place.

use glam::{DMat3, DVec3};
use rayon::prelude::*;

use crate::pose::{Pose, Trajectory, Twist};
use crate::product::intrinsics::optical;
use crate::product::Intrinsics;
use crate::scene::class;
use crate::scene::motion::Motion;
use crate::sensor::plugin::FrameCtx;

/// The truth of one frame of one sensor.
pub struct Truth<'a> {
    labels: &'a [u32],
    motions: &'a [Motion],
    trajectory: &'a Trajectory,
    mount: Pose,
    t0: f64,
    period: f64,
}

/// An image's motion per pixel: the velocity of its world point relative to the camera
/// (optical frame, m/s; 3 values a pixel) and the optical flow to the next frame (px; 2 a
/// pixel); NaN where the pixel sees nothing or the point leaves the front of the camera.
#[derive(Debug, Clone, Default)]
pub struct ImageMotion {
    /// vx, vy, vz per pixel, optical frame, m/s.
    pub velocity: Vec<f32>,
    /// du, dv per pixel, px.
    pub flow: Vec<f32>,
}

/// Where a sensor is at one instant and how it moves.
#[derive(Debug, Clone, Copy)]
pub struct SensorMotion {
    /// The sensor's world pose.
    pub pose: Pose,
    /// Its twist (world frame).
    pub twist: Twist,
    /// The twist in the sensor's own frame (Rᵀv, Rᵀω), for the static world's velocities.
    body: Twist,
}

impl SensorMotion {
    fn new(pose: Pose, twist: Twist) -> SensorMotion {
        let back = pose.rotation.inverse();
        SensorMotion { pose, twist, body: Twist { linear: back * twist.linear, angular: back * twist.angular } }
    }
}

impl<'a> Truth<'a> {
    /// The truth of `ctx`'s frame.
    pub fn of(ctx: &FrameCtx<'a>) -> Truth<'a> {
        Truth {
            labels: &ctx.scene.prim_label,
            motions: &ctx.scene.motions,
            trajectory: ctx.trajectory,
            mount: ctx.mount,
            t0: ctx.time_s,
            period: ctx.frame_period_s,
        }
    }

    /// The (class, instance) of triangle `prim`; (0, 0) for a miss.
    pub fn label(&self, prim: u32) -> (u16, u16) {
        class::unpack(self.labels.get(prim as usize).copied().unwrap_or(0))
    }

    /// The sensor's pose and twist `dt` s after the frame's time.
    pub fn sensor(&self, dt: f64) -> SensorMotion {
        let t = self.t0 + dt;
        let rig = self.trajectory.pose_at(t);
        SensorMotion::new(rig.compose(&self.mount), self.trajectory.twist_at(t).of_mount(&rig, &self.mount))
    }

    /// The motion of instance `instance` (`None` for 0, no surface, and for one that stands
    /// still).
    fn moving(&self, instance: u16) -> Option<&Motion> {
        let m = self.motions.get((instance as usize).checked_sub(1)?)?;
        m.moves().then_some(m)
    }

    /// The velocity, in the sensor's frame, of the surface point at sensor-frame position `q`
    /// on instance `instance`, for the sensor at `at`: the static world moves against the
    /// sensor, and a moving object's point moves with it too (objects are placed at the frame's
    /// time, and move at their velocity then).
    pub fn velocity(&self, at: &SensorMotion, q: DVec3, instance: u16) -> DVec3 {
        // Twist::relative_velocity in the sensor frame: Rᵀ v_surface − (v + ω × q).
        let own = -(at.body.linear + at.body.angular.cross(q));
        match self.moving(instance) {
            None => own,
            Some(m) => {
                let p = at.pose.transform_point(q);
                own + at.pose.rotation.inverse() * m.point_velocity(self.t0, p)
            }
        }
    }

    /// Where the world point `p` of instance `instance` seen at the frame's time is `dt` s
    /// later (it stays unless its instance moves).
    fn carried(&self, instance: u16, p: DVec3, dt: f64) -> DVec3 {
        match self.moving(instance) {
            None => p,
            Some(m) => m.carry(self.t0, self.t0 + dt, p),
        }
    }

    /// The motion of a pinhole image `k` taken at the frame's time: `seen(i)` is the world
    /// point pixel `i` (row-major) sees and its instance, `None` for none.
    pub fn image_motion(&self, k: &Intrinsics, seen: impl Fn(usize) -> Option<(DVec3, u16)> + Sync) -> ImageMotion {
        let at = self.sensor(0.0);
        let next = self.sensor(self.period).pose.inverse();
        let to_optical = DMat3::from_quat(optical().rotation.inverse());
        let to_body = DMat3::from_quat(at.pose.rotation.inverse());
        let (origin, width) = (at.pose.translation, k.width as usize);
        let n = width * k.height as usize;
        let mut motion = ImageMotion { velocity: vec![f32::NAN; 3 * n], flow: vec![f32::NAN; 2 * n] };
        let rows = motion.velocity.par_chunks_mut(3 * width).zip(motion.flow.par_chunks_mut(2 * width));
        rows.enumerate().for_each(|(y, (velocity, flow))| {
            for x in 0..width {
                let Some((p, instance)) = seen(y * width + x) else { continue };
                let q = to_body * (p - origin);
                let v = to_optical * self.velocity(&at, q, instance);
                velocity[3 * x..3 * x + 3].copy_from_slice(&v.as_vec3().to_array());
                let later = self.carried(instance, p, self.period);
                if let Some([u, w]) = k.project(to_optical * next.transform_point(later)) {
                    flow[2 * x] = (u - (x as f64 + 0.5)) as f32;
                    flow[2 * x + 1] = (w - (y as f64 + 0.5)) as f32;
                }
            }
        });
        motion
    }
}

/// The component of `velocity` along the line of sight to `q` (positive receding), 0 at the
/// sensor's origin.
pub fn radial(velocity: DVec3, q: DVec3) -> f64 {
    let r = q.length();
    if r > 0.0 {
        velocity.dot(q) / r
    } else {
        0.0
    }
}
