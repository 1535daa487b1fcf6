//! Twin of `src/sensor/light_striper/light_striper.wgsl`: camera rays, the camera image of the light sheet, and per column the stripe's sub-pixel row
//! triangulated with the light plane.

use glam::Vec3;
use rayon::prelude::*;

use crate::cpu::rng::{rng_key, rng_normal};
use crate::engine::CpuBinding;
use crate::layout::{GpuHit, GpuMaterial, GpuRay, NO_HIT};
use crate::sensor::light_striper::layout::{GpuStripePoint, GpuStriperParams};
use crate::sensor::shared::twin::{normalize, v3, xyz};

/// The camera ray direction through image point (u, v), as `camera_dir`.
#[inline]
pub fn camera_dir(lsp: &GpuStriperParams, u: f32, v: f32) -> Vec3 {
    let f = lsp.intrinsics;
    normalize(xyz(lsp.axis_x) * ((u - f[2]) / f[0]) + xyz(lsp.axis_y) * ((v - f[3]) / f[1]) + xyz(lsp.axis_z))
}

/// `make_rays`: bindings (params, rays, …).
pub fn make_rays(_n: u32, b: &mut [CpuBinding]) {
    let lsp: GpuStriperParams = b[0].uniform();
    let count = (lsp.width * lsp.height) as usize;
    let o = [lsp.origin[0], lsp.origin[1], lsp.origin[2]];
    b[1].slice_mut::<GpuRay>()[..count].par_iter_mut().enumerate().for_each(|(i, r)| {
        let i = i as u32;
        let d = camera_dir(&lsp, (i % lsp.width) as f32 + 0.5, (i / lsp.width) as f32 + 0.5);
        *r = GpuRay::new(o, d.to_array(), 0.0, f32::INFINITY);
    });
}

/// The image value of pixel `i`: the light sheet (Gaussian across it) on the lit surface, the
/// ambient light and read noise.
#[inline]
fn image_pixel(
    lsp: &GpuStriperParams,
    i: u32,
    ray: &GpuRay,
    h: &GpuHit,
    tp: [f32; 2],
    materials: &[GpuMaterial],
) -> f32 {
    let mut signal = 0.0;
    if h.prim != NO_HIT && tp[1] > 0.0 {
        let (dir, n) = (v3(ray.dir), v3(h.normal));
        let p = v3(ray.origin) + dir * h.t;
        let q = p - xyz(lsp.projector);
        let dist = q.length();
        let plane = xyz(lsp.plane);
        let off = p.dot(plane) - lsp.plane[3];
        let cos_cam = n.dot(dir).abs().max(0.05);
        let footprint = h.t / lsp.intrinsics[1] * plane.dot(normalize(dir - n * dir.dot(n))).abs() / cos_cam;
        let sigma = ((lsp.sheet_sigma * dist) * (lsp.sheet_sigma * dist) + 0.25 * footprint * footprint).sqrt();
        let cos_p = n.dot(q).abs() / dist;
        signal = lsp.gain * materials[h.material as usize].reflectivity * cos_p / (dist * dist)
            * (-0.5 * (off / sigma) * (off / sigma)).exp()
            * (tp[0] * tp[1]);
    }
    let key = rng_key(lsp.seed, lsp.frame, lsp.sensor, i);
    (signal + lsp.ambient + lsp.read_noise * rng_normal(key, 0)).max(0.0)
}

/// `shade`: bindings (params, rays, surface, materials, throughput, image, …).
pub fn shade(_n: u32, b: &mut [CpuBinding]) {
    let [params, rays, surface, materials, throughput, image, ..] = b else {
        panic!("light-striper group has 7 bindings")
    };
    let lsp: GpuStriperParams = params.uniform();
    let count = (lsp.width * lsp.height) as usize;
    let (rays, surface, throughput) = (
        &rays.slice::<GpuRay>()[..count],
        &surface.slice::<GpuHit>()[..count],
        &throughput.slice::<[f32; 2]>()[..count],
    );
    let materials = materials.slice::<GpuMaterial>();
    image.slice_mut::<f32>()[..count].par_iter_mut().enumerate().for_each(|(i, out)| {
        *out = image_pixel(&lsp, i as u32, &rays[i], &surface[i], throughput[i], materials);
    });
}

/// The stripe of column `c`: the brightest row above the threshold, refined by the intensity
/// centroid of the rows around it, and the camera ray through it met with the light plane.
#[inline]
fn stripe_point(lsp: &GpuStriperParams, image: &[f32], c: u32) -> GpuStripePoint {
    let w = lsp.width;
    let mut best = 0.0f32;
    let mut best_row = 0u32;
    for r in 0..lsp.height {
        let v = image[(r * w + c) as usize];
        if v > best {
            best = v;
            best_row = r;
        }
    }
    let mut out = GpuStripePoint { point: [f32::NAN; 4], row: [f32::NAN, best, 0.0, 0.0] };
    if best < lsp.threshold {
        return out;
    }
    let mut sw = 0.0f32;
    let mut swr = 0.0f32;
    let lo = (best_row as i32 - 2).max(0);
    let hi = (best_row as i32 + 2).min(lsp.height as i32 - 1);
    for r in lo..=hi {
        let v = (image[(r as u32 * w + c) as usize] - lsp.ambient).max(0.0);
        sw += v;
        swr += v * (r as f32 + 0.5);
    }
    let row = swr / sw.max(1e-20);
    let d = camera_dir(lsp, c as f32 + 0.5, row);
    let plane = xyz(lsp.plane);
    let denom = d.dot(plane);
    if denom.abs() < 1e-9 {
        return out;
    }
    let origin = xyz(lsp.origin);
    let t = (lsp.plane[3] - origin.dot(plane)) / denom;
    let p = origin + d * t - origin;
    out.point = [p.dot(xyz(lsp.body_x)), p.dot(xyz(lsp.body_y)), p.dot(xyz(lsp.body_z)), t];
    out.row[0] = row;
    out
}

/// `extract`: bindings (params, …, image, profile). One invocation per column.
pub fn extract(_n: u32, b: &mut [CpuBinding]) {
    let [params, _, _, _, _, image, profile] = b else { panic!("light-striper group has 7 bindings") };
    let lsp: GpuStriperParams = params.uniform();
    let image = image.slice::<f32>();
    profile.slice_mut::<GpuStripePoint>()[..lsp.width as usize]
        .par_iter_mut()
        .enumerate()
        .for_each(|(c, p)| *p = stripe_point(&lsp, image, c as u32));
}
