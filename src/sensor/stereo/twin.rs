//! Twin of `src/sensor/stereo/stereo.wgsl`: each camera's rays and image, and the left-right check.

use glam::Vec3;
use rayon::prelude::*;

use crate::cpu::rng::{rng_key, rng_normal};
use crate::engine::CpuBinding;
use crate::layout::{GpuHit, GpuMaterial, GpuRay, NO_HIT};
use crate::sensor::shared::projector::twin::sample_pattern;
use crate::sensor::shared::texture::{albedo, TextureData};
use crate::sensor::shared::twin::{pinhole_ray, v3, xyz};
use crate::sensor::stereo::layout::GpuStereoParams;

/// `make_rays`: bindings (params, rays, …).
pub fn make_rays(_n: u32, b: &mut [CpuBinding]) {
    let sp: GpuStereoParams = b[0].uniform();
    let count = (sp.width * sp.height) as usize;
    let axes = [sp.axis_x, sp.axis_y, sp.axis_z];
    b[1].slice_mut::<GpuRay>()[..count]
        .par_iter_mut()
        .enumerate()
        .for_each(|(i, r)| *r = pinhole_ray(i as u32, sp.width, sp.intrinsics, sp.origin, axes));
}

/// The projector's light at `p` with normal `n`, as `projector_light`.
#[inline]
fn projector_light(sp: &GpuStereoParams, pattern: &[f32], p: Vec3, n: Vec3) -> f32 {
    let q = p - xyz(sp.projector);
    let zp = q.dot(xyz(sp.axis_z));
    if zp <= 0.0 {
        return 0.0;
    }
    let f = sp.intrinsics;
    let u = f[0] * q.dot(xyz(sp.axis_x)) / zp + f[2];
    let v = f[1] * q.dot(xyz(sp.axis_y)) / zp + f[3];
    let dist2 = q.dot(q);
    let cos_p = n.dot(q).abs() / dist2.sqrt();
    sp.gain * sample_pattern(pattern, sp.width, sp.height, u, v) * cos_p / dist2
}

/// The noise-free image value of one pixel, as in `shade`.
#[inline]
#[allow(clippy::too_many_arguments)]
fn clean_value(
    sp: &GpuStereoParams,
    ray: &GpuRay,
    s: &GpuHit,
    tr: [f32; 2],
    materials: &[GpuMaterial],
    pattern: &[f32],
    tex: &TextureData,
) -> f32 {
    if s.prim == NO_HIT {
        return 0.0;
    }
    let p = v3(ray.origin) + v3(ray.dir) * s.t;
    let mut light = sp.ambient;
    if sp.projector_on != 0 && tr[1] > 0.0 {
        light += projector_light(sp, pattern, p, v3(s.normal)) * tr[1];
    }
    light * albedo(tex, materials, s, p) * tr[0]
}

/// `shade`: bindings (params, rays, surface, materials, throughput, pattern, image, …,
/// textures, texels, prim_uv).
pub fn shade(_n: u32, b: &mut [CpuBinding]) {
    let [params, rays, surface, materials, throughput, pattern, image, _, _, _, textures, texels, prim_uv] = b else {
        panic!("stereo group has 13 bindings")
    };
    let sp: GpuStereoParams = params.uniform();
    let n = sp.width * sp.height;
    let (rays, surface) = (&rays.slice::<GpuRay>()[..n as usize], &surface.slice::<GpuHit>()[..n as usize]);
    let throughput = &throughput.slice::<[f32; 2]>()[..n as usize];
    let (materials, pattern) = (materials.slice::<GpuMaterial>(), pattern.slice::<f32>());
    let tex = TextureData::from_bindings(textures, texels, prim_uv);
    image.slice_mut::<f32>()[..n as usize].par_iter_mut().enumerate().for_each(|(i, out)| {
        let clean = clean_value(&sp, &rays[i], &surface[i], throughput[i], materials, pattern, &tex);
        let key = rng_key(sp.seed, sp.frame, sp.sensor, sp.camera * n + i as u32);
        let noise = (sp.shot_k * clean).sqrt() * rng_normal(key, 0) + sp.read_noise * rng_normal(key, 1);
        *out = (clean + noise).clamp(0.0, 1.0);
    });
}

/// `lr_check`: bindings (params, …, left_match, right_match, result, …).
pub fn lr_check(_n: u32, b: &mut [CpuBinding]) {
    let [params, _, _, _, _, _, _, left, right, result, ..] = b else { panic!("stereo group has 13 bindings") };
    let sp: GpuStereoParams = params.uniform();
    let (w, n) = (sp.width as usize, (sp.width * sp.height) as usize);
    let (left, right) = (&left.slice::<[f32; 4]>()[..n], &right.slice::<[f32; 4]>()[..n]);
    result.slice_mut::<[f32; 4]>()[..n].par_iter_mut().enumerate().for_each(|(i, out)| {
        let mut m = left[i];
        if m[3] > 0.5 {
            let x = (i % w) as i32;
            let xr = (x as f32 - m[1]).round_ties_even() as i32;
            let ok = xr >= 0 && xr < w as i32 && {
                let r = right[i - x as usize + xr as usize];
                r[3] > 0.5 && (m[1] + r[1]).abs() <= sp.lr_max
            };
            if !ok {
                m = [f32::NAN, f32::NAN, m[2], 0.0];
            }
        }
        *out = m;
    });
}
