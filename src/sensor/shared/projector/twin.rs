//! Twin of `src/sensor/shared/projector/shadow.wgsl` (the visibility ray from a camera hit toward a
//! projector: structured light, light striper, IR proximity, time of flight) and of
//! `src/sensor/shared/projector/projector.wgsl` (the projector casts' passes through transmissive surfaces).

use glam::Vec3;
use rayon::prelude::*;

use crate::engine::CpuBinding;
use crate::layout::{GpuHit, GpuMaterial, GpuRay, NO_HIT};
use crate::sensor::shared::projector::layout::GpuProjectorParams;
use crate::sensor::shared::twin::{v3, xyz};

/// Step past a transmissive surface before continuing, m (`PASS_THROUGH`).
pub const PASS_THROUGH: f32 = 1e-4;

/// The ray from the hit of `camera_ray` toward `towards`, or a disabled ray (finite origin,
/// empty interval) on a miss; as `shadow_ray_to`.
#[inline]
pub fn shadow_ray_to(camera_ray: &GpuRay, h: &GpuHit, towards: Vec3) -> GpuRay {
    if h.prim == NO_HIT {
        return GpuRay::new(camera_ray.origin, camera_ray.dir, 0.0, 0.0);
    }
    let p = v3(camera_ray.origin) + v3(camera_ray.dir) * h.t;
    let v = towards - p;
    let dist = v.length();
    GpuRay::new((p + v3(h.normal) * 1e-4).to_array(), (v / dist.max(1e-9)).to_array(), 0.0, dist - 2e-4)
}

/// `camera_layer`: bindings (params, rays, hits, materials, surface, throughput, …). A
/// transmissive hit with layers to go multiplies the camera throughput and moves `tmin` past
/// it; any other hit or a miss is the surface and spends the ray.
pub fn camera_layer(_n: u32, b: &mut [CpuBinding]) {
    let [params, rays, hits, materials, surface, throughput, ..] = b else { panic!("projector group has 8 bindings") };
    let pp: GpuProjectorParams = params.uniform();
    let count = pp.pixels as usize;
    let (hits, materials) = (&hits.slice::<GpuHit>()[..count], materials.slice::<GpuMaterial>());
    rays.slice_mut::<GpuRay>()[..count]
        .par_iter_mut()
        .zip(surface.slice_mut::<GpuHit>()[..count].par_iter_mut())
        .zip(throughput.slice_mut::<[f32; 2]>()[..count].par_iter_mut())
        .zip(hits.par_iter())
        .for_each(|(((r, s), tp), h)| {
            if r.tmax <= r.tmin {
                if pp.layer == 0 {
                    *s = GpuHit::MISS;
                    *tp = [1.0, 0.0];
                }
                return;
            }
            let t = if pp.layer > 0 { tp[0] } else { 1.0 };
            if h.prim != NO_HIT {
                let m = &materials[h.material as usize];
                if m.transmission > 0.0 && pp.layer + 1 < pp.layers {
                    *tp = [t * m.transmission, 0.0];
                    r.tmin = h.t + PASS_THROUGH;
                    return;
                }
                *s = *h;
                *tp = [t, 1.0];
            } else {
                *s = *h;
                *tp = [t, 0.0];
            }
            r.tmax = 0.0;
        });
}

/// `shadow_rays`: bindings (params, rays, …, surface, …, shadows at 6). The ray from each
/// pixel's surface toward the projector.
pub fn shadow_rays(_n: u32, b: &mut [CpuBinding]) {
    let [params, rays, _, _, surface, _, shadows, ..] = b else { panic!("projector group has 8 bindings") };
    let pp: GpuProjectorParams = params.uniform();
    let count = pp.pixels as usize;
    let (rays, surface) = (&rays.slice::<GpuRay>()[..count], &surface.slice::<GpuHit>()[..count]);
    let towards = xyz(pp.projector);
    shadows.slice_mut::<GpuRay>()[..count]
        .par_iter_mut()
        .zip(rays.par_iter().zip(surface))
        .for_each(|(s, (r, h))| *s = shadow_ray_to(r, h, towards));
}

/// `shadow_layer`: bindings (params, …, materials, _, throughput, shadows, shadow_hits). A miss
/// leaves the surface lit; a transmissive hit with layers to go multiplies the projector
/// throughput and continues; any other hit shadows the surface.
pub fn shadow_layer(_n: u32, b: &mut [CpuBinding]) {
    let [params, _, _, materials, _, throughput, shadows, shadow_hits] = b else {
        panic!("projector group has 8 bindings")
    };
    let pp: GpuProjectorParams = params.uniform();
    let count = pp.pixels as usize;
    let (hits, materials) = (&shadow_hits.slice::<GpuHit>()[..count], materials.slice::<GpuMaterial>());
    shadows.slice_mut::<GpuRay>()[..count]
        .par_iter_mut()
        .zip(throughput.slice_mut::<[f32; 2]>()[..count].par_iter_mut())
        .zip(hits.par_iter())
        .for_each(|((s, tp), h)| {
            if s.tmax <= s.tmin {
                return;
            }
            if h.prim != NO_HIT {
                // The last layer may be cast as an any-hit query: only whether it hit counts.
                if pp.layer + 1 < pp.layers {
                    let m = &materials[h.material as usize];
                    if m.transmission > 0.0 {
                        tp[1] *= m.transmission;
                        s.tmin = h.t + PASS_THROUGH;
                        return;
                    }
                }
                tp[1] = 0.0;
            }
            s.tmax = 0.0;
        });
}

/// WGSL's `mix(a, b, t)`: `a·(1 − t) + b·t`.
#[inline(always)]
fn mix(a: f32, b: f32, t: f32) -> f32 {
    a * (1.0 - t) + b * t
}

/// Bilinear sample of the `width` × `height` pattern at projector pixel coordinates (u, v), as
/// `sample_pattern` in `src/sensor/shared/projector/pattern.wgsl`.
#[inline]
pub fn sample_pattern(pattern: &[f32], width: u32, height: u32, u: f32, v: f32) -> f32 {
    let x = u - 0.5;
    let y = v - 0.5;
    if x < 0.0 || y < 0.0 || x > (width - 1) as f32 || y > (height - 1) as f32 {
        return 0.0;
    }
    let x0 = x.floor() as u32;
    let y0 = y.floor() as u32;
    let x1 = (x0 + 1).min(width - 1);
    let y1 = (y0 + 1).min(height - 1);
    let fx = x - x0 as f32;
    let fy = y - y0 as f32;
    let p = |x: u32, y: u32| pattern[(y * width + x) as usize];
    let top = mix(p(x0, y0), p(x1, y0), fx);
    let bottom = mix(p(x0, y1), p(x1, y1), fx);
    mix(top, bottom, fy)
}
