//! Twin of `src/sensor/ir_proximity/ir_proximity.wgsl`: each transducer's emitter cone as rays on a Vogel
//! spiral, visibility rays toward its receiver lens, and per transducer the power-weighted
//! triangulation depth, the signal and the output voltage from the curve.

use rayon::prelude::*;

use crate::cpu::rng::{rng_key, rng_normal};
use crate::engine::CpuBinding;
use crate::layout::{GpuHit, GpuMaterial, GpuRay, NO_HIT};
use crate::sensor::ir_proximity::layout::{GpuIrParams, GpuIrReading, GpuIrTransducer};
use crate::sensor::shared::projector::twin::shadow_ray_to;
use crate::sensor::shared::twin::{normalize, v3, xyz};

/// The golden angle, rad (`GOLDEN_ANGLE`).
pub const GOLDEN_ANGLE: f32 = 2.399_963_2;
/// Loop bounds of the shader (`MAX_RAYS`, `MAX_CURVE`).
pub const MAX_RAYS: u32 = 4096;
/// Most points of a voltage curve.
pub const MAX_CURVE: u32 = 256;

/// Ray `i` of the emitter cones, as `make_rays`.
#[inline]
fn cone_ray(ip: &GpuIrParams, t: &GpuIrTransducer, k: u32) -> GpuRay {
    let mut r = 0.0;
    if ip.rays > 1 {
        r = ip.tan_half * (k as f32 / (ip.rays - 1) as f32).sqrt();
    }
    let phi = k as f32 * GOLDEN_ANGLE;
    let d = normalize(xyz(t.axis) + (xyz(t.side) * phi.cos() + xyz(t.up) * phi.sin()) * r);
    GpuRay::new([t.emitter[0], t.emitter[1], t.emitter[2]], d.to_array(), 0.0, f32::INFINITY)
}

/// `make_rays`: bindings (params, rays, …, transducers at 6).
pub fn make_rays(_n: u32, b: &mut [CpuBinding]) {
    let [params, rays, _, _, _, _, transducers, ..] = b else { panic!("IR proximity group has 9 bindings") };
    let ip: GpuIrParams = params.uniform();
    let transducers = transducers.slice::<GpuIrTransducer>();
    let count = (ip.transducers * ip.rays) as usize;
    rays.slice_mut::<GpuRay>()[..count].par_iter_mut().enumerate().for_each(|(i, r)| {
        let i = i as u32;
        *r = cone_ray(&ip, &transducers[(i / ip.rays) as usize], i % ip.rays);
    });
}

/// `make_shadow_rays`: bindings (params, rays, hits, materials, shadows, …, transducers at 6).
pub fn make_shadow_rays(_n: u32, b: &mut [CpuBinding]) {
    let [params, rays, hits, _, shadows, _, transducers, ..] = b else { panic!("IR proximity group has 9 bindings") };
    let ip: GpuIrParams = params.uniform();
    let count = (ip.transducers * ip.rays) as usize;
    let (rays, hits) = (&rays.slice::<GpuRay>()[..count], &hits.slice::<GpuHit>()[..count]);
    let transducers = transducers.slice::<GpuIrTransducer>();
    shadows.slice_mut::<GpuRay>()[..count].par_iter_mut().enumerate().for_each(|(i, s)| {
        let receiver = xyz(transducers[i / ip.rays as usize].receiver);
        *s = shadow_ray_to(&rays[i], &hits[i], receiver);
    });
}

/// The output voltage at triangulated depth `z`, as `curve_voltage`.
#[inline]
pub fn curve_voltage(ip: &GpuIrParams, curve: &[[f32; 2]], z: f32) -> f32 {
    let n = ip.curve_len.min(MAX_CURVE) as usize;
    let mut prev = curve[0];
    for &c in &curve[1..n] {
        if z <= c[0] {
            return prev[1] + (c[1] - prev[1]) * ((z - prev[0]) / (c[0] - prev[0]));
        }
        prev = c;
    }
    ip.no_return_v + (prev[1] - ip.no_return_v) * (prev[0] / z)
}

/// What the casts hand `measure` (rays, their hits and their shadow rays' hits).
struct Casts<'a> {
    rays: &'a [GpuRay],
    hits: &'a [GpuHit],
    shadow_hits: &'a [GpuHit],
    materials: &'a [GpuMaterial],
}

/// Transducer `j`'s reading, as one invocation of `measure`.
#[inline]
fn reading(ip: &GpuIrParams, t: &GpuIrTransducer, c: &Casts, curve: &[[f32; 2]], j: u32) -> GpuIrReading {
    let mut power = 0.0f32;
    let mut inv_depth = 0.0f32;
    for k in 0..ip.rays.min(MAX_RAYS) {
        let i = (j * ip.rays + k) as usize;
        let h = &c.hits[i];
        if h.prim == NO_HIT || c.shadow_hits[i].prim != NO_HIT {
            continue;
        }
        let ray = &c.rays[i];
        let (dir, n) = (v3(ray.dir), v3(h.normal));
        let p = v3(ray.origin) + dir * h.t;
        let q = xyz(t.receiver) - p;
        let dist = q.length();
        let w = q / dist;
        let m = &c.materials[h.material as usize];
        let cos_r = n.dot(w).abs();
        let mirrored = (dir - n * (2.0 * dir.dot(n))).dot(w);
        let mut lobe = 0.0;
        if mirrored > 0.0 {
            lobe = mirrored.powf(m.specular_exponent);
        }
        let scale = ip.inv_rays * m.reflectivity / (dist * dist);
        let diffuse = scale * (1.0 - m.specularity) * cos_r;
        let specular = scale * m.specularity * lobe;
        let z = (p - xyz(t.emitter)).dot(xyz(t.axis)).max(1e-6);
        let z_mirror = (z + (p - xyz(t.receiver)).dot(xyz(t.axis))).max(1e-6);
        power += diffuse + specular;
        inv_depth += diffuse / z + specular / z_mirror;
    }
    let signal = power / ip.p_ref;
    let axis = &c.hits[(j * ip.rays) as usize];
    let mut out = GpuIrReading {
        voltage: ip.no_return_v,
        depth: f32::NAN,
        signal,
        true_depth: axis.t,
        prim: axis.prim,
        _pad: [0; 3],
    };
    if power > 0.0 && signal >= ip.min_signal {
        out.depth = power / inv_depth;
        out.voltage = curve_voltage(ip, curve, out.depth);
    }
    let key = rng_key(ip.seed, ip.frame, ip.sensor, j);
    out.voltage = (out.voltage + ip.noise_v * rng_normal(key, 0)).max(0.0);
    out
}

/// `measure`: bindings (params, rays, hits, materials, shadows, shadow_hits, transducers,
/// curve, readings). One invocation per transducer.
pub fn measure(_n: u32, b: &mut [CpuBinding]) {
    let [params, rays, hits, materials, _, shadow_hits, transducers, curve, readings] = b else {
        panic!("IR proximity group has 9 bindings")
    };
    let ip: GpuIrParams = params.uniform();
    let casts = Casts {
        rays: rays.slice::<GpuRay>(),
        hits: hits.slice::<GpuHit>(),
        shadow_hits: shadow_hits.slice::<GpuHit>(),
        materials: materials.slice::<GpuMaterial>(),
    };
    let (transducers, curve) = (transducers.slice::<GpuIrTransducer>(), curve.slice::<[f32; 2]>());
    readings.slice_mut::<GpuIrReading>()[..ip.transducers as usize].par_iter_mut().enumerate().for_each(|(j, r)| {
        *r = reading(&ip, &transducers[j], &casts, curve, j as u32);
    });
}
