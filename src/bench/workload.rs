//! The benchmark's workloads and its timer: the camera and HDL-64E ray sets every cast figure
//! is measured on, and the best-of timing.

use std::time::Instant;

use glam::DVec3;

use crate::cast::Caster;
use crate::engine::{Engine, SceneBuffers};
use crate::error::Result;
use crate::layout::GpuRay;
use crate::pose::Pose;

/// Rays of a distortion-free 640×480, 90° camera at `pose` (optical frame → world).
pub fn camera_rays(pose: &Pose, width: u32, height: u32, hfov_deg: f64) -> Vec<GpuRay> {
    let f = width as f64 / 2.0 / (hfov_deg.to_radians() / 2.0).tan();
    let o = pose.translation.as_vec3().into();
    (0..height)
        .flat_map(|y| (0..width).map(move |x| (x, y)))
        .map(|(x, y)| {
            let xo = (x as f64 + 0.5 - width as f64 / 2.0) / f;
            let yo = (y as f64 + 0.5 - height as f64 / 2.0) / f;
            let d = pose.rotation * DVec3::new(1.0, -xo, -yo).normalize();
            GpuRay::new(o, d.as_vec3().into(), 0.0, f32::INFINITY)
        })
        .collect()
}

/// Rays of an HDL-64E-like scan at `origin`: 64 lasers from +2° to −24.9° elevation, 2048
/// azimuth steps over 360°, 120 m.
pub fn hdl64_rays(origin: DVec3) -> Vec<GpuRay> {
    let o = origin.as_vec3().into();
    (0..2048)
        .flat_map(|a| (0..64).map(move |l| (a, l)))
        .map(|(a, l)| {
            let az = a as f64 / 2048.0 * std::f64::consts::TAU;
            let el = (2.0 - 26.9 * l as f64 / 63.0).to_radians();
            let d = DVec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
            GpuRay::new(o, d.as_vec3().into(), 0.0, 120.0)
        })
        .collect()
}

/// `a` and `b` timed in turn `repeat` times after one warm-up call each, so that both see the
/// machine at the same speed: the best time of each, and the median of the pairs' ratios of
/// `b`'s time to `a`'s.
pub fn paired<T, U>(
    repeat: u32,
    mut a: impl FnMut() -> Result<T>,
    mut b: impl FnMut() -> Result<U>,
) -> Result<(f64, f64, f64)> {
    a()?;
    b()?;
    let (mut best_a, mut best_b, mut ratios) = (f64::INFINITY, f64::INFINITY, Vec::new());
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        a()?;
        let ta = t.elapsed().as_secs_f64();
        let t = Instant::now();
        b()?;
        let tb = t.elapsed().as_secs_f64();
        best_a = best_a.min(ta);
        best_b = best_b.min(tb);
        ratios.push(tb / ta);
    }
    ratios.sort_by(f64::total_cmp);
    Ok((best_a, best_b, ratios[ratios.len() / 2]))
}

/// Best of `repeat` timings of `f`, after one warm-up call; returns (seconds, last result).
pub fn best_of<T>(repeat: u32, mut f: impl FnMut() -> Result<T>) -> Result<(f64, T)> {
    let mut out = f()?;
    let mut best = f64::INFINITY;
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        out = f()?;
        best = best.min(t.elapsed().as_secs_f64());
    }
    Ok((best, out))
}

/// A rig standing at one pose, for timing one sensor: the scene's buffers on one engine, a
/// trajectory that holds the pose, the frame context.
pub struct Still<'a> {
    /// The engine its sensors run on.
    pub engine: Engine<'a>,
    scene: SceneBuffers,
    trajectory: crate::pose::Trajectory,
    pose: Pose,
}

impl<'a> Still<'a> {
    pub fn new(engine: Engine<'a>, scene: &crate::scene::Scene, pose: Pose) -> Self {
        let trajectory = crate::pose::Trajectory::new(vec![(0.0, pose)]);
        Still { engine, scene: SceneBuffers::new(&engine, scene), trajectory, pose }
    }

    /// Frame 0 of a sensor at the pose (as its world pose, and as the rig pose with an identity
    /// mount), seed 1.
    pub fn ctx<'b>(&'b self, caster: &'b Caster) -> crate::sensor::plugin::FrameCtx<'b> {
        crate::sensor::plugin::FrameCtx {
            previews: true,
            engine: self.engine,
            caster,
            scene: &self.scene,
            frame: 0,
            time_s: 0.0,
            frame_period_s: 0.1,
            pose: self.pose,
            trajectory: &self.trajectory,
            mount: Pose::IDENTITY,
            seed: 1,
            sensor_index: 0,
            name: "bench",
            bag: false,
            ground_truth: true,
            earlier: &[],
            give: false,
        }
    }

    /// As [`Still::ctx`], for a range sensor asked for its readings (as when a later sensor of
    /// the rig uses them).
    pub fn giving_ctx<'b>(&'b self, caster: &'b Caster) -> crate::sensor::plugin::FrameCtx<'b> {
        crate::sensor::plugin::FrameCtx { give: true, ..self.ctx(caster) }
    }
}
