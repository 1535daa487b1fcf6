//! Twin of `shaders/shared/projector.wgsl`: the visibility ray from a camera hit toward a
//! projector (structured light, light striper).

use glam::Vec3;
use rayon::prelude::*;

use super::v3;
use crate::engine::CpuBinding;
use crate::gpu::layout::{GpuHit, GpuRay, NO_HIT};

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

/// The body of both projector sensors' `make_shadow_rays`: the shadow ray of each of the first
/// `count` camera rays (binding 1) and hits (binding 2) toward `towards`, into binding 4, as
/// `ProjectorCasts` binds them.
pub fn make_shadow_rays_toward(b: &mut [CpuBinding], count: usize, towards: Vec3) {
    let [_, rays, hits, _, shadows, ..] = b else { panic!("a projector group binds shadows at 4") };
    let (rays, hits) = (&rays.slice::<GpuRay>()[..count], &hits.slice::<GpuHit>()[..count]);
    shadows.slice_mut::<GpuRay>()[..count]
        .par_iter_mut()
        .zip(rays.par_iter().zip(hits))
        .for_each(|(s, (r, h))| *s = shadow_ray_to(r, h, towards));
}
