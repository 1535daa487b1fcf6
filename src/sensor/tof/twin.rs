//! Twin of `src/sensor/tof/tof.wgsl`: sub-rays over every pixel's footprint, their returns as
//! phasors per modulation frequency (continuing through transmissive surfaces), the multipath
//! bounce and visibility rays, and per pixel the taps, noise, phases, unwrapping and validity.

use glam::{Vec2, Vec3};
use rayon::prelude::*;

use crate::cpu::rng::{rng_key, rng_normal_pair, rng_uniform};
use crate::engine::CpuBinding;
use crate::layout::{GpuHit, GpuMaterial, GpuRay, NO_HIT};
use crate::sensor::shared::math::sin_cos;
use crate::sensor::shared::projector::twin::shadow_ray_to;
use crate::sensor::shared::texture::{albedo, TextureData};
use crate::sensor::shared::twin::{flush_subnormal, normalize, v3, with_isa, xyz};
use crate::sensor::tof::layout::{GpuTofParams, GpuTofPixel};

const SPEED_OF_LIGHT: f32 = crate::sensor::shared::physics::SPEED_OF_LIGHT as f32;
/// 2π: the shader's literal 6.2831853 rounds to the same f32.
const TAU: f32 = std::f32::consts::TAU;
/// Modulation frequencies at most, as `MAX_FREQS` in the shader.
pub const MAX_FREQS: usize = 4;
/// Entries of `acc` per sub-ray: the phasors and the offset.
pub const ACC_STRIDE: usize = 5;
/// Step past a transmissive surface before continuing, m.
const PASS_THROUGH: f32 = 1e-4;
/// Bound of the loop over wrap candidates.
pub const MAX_CANDIDATES: u32 = 4096;
/// Bound of the loop over multipath samples.
pub const MAX_MULTIPATH: u32 = 64;
/// First uniform draw of the bounce directions (the tap noise uses draws 0..63).
const BOUNCE_DRAWS: u32 = 64;

/// Status of a valid pixel.
pub const VALID: u32 = 0;
/// Status: an amplitude below the threshold.
pub const LOW_AMPLITUDE: u32 = 1;
/// Status: a tap reached the full well.
pub const SATURATED: u32 = 2;
/// Status: the frequencies disagree (confidence below the threshold).
pub const LOW_CONFIDENCE: u32 = 3;
/// Status: the distance is outside the reported range.
pub const OUT_OF_RANGE: u32 = 4;

/// Sub-rays of a frame, as `sub_ray_count`.
fn sub_ray_count(tp: &GpuTofParams) -> usize {
    (tp.width * tp.height * tp.samples * tp.samples) as usize
}

/// As `wrap_phase`: `p` into [0, 2π).
#[inline(always)]
fn wrap_phase(p: f32) -> f32 {
    p - TAU * (p / TAU).floor()
}

/// As `wrap_signed`: `p` into [−π, π).
#[inline(always)]
fn wrap_signed(p: f32) -> f32 {
    wrap_phase(p + 0.5 * TAU) - 0.5 * TAU
}

/// As `ambiguity`: c/(2f) of frequency `f`, m.
#[inline(always)]
fn ambiguity(tp: &GpuTofParams, f: usize) -> f32 {
    SPEED_OF_LIGHT / (2.0 * tp.frequencies[f])
}

/// As `phase_of`: 4π f d / c in [0, 2π).
#[inline(always)]
fn phase_of(tp: &GpuTofParams, f: usize, d: f32) -> f32 {
    wrap_phase(2.0 * TAU * tp.frequencies[f] * d / SPEED_OF_LIGHT)
}

/// `make_rays`: bindings (params, rays, hits, materials, state, acc, surface, …).
pub fn make_rays(_n: u32, b: &mut [CpuBinding]) {
    let [params, rays, _, _, state, acc, surface, ..] = b else { panic!("tof group has 15 bindings") };
    let tp: GpuTofParams = params.uniform();
    let count = sub_ray_count(&tp);
    let (n, f) = (tp.samples, tp.intrinsics);
    let sw = tp.width * n;
    let origin = [tp.origin[0], tp.origin[1], tp.origin[2]];
    rays.slice_mut::<GpuRay>()[..count].par_iter_mut().enumerate().with_min_len(1024).for_each(|(i, r)| {
        let i = i as u32;
        let x = (((i % sw) as f32 + 0.5) / n as f32 - f[2]) / f[0];
        let y = (((i / sw) as f32 + 0.5) / n as f32 - f[3]) / f[1];
        let d = normalize(xyz(tp.axis_x) * x + xyz(tp.axis_y) * y + xyz(tp.axis_z));
        *r = GpuRay::new(origin, d.to_array(), 0.0, f32::INFINITY);
    });
    state.slice_mut::<[f32; 4]>()[..count].fill([0.0, 1.0, 0.0, 0.0]);
    acc.slice_mut::<[f32; 2]>()[..count * ACC_STRIDE].fill([0.0; 2]);
    surface.slice_mut::<[f32; 4]>()[..2 * count].fill([0.0; 4]);
}

