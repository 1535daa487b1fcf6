//! Ground truth of what a sensor saw: the class and instance of the surface a ray hit (from
//! the triangle, `Hit.prim`), that surface point's velocity relative to the sensor (from the
//! rig's trajectory: the world stands still, so a point moves against the sensor as the sensor
//! moves, and an `[[object]]`'s points move with it too), and for images the optical flow to
//! the next frame (where each pixel's world point, carried by its object's motion, images
//! then). Every sensor labels its readings through this one place.

use glam::{DMat3, DVec3};
use rayon::prelude::*;

use crate::engine::SceneBuffers;
use crate::pose::{Pose, Trajectory, Twist};
use crate::product::intrinsics::optical;
use crate::product::table::{Column, Header, Table};
use crate::product::Intrinsics;
use crate::scene::class;
use crate::scene::motion::Motion;
use crate::sensor::plugin::FrameCtx;

/// The truth of one frame of one sensor.
pub struct Truth<'a> {
    scene: &'a SceneBuffers,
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
    /// The scene time, s.
    pub time: f64,
    /// The sensor's world pose.
    pub pose: Pose,
    /// Its twist in its own frame (Rᵀv, Rᵀω).
    body: Twist,
}

impl SensorMotion {
    fn new(time: f64, pose: Pose, twist: Twist) -> SensorMotion {
        SensorMotion { time, pose, body: twist.in_frame(&pose) }
    }
}

