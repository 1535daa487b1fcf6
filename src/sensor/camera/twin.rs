//! Twin of `src/sensor/camera/camera.wgsl`: camera rays with Brown–Conrady distortion (each row
//! from its own pose under a rolling shutter), and hits →
//! depth, range, intensity (albedo from [`super::texture`]), normal and labels.

use glam::{Vec2, Vec3, Vec4};
use rayon::prelude::*;

use crate::engine::CpuBinding;
use crate::layout::{GpuHit, GpuMaterial, GpuRay, NO_HIT};
use crate::sensor::camera::layout::{GpuCameraParams, GpuCameraPixel, GpuCameraRow};
use crate::sensor::shared::texture::{albedo, TextureData};
use crate::sensor::shared::twin::{normalize, v3, xyz};

/// Inverts Brown–Conrady (k1, k2, p1, p2) by Newton's method, as `undistort` in the shader
/// (at most 12 steps, stopping once a step is below a few ULP).
pub fn undistort(xd: Vec2, k: Vec4) -> Vec2 {
    let mut p = xd;
    for _ in 0..12 {
        let (x, y) = (p.x, p.y);
        let r2 = x * x + y * y;
        let rad = 1.0 + k.x * r2 + k.y * r2 * r2;
        let drad = 2.0 * (k.x + 2.0 * k.y * r2);
        let f = Vec2::new(
            x * rad + 2.0 * k.z * x * y + k.w * (r2 + 2.0 * x * x),
            y * rad + k.z * (r2 + 2.0 * y * y) + 2.0 * k.w * x * y,
        ) - xd;
        let a = rad + x * x * drad + 2.0 * k.z * y + 6.0 * k.w * x;
        let b = x * y * drad + 2.0 * k.z * x + 2.0 * k.w * y;
        let c = x * y * drad + 2.0 * k.z * x + 2.0 * k.w * y;
        let d = rad + y * y * drad + 6.0 * k.z * y + 2.0 * k.w * x;
        let det = a * d - b * c;
        if det.abs() < 1e-12 {
            break;
        }
        let step = Vec2::new(d * f.x - b * f.y, -c * f.x + a * f.y) / det;
        p -= step;
        if step.x.abs().max(step.y.abs()) <= 1e-7 * (1.0 + p.x.abs().max(p.y.abs())) {
            break;
        }
    }
    p
}

/// The camera's pose when image row `py` is exposed (`row_pose` in the shader): the row's own
/// under a rolling shutter, else the frame's.
#[inline]
pub fn row_pose(cam: &GpuCameraParams, rows: &[GpuCameraRow], py: u32) -> GpuCameraRow {
    match rows.get(py as usize) {
        Some(r) if cam.band[2] != 0 => *r,
        _ => GpuCameraRow { axis_x: cam.axis_x, axis_y: cam.axis_y, axis_z: cam.axis_z, origin: cam.origin },
    }
}

/// The unit direction of pixel (`px`, `py`) in the camera's optical frame (x right, y down,
/// z forward), through the lens's distortion.
#[inline]
pub fn optical_direction(cam: &GpuCameraParams, px: u32, py: u32) -> Vec3 {
    let f = cam.intrinsics;
    let xd = Vec2::new((px as f32 + 0.5 - f[2]) / f[0], (py as f32 + 0.5 - f[3]) / f[1]);
    let xu = if cam.distortion == [0.0; 4] { xd } else { undistort(xd, Vec4::from_array(cam.distortion)) };
    normalize(xu.extend(1.0))
}

/// The ray of band pixel `i`.
#[inline]
pub fn camera_ray(cam: &GpuCameraParams, rows: &[GpuCameraRow], i: u32) -> GpuRay {
    let px = i % cam.width;
    let py = cam.band[0] + i / cam.width;
    let d_opt = optical_direction(cam, px, py);
    let at = row_pose(cam, rows, py);
    let d = normalize(xyz(at.axis_x) * d_opt.x + xyz(at.axis_y) * d_opt.y + xyz(at.axis_z) * d_opt.z);
    GpuRay::new(xyz(at.origin).to_array(), d.to_array(), 0.0, f32::INFINITY)
}

/// `make_rays`: bindings (params, rays, …, rows).
pub fn make_rays(_n: u32, b: &mut [CpuBinding]) {
    let cam: GpuCameraParams = b[0].uniform();
    let rows: Vec<GpuCameraRow> = b[9].slice::<GpuCameraRow>().to_vec();
    let count = (cam.band[1] * cam.width) as usize;
    b[1].slice_mut::<GpuRay>()[..count]
        .par_iter_mut()
        .enumerate()
        .for_each(|(i, r)| *r = camera_ray(&cam, &rows, i as u32));
}

/// REP 118 classification of a measured value.
#[inline(always)]
fn classify(cam: &GpuCameraParams, v: f32) -> f32 {
    if v < cam.min_range {
        f32::NEG_INFINITY
    } else if v > cam.max_range {
        f32::INFINITY
    } else {
        v
    }
}

/// The pixel of one ray and its hit.
#[inline]
pub fn camera_pixel(
    cam: &GpuCameraParams,
    at: &GpuCameraRow,
    ray: &GpuRay,
    h: &GpuHit,
    materials: &[GpuMaterial],
    prim_object: &[u32],
    tex: &TextureData,
) -> GpuCameraPixel {
    if h.prim == NO_HIT {
        return GpuCameraPixel {
            depth: f32::NAN,
            range: f32::NAN,
            intensity: 0.0,
            material: 0,
            normal: [0.0; 3],
            object: 0,
        };
    }
    let d = v3(ray.dir);
    let range = h.t;
    let depth = h.t * d.dot(xyz(at.axis_z));
    let in_range = range >= cam.min_range && range <= cam.max_range;
    let normal = v3(h.normal);
    let cos_inc = normal.dot(d).abs();
    let rho = albedo(tex, materials, h, v3(ray.origin) + h.t * d);
    let intensity = if in_range { rho * cos_inc / (range * range) } else { 0.0 };
    let n = Vec3::new(normal.dot(xyz(at.axis_x)), normal.dot(xyz(at.axis_y)), normal.dot(xyz(at.axis_z)));
    GpuCameraPixel {
        depth: classify(cam, depth),
        range: classify(cam, range),
        intensity,
        material: h.material + 1,
        normal: n.to_array(),
        object: prim_object[h.prim as usize] + 1,
    }
}

/// `make_image`: bindings (params, rays, hits, materials, prim_object, pixels, textures,
/// texels, prim_uv, rows).
pub fn make_image(_n: u32, b: &mut [CpuBinding]) {
    let [params, rays, hits, materials, prim_object, pixels, textures, texels, prim_uv, rows] = b else {
        panic!("camera group has 10 bindings")
    };
    let rows = rows.slice::<GpuCameraRow>();
    let tex = TextureData::from_bindings(textures, texels, prim_uv);
    let cam: GpuCameraParams = params.uniform();
    let count = (cam.band[1] * cam.width) as usize;
    let (rays, hits) = (&rays.slice::<GpuRay>()[..count], &hits.slice::<GpuHit>()[..count]);
    let (materials, prim_object) = (materials.slice::<GpuMaterial>(), prim_object.slice::<u32>());
    pixels.slice_mut::<GpuCameraPixel>()[..count].par_iter_mut().zip(rays.par_iter().zip(hits)).enumerate().for_each(
        |(i, (p, (r, h)))| {
            let at = row_pose(&cam, rows, cam.band[0] + i as u32 / cam.width);
            *p = camera_pixel(&cam, &at, r, h, materials, prim_object, &tex)
        },
    );
}