/// As `direct_amplitude`: gain × albedo `rho` × (Lambertian + specular lobe) / r² × T², per
/// sub-ray, 0 below the smallest normal float. Without a specular part the lobe adds 0·lobe = 0:
/// the same value without `pow`.
#[inline(always)]
fn direct_amplitude(tp: &GpuTofParams, m: &GpuMaterial, rho: f32, cos_inc: f32, range: f32, st: [f32; 4]) -> f32 {
    let cos2 = 2.0 * cos_inc * cos_inc - 1.0;
    let lobe = if m.specularity == 0.0 { 0.0 } else { cos2.max(0.0).powf(m.specular_exponent) };
    let angular = (1.0 - m.specularity) * cos_inc + m.specularity * lobe;
    let footprint = (tp.samples * tp.samples) as f32;
    flush_subnormal(tp.gain * st[1] * st[1] * rho * angular / (range * range) / footprint)
}

/// One invocation of `accumulate`: sub-ray `r`'s hit `h` into its phasors `acc`, its state,
/// and the surface its path ends on.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn accumulate_one(
    tp: &GpuTofParams,
    materials: &[GpuMaterial],
    tex: &TextureData,
    h: &GpuHit,
    r: &mut GpuRay,
    st: &mut [f32; 4],
    acc: &mut [[f32; 2]],
    surface: &mut [[f32; 4]],
) {
    let s = *st;
    if h.prim == NO_HIT || s[1] <= 0.0 {
        *st = [s[0], 0.0, 0.0, 0.0];
        r.tmax = 0.0;
        return;
    }
    let range = s[0] + h.t;
    let m = &materials[h.material as usize];
    let d = v3(r.dir);
    let rho = albedo(tex, materials, h, v3(r.origin) + d * h.t);
    let a = direct_amplitude(tp, m, rho, v3(h.normal).dot(d).abs(), range, s);
    for (f, p) in acc.iter_mut().enumerate().take((tp.freq_count as usize).min(MAX_FREQS)) {
        let phi = phase_of(tp, f, range);
        let (sin, cos) = sin_cos(phi);
        *p = (Vec2::from_array(*p) + a * Vec2::new(cos, sin)).to_array();
    }
    acc[MAX_FREQS][0] += a;
    if m.transmission > 0.0 && tp.layer + 1 < tp.layers {
        r.origin = (v3(r.origin) + d * (h.t + PASS_THROUGH)).to_array();
        *st = [range + PASS_THROUGH, s[1] * m.transmission, 0.0, 0.0];
    } else {
        let p = v3(r.origin) + d * h.t;
        surface[0] = [p.x, p.y, p.z, s[1] * rho];
        surface[1] = [h.normal[0], h.normal[1], h.normal[2], 0.0];
        r.tmax = 0.0;
        *st = [range, 0.0, 0.0, 0.0];
    }
}

/// `accumulate`: bindings (params, rays, hits, materials, state, acc, surface, …).
pub fn accumulate(_n: u32, b: &mut [CpuBinding]) {
    let [params, rays, hits, materials, state, acc, surface, _, _, _, _, _, textures, texels, prim_uv] = b else {
        panic!("tof group has 15 bindings")
    };
    let tex = TextureData::from_bindings(textures, texels, prim_uv);
    let tp: GpuTofParams = params.uniform();
    let count = sub_ray_count(&tp);
    let (hits, materials) = (&hits.slice::<GpuHit>()[..count], materials.slice::<GpuMaterial>());
    let rays = &mut rays.slice_mut::<GpuRay>()[..count];
    let state = &mut state.slice_mut::<[f32; 4]>()[..count];
    let acc = &mut acc.slice_mut::<[f32; 2]>()[..count * ACC_STRIDE];
    let surface = &mut surface.slice_mut::<[f32; 4]>()[..2 * count];
    rays.par_iter_mut()
        .zip(state.par_iter_mut())
        .zip(acc.par_chunks_mut(ACC_STRIDE))
        .zip(surface.par_chunks_mut(2))
        .zip(hits.par_iter())
        .with_min_len(1024)
        .for_each(|((((r, st), a), s), h)| accumulate_one(&tp, materials, &tex, h, r, st, a, s));
}