impl<'a> Truth<'a> {
    /// The truth of `ctx`'s frame.
    pub fn of(ctx: &FrameCtx<'a>) -> Truth<'a> {
        Truth {
            scene: ctx.scene,
            trajectory: ctx.trajectory,
            mount: ctx.mount,
            t0: ctx.time_s,
            period: ctx.frame_period_s,
        }
    }

    /// The (class, instance) of triangle `prim`; (0, 0) for a miss.
    pub fn label(&self, prim: u32) -> (u16, u16) {
        class::unpack(self.scene.label(prim))
    }

    /// The sensor's pose and twist `dt` s after the frame's time.
    pub fn sensor(&self, dt: f64) -> SensorMotion {
        let t = self.t0 + dt;
        let rig = self.trajectory.pose_at(t);
        SensorMotion::new(t, rig.compose(&self.mount), self.trajectory.twist_at(t).of_mount(&rig, &self.mount))
    }

    /// The motion of instance `instance` (`None` for 0, no surface, and for one that stands
    /// still).
    fn moving(&self, instance: u16) -> Option<&Motion> {
        let m = self.scene.motions.get((instance as usize).checked_sub(1)?)?;
        m.moves().then_some(m)
    }

    /// The velocity, in the sensor's frame, of the surface point at sensor-frame position `q`
    /// on instance `instance`, for the sensor at `at` (both at `at.time`): the static world
    /// moves against the sensor, and a moving object's point moves with it too.
    pub fn velocity(&self, at: &SensorMotion, q: DVec3, instance: u16) -> DVec3 {
        let surface = match self.moving(instance) {
            None => DVec3::ZERO,
            Some(m) => at.pose.rotation.inverse() * m.point_velocity(at.time, at.pose.transform_point(q)),
        };
        at.body.seen_from(q, surface)
    }

    /// Where the world point `p` of instance `instance` seen `from` s after the frame's time
    /// is a frame period later (it stays unless its instance moves).
    fn carried(&self, instance: u16, p: DVec3, from: f64) -> DVec3 {
        match self.moving(instance) {
            None => p,
            Some(m) => m.carry(self.t0 + from, self.t0 + from + self.period, p),
        }
    }

    /// The motion of a pinhole image `k` whose row `y` is exposed `row_dt(y)` s after the
    /// frame's time (0 for all rows: a global shutter): `seen(i)` is the point pixel `i`
    /// (row-major) sees, in the optical frame of the camera at its row's exposure, and its
    /// instance; `None` for none. The flow is where the point images from the camera one frame
    /// period after its row's exposure.
    ///
    /// The static world, most of an image, is worked out in the camera's frame with one
    /// matrix per row: the velocity is −(v + ω × q) and the point a period later M·q + t, with
    /// the camera's twist and its motion over the period in the optical frame. A point of a
    /// moving instance goes through the world, where its instance carries it.
    pub fn image_motion(
        &self,
        k: &Intrinsics,
        row_dt: impl Fn(usize) -> f64 + Sync,
        seen: impl Fn(usize) -> Option<(DVec3, u16)> + Sync,
    ) -> ImageMotion {
        let from_optical = DMat3::from_quat(optical().rotation);
        let to_optical = from_optical.transpose();
        let width = k.width as usize;
        let n = width * k.height as usize;
        let mut motion = ImageMotion { velocity: vec![f32::NAN; 3 * n], flow: vec![f32::NAN; 2 * n] };
        // Whether each instance moves (0: no surface), asked once rather than per pixel.
        let moves: Vec<bool> = std::iter::once(false).chain(self.scene.motions.iter().map(|m| m.moves())).collect();
        let rows = motion.velocity.par_chunks_mut(3 * width).zip(motion.flow.par_chunks_mut(2 * width));
        rows.enumerate().for_each(|(y, (velocity, flow))| {
            let dt = row_dt(y);
            let at = self.sensor(dt);
            let next = self.sensor(dt + self.period).pose.inverse();
            // The static world in the optical frame: the twist, and the point a period later.
            let (linear, angular) = (to_optical * at.body.linear, to_optical * at.body.angular);
            let later = next.compose(&at.pose);
            let m = to_optical * DMat3::from_quat(later.rotation) * from_optical;
            let t = to_optical * later.translation;
            for x in 0..width {
                let Some((q, instance)) = seen(y * width + x) else { continue };
                let (v, then) = match moves.get(instance as usize).copied().unwrap_or(false) {
                    false => (-(linear + angular.cross(q)), m * q + t),
                    true => {
                        let body = from_optical * q;
                        let p = at.pose.transform_point(body);
                        let carried = self.carried(instance, p, dt);
                        (to_optical * self.velocity(&at, body, instance), to_optical * next.transform_point(carried))
                    }
                };
                velocity[3 * x..3 * x + 3].copy_from_slice(&v.as_vec3().to_array());
                if let Some([u, w]) = k.project(then) {
                    flow[2 * x] = (u - (x as f64 + 0.5)) as f32;
                    flow[2 * x + 1] = (w - (y as f64 + 0.5)) as f32;
                }
            }
        });
        motion
    }
}

/// KITTI's object type for a class name: its own names where one matches, else the class's.
fn kitti_type(class: &str) -> String {
    match class {
        "car" => "Car",
        "truck" => "Truck",
        "person" => "Pedestrian",
        "bicyclist" => "Cyclist",
        "on-rails" => "Tram",
        "bus" | "other-vehicle" | "motorcycle" | "motorcyclist" | "bicycle" => "Misc",
        other => other,
    }
    .to_string()
}

/// `a` wrapped into [−π, π].
fn wrap_pi(a: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    a - tau * ((a + std::f64::consts::PI) / tau).floor()
}

/// Whether the ray from the origin along `d` meets the box of half sizes `half` centred at the
/// origin of the frame `d` and `o` are given in (slab test; `o` the ray's origin).
fn ray_meets_box(o: DVec3, d: DVec3, half: DVec3) -> bool {
    let (mut near, mut far) = (0.0f64, f64::INFINITY);
    for k in 0..3 {
        if d[k].abs() < 1e-300 {
            if o[k].abs() > half[k] {
                return false;
            }
            continue;
        }
        let (a, b) = ((-half[k] - o[k]) / d[k], (half[k] - o[k]) / d[k]);
        near = near.max(a.min(b));
        far = far.min(a.max(b));
    }
    near <= far
}

impl Truth<'_> {
    /// KITTI `label_2` lines (the object development kit's format: type, truncated, occluded,
    /// alpha, 2D box left top right bottom, height width length, location x y z, rotation_y;
    /// camera coordinates: the optical frame) of the objects a pinhole camera `k` at world pose
    /// `pose` sees at the frame's time, from its `instance` image. The 2D box bounds the
    /// object's visible pixels; `truncated` is the part of its projected 3D box outside the
    /// image (1 when a corner is behind the camera); `occluded` is 0, 1 or 2 as the visible
    /// pixels are ≥ 80 %, ≥ 40 % or less of the pixels whose rays meet its box (distortion
    /// left out of that count); the location is the box's bottom centre.
    pub fn kitti_labels(&self, k: &Intrinsics, pose: &Pose, instance: &[u16]) -> Table {
        let (w, h) = (k.width as usize, k.height as usize);
        let to_cam = pose.compose(&optical()).inverse();
        let mut rows: Vec<[f64; 14]> = Vec::new();
        let mut types = Vec::new();
        for b in self.scene.boxes.iter() {
            let pixels: Vec<usize> = (0..w * h).filter(|&i| instance[i] == b.instance).collect();
            if pixels.is_empty() {
                continue;
            }
            let (xs, ys) = (pixels.iter().map(|i| i % w), pixels.iter().map(|i| i / w));
            let left = xs.clone().min().unwrap_or(0) as f64;
            let right = xs.max().unwrap_or(0) as f64 + 1.0;
            let top = ys.clone().min().unwrap_or(0) as f64;
            let bottom = ys.max().unwrap_or(0) as f64 + 1.0;
            let world = b.at(self.t0);
            let cam = to_cam.compose(&world);
            let size = b.size_at(self.t0);
            let half = size * 0.5;
            let corners: Vec<DVec3> = (0..8)
                .map(|c| {
                    let s = DVec3::new([-1.0, 1.0][c & 1], [-1.0, 1.0][(c >> 1) & 1], [-1.0, 1.0][c >> 2]);
                    cam.transform_point(s * half)
                })
                .collect();
            let projected: Option<Vec<[f64; 2]>> = corners.iter().map(|&c| k.project(c)).collect();
            let truncated = match &projected {
                None => 1.0,
                Some(p) => {
                    let (u0, u1) =
                        p.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), q| (a.min(q[0]), b.max(q[0])));
                    let (v0, v1) =
                        p.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), q| (a.min(q[1]), b.max(q[1])));
                    let area = (u1 - u0) * (v1 - v0);
                    let inside = (u1.min(w as f64) - u0.max(0.0)).max(0.0) * (v1.min(h as f64) - v0.max(0.0)).max(0.0);
                    if area > 0.0 {
                        (1.0 - inside / area).clamp(0.0, 1.0)
                    } else {
                        0.0
                    }
                }
            };
            // The pixels whose rays meet the box, in the box's frame.
            let into_box = cam.inverse();
            let o = into_box.translation;
            let silhouette = (0..w * h)
                .filter(|&i| {
                    let d = DVec3::new(((i % w) as f64 + 0.5 - k.cx) / k.fx, ((i / w) as f64 + 0.5 - k.cy) / k.fy, 1.0);
                    ray_meets_box(o, into_box.rotation * d, half)
                })
                .count()
                .max(pixels.len());
            let visible = pixels.len() as f64 / silhouette as f64;
            let occluded = if visible >= 0.8 {
                0.0
            } else if visible >= 0.4 {
                1.0
            } else {
                2.0
            };
            let heading = cam.rotation * DVec3::X;
            let ry = wrap_pi((-heading.z).atan2(heading.x));
            let bottom_centre = cam.transform_point(DVec3::new(0.0, 0.0, -half.z));
            let alpha = wrap_pi(ry - cam.translation.x.atan2(cam.translation.z));
            let name =
                self.scene.classes.list().iter().find(|c| c.id == b.class).map_or("unlabeled", |c| c.name.as_str());
            types.push(kitti_type(name));
            let (l, wd, ht) = (size.x, size.y, size.z);
            let c = bottom_centre;
            rows.push([truncated, occluded, alpha, left, top, right, bottom, ht, wd, l, c.x, c.y, c.z, ry]);
        }
        let col = |name, decimals, j: usize| Column::fixed(name, decimals, rows.iter().map(|r| r[j]));
        let columns = vec![
            Column::text("type", types),
            col("truncated", 2, 0),
            Column::int("occluded", rows.iter().map(|r| r[1] as i64)),
            col("alpha", 2, 2),
            col("left", 2, 3),
            col("top", 2, 4),
            col("right", 2, 5),
            col("bottom", 2, 6),
            col("height", 2, 7),
            col("width", 2, 8),
            col("length", 2, 9),
            col("x", 2, 10),
            col("y", 2, 11),
            col("z", 2, 12),
            col("rotation_y", 2, 13),
        ];
        Table { separator: ' ', header: Header::None, columns }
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