/// As `sample_sub_ray`: the sub-ray of `pixel` that multipath sample `j` starts from.
#[inline(always)]
fn sample_sub_ray(tp: &GpuTofParams, pixel: u32, j: u32) -> usize {
    let n = tp.samples;
    let s = j % (n * n);
    let (x, y) = (pixel % tp.width, pixel / tp.width);
    ((y * n + s / n) * (tp.width * n) + x * n + s % n) as usize
}

/// As `cosine_direction`: a cosine-weighted direction about unit `nrm` from uniforms u1, u2.
#[inline(always)]
pub fn cosine_direction(nrm: Vec3, u1: f32, u2: f32) -> Vec3 {
    let s = if nrm.z >= 0.0 { 1.0 } else { -1.0 };
    let a = -1.0 / (s + nrm.z);
    let b = nrm.x * nrm.y * a;
    let t = Vec3::new(1.0 + s * nrm.x * nrm.x * a, s * b, -s * nrm.x);
    let bt = Vec3::new(b, s + nrm.y * nrm.y * a, -nrm.y);
    let r = u1.sqrt();
    let phi = TAU * u2;
    normalize(t * (r * phi.cos()) + bt * (r * phi.sin()) + nrm * (1.0 - u1).max(0.0).sqrt())
}

/// `make_bounce_rays`: bindings (params, …, surface, bounces, …).
pub fn make_bounce_rays(_n: u32, b: &mut [CpuBinding]) {
    let [params, _, _, _, _, _, surface, bounces, ..] = b else { panic!("tof group has 15 bindings") };
    let tp: GpuTofParams = params.uniform();
    let m = tp.multipath_rays;
    let count = (tp.width * tp.height * m) as usize;
    let surface = surface.slice::<[f32; 4]>();
    bounces.slice_mut::<GpuRay>()[..count].par_iter_mut().enumerate().with_min_len(1024).for_each(|(i, r)| {
        let i = i as u32;
        let (pixel, j) = (i / m, i % m);
        let sub = sample_sub_ray(&tp, pixel, j);
        let p = surface[2 * sub];
        let nrm = xyz(surface[2 * sub + 1]);
        if p[3] <= 0.0 {
            *r = GpuRay::new([tp.origin[0], tp.origin[1], tp.origin[2]], xyz(tp.axis_z).to_array(), 0.0, 0.0);
            return;
        }
        let key = rng_key(tp.seed, tp.frame, tp.sensor, pixel);
        let u1 = rng_uniform(key, BOUNCE_DRAWS + 2 * j);
        let u2 = rng_uniform(key, BOUNCE_DRAWS + 2 * j + 1);
        let o = xyz(p) + nrm * 1e-4;
        *r = GpuRay::new(o.to_array(), cosine_direction(nrm, u1, u2).to_array(), 0.0, f32::INFINITY);
    });
}

/// `make_visibility_rays`: bindings (params, …, bounces, bounce_hits, lights, …).
pub fn make_visibility_rays(_n: u32, b: &mut [CpuBinding]) {
    let [params, _, _, _, _, _, _, bounces, bounce_hits, lights, ..] = b else { panic!("tof group has 15 bindings") };
    let tp: GpuTofParams = params.uniform();
    let count = (tp.width * tp.height * tp.multipath_rays) as usize;
    let (bounces, bounce_hits) = (&bounces.slice::<GpuRay>()[..count], &bounce_hits.slice::<GpuHit>()[..count]);
    let towards = xyz(tp.origin);
    lights.slice_mut::<GpuRay>()[..count]
        .par_iter_mut()
        .zip(bounces.par_iter().zip(bounce_hits))
        .with_min_len(1024)
        .for_each(|(l, (r, h))| *l = shadow_ray_to(r, h, towards));
}

/// As `lit`: whether the emitter, which floods the camera's field of view, lights `q`.
#[inline(always)]
fn lit(tp: &GpuTofParams, q: Vec3) -> bool {
    let v = q - xyz(tp.origin);
    let z = v.dot(xyz(tp.axis_z));
    if z <= 0.0 {
        return false;
    }
    let f = tp.intrinsics;
    let u = f[0] * v.dot(xyz(tp.axis_x)) / z + f[2];
    let w = f[1] * v.dot(xyz(tp.axis_y)) / z + f[3];
    u >= 0.0 && u <= tp.width as f32 && w >= 0.0 && w <= tp.height as f32
}

/// What `resolve` reads besides the parameters.
struct ResolveInput<'a> {
    materials: &'a [GpuMaterial],
    tex: TextureData<'a>,
    acc: &'a [[f32; 2]],
    surface: &'a [[f32; 4]],
    bounces: &'a [GpuRay],
    bounce_hits: &'a [GpuHit],
    light_hits: &'a [GpuHit],
}

/// One invocation of `resolve`: pixel `i`.
#[inline(always)]
fn resolve_pixel(tp: &GpuTofParams, inp: &ResolveInput, i: u32) -> GpuTofPixel {
    let n = tp.samples;
    let nf = (tp.freq_count as usize).min(MAX_FREQS);
    let (x, y) = (i % tp.width, i / tp.width);
    let mut ph = [Vec2::ZERO; MAX_FREQS];
    let mut offset = 0.0f32;
    for sy in 0..n {
        for sx in 0..n {
            let s = ((y * n + sy) * (tp.width * n) + x * n + sx) as usize * ACC_STRIDE;
            for (f, p) in ph.iter_mut().enumerate().take(nf) {
                *p += Vec2::from_array(inp.acc[s + f]);
            }
            offset += inp.acc[s + MAX_FREQS][0];
        }
    }
    let origin = xyz(tp.origin);
    let m = tp.multipath_rays.min(MAX_MULTIPATH);
    for j in 0..m {
        let b = (i * tp.multipath_rays + j) as usize;
        let h = &inp.bounce_hits[b];
        if h.prim == NO_HIT || inp.light_hits[b].prim != NO_HIT {
            continue;
        }
        let ray = &inp.bounces[b];
        let q = v3(ray.origin) + v3(ray.dir) * h.t;
        let to_cam = origin - q;
        if !lit(tp, q) {
            continue;
        }
        let p = inp.surface[2 * sample_sub_ray(tp, i, j)];
        let dq = to_cam.length();
        let cos_q = v3(h.normal).dot(to_cam).abs() / dq;
        let path = dq + h.t + (xyz(p) - origin).length();
        let a = tp.gain * p[3] * albedo(&inp.tex, inp.materials, h, q) * cos_q / (dq * dq) / m as f32;
        for (f, v) in ph.iter_mut().enumerate().take(nf) {
            let (sin, cos) = sin_cos(phase_of(tp, f, 0.5 * path));
            *v += a * Vec2::new(cos, sin);
        }
        offset += a;
    }
    let key = rng_key(tp.seed, tp.frame, tp.sensor, i);
    let base = tp.ambient + offset;
    let mut saturated = false;
    let mut dist = [0.0f32; MAX_FREQS];
    let mut amp = [0.0f32; MAX_FREQS];
    let mut amp_min = f32::INFINITY;
    let mut amp_sum = 0.0f32;
    let mut hi = 0usize;
    for f in 0..nf {
        let mut taps = [base + ph[f].x, base - ph[f].y, base - ph[f].x, base + ph[f].y];
        let (pair0, pair1) = (rng_normal_pair(key, 2 * f as u32), rng_normal_pair(key, 2 * f as u32 + 1));
        let noise = [pair0.0, pair0.1, pair1.0, pair1.1];
        for (tap, n) in taps.iter_mut().zip(noise) {
            let clean = *tap;
            let t = clean + (clean.max(0.0) + tp.read_noise * tp.read_noise).sqrt() * n;
            if t >= tp.full_well {
                saturated = true;
            }
            *tap = t.max(0.0).min(tp.full_well);
        }
        let c = taps[0] - taps[2];
        let s = taps[3] - taps[1];
        amp[f] = 0.5 * (c * c + s * s).sqrt();
        dist[f] = wrap_phase(s.atan2(c)) / TAU * ambiguity(tp, f);
        amp_min = amp_min.min(amp[f]);
        amp_sum += amp[f];
        if tp.frequencies[f] > tp.frequencies[hi] {
            hi = f;
        }
    }
    let r_hi = ambiguity(tp, hi);
    let mut best_cost = f32::INFINITY;
    let mut best = dist[hi];
    // The candidates' costs CHUNK at a time with the candidates as the vector lanes (each summed
    // over the frequencies in order, as the shader's loop), then scanned in order.
    const CHUNK: usize = 16;
    let candidates = tp.candidates.min(MAX_CANDIDATES) as usize;
    for w0 in (0..candidates).step_by(CHUNK) {
        let cand: [f32; CHUNK] = std::array::from_fn(|l| dist[hi] + (w0 + l) as f32 * r_hi);
        let mut cost = [0.0f32; CHUNK];
        for (f, &df) in dist.iter().enumerate().take(nf) {
            let ra = ambiguity(tp, f);
            for l in 0..CHUNK {
                let e = wrap_signed(TAU * (df - cand[l]) / ra);
                cost[l] += e * e;
            }
        }
        for l in 0..CHUNK.min(candidates - w0) {
            if cost[l] < best_cost {
                best_cost = cost[l];
                best = cand[l];
            }
        }
    }
    let mut unwrapped = [0.0f32; MAX_FREQS];
    let (mut sum_w, mut sum_wd) = (0.0f32, 0.0f32);
    for f in 0..nf {
        let ra = ambiguity(tp, f);
        unwrapped[f] = dist[f] + ((best - dist[f]) / ra).round_ties_even() * ra;
        let w = amp[f] * tp.frequencies[f] / tp.frequencies[hi];
        sum_w += w * w;
        sum_wd += w * w * unwrapped[f];
    }
    let d = if sum_w > 0.0 { sum_wd / sum_w } else { best };
    let mut res = 0.0f32;
    for (f, &u) in unwrapped.iter().enumerate().take(nf) {
        let e = TAU * (u - d) / ambiguity(tp, f);
        res += e * e;
    }
    let confidence = (1.0 - (res / nf as f32).sqrt() / (0.25 * TAU)).max(0.0);
    let status = if saturated {
        SATURATED
    } else if amp_min < tp.min_amplitude {
        LOW_AMPLITUDE
    } else if confidence < tp.min_confidence {
        LOW_CONFIDENCE
    } else if d < tp.min_range || d > tp.max_range {
        OUT_OF_RANGE
    } else {
        VALID
    };
    let fi = tp.intrinsics;
    let ox = (x as f32 + 0.5 - fi[2]) / fi[0];
    let oy = (y as f32 + 0.5 - fi[3]) / fi[1];
    let depth = if status == VALID { d / (ox * ox + oy * oy + 1.0).sqrt() } else { f32::NAN };
    GpuTofPixel { depth, distance: d, amplitude: amp_sum / nf as f32, confidence, status, _pad: [0; 3] }
}

/// `resolve`: bindings (params, rays, hits, materials, state, acc, surface, bounces,
/// bounce_hits, lights, light_hits, pixels, textures, texels, prim_uv).
pub fn resolve(_n: u32, b: &mut [CpuBinding]) {
    let [params, _, _, materials, _, acc, surface, bounces, bounce_hits, _, light_hits, pixels, textures, texels, prim_uv] =
        b
    else {
        panic!("tof group has 15 bindings")
    };
    let tp: GpuTofParams = params.uniform();
    let inp = ResolveInput {
        materials: materials.slice(),
        tex: TextureData::from_bindings(textures, texels, prim_uv),
        acc: acc.slice(),
        surface: surface.slice(),
        bounces: bounces.slice(),
        bounce_hits: bounce_hits.slice(),
        light_hits: light_hits.slice(),
    };
    let count = (tp.width * tp.height) as usize;
    const PIXELS: usize = 256;
    pixels.slice_mut::<GpuTofPixel>()[..count]
        .par_chunks_mut(PIXELS)
        .enumerate()
        .for_each(|(k, out)| resolve_pixels(&tp, &inp, k * PIXELS, out));
}

with_isa!(resolve_pixels(tp: &GpuTofParams, inp: &ResolveInput, first: usize, out: &mut [GpuTofPixel]) {
    for (k, px) in out.iter_mut().enumerate() {
        *px = resolve_pixel(tp, inp, (first + k) as u32);
    }
});
