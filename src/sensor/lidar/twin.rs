//! Twin of `src/sensor/lidar/lidar.wgsl`: beams → sub-rays over the beam footprint at each beam's
//! firing pose; hits → echoes (with continuation through transmissive surfaces); echoes →
//! returns (pulsed: sorted, merged, selected; phase shift: phasor sum, wrap, unwrapping).

use glam::{Vec2, Vec3, Vec4};
use rayon::prelude::*;

use crate::cpu::rng::{rng_key, rng_normal, rng_uniform};
use crate::engine::CpuBinding;
use crate::layout::{GpuHit, GpuMaterial, GpuRay, NO_HIT};
use crate::sensor::lidar::layout::{GpuLidarBeam, GpuLidarEcho, GpuLidarOut, GpuLidarParams, GpuPoseSample};
use crate::sensor::shared::twin::{flush_subnormal, normalize, v3};

const SPEED_OF_LIGHT: f32 = crate::sensor::shared::physics::SPEED_OF_LIGHT as f32;
const TAU: f32 = 6.2831853;
const GOLDEN_ANGLE: f32 = 2.3999632;
/// Sub-rays × layers a beam can hold (32 × 3).
const MAX_ECHOES: usize = 96;
/// Step past a transmissive surface before continuing, m.
const PASS_THROUGH: f32 = 1e-4;
/// Most sub-rays per beam (the configuration's bound).
const MAX_SUBRAYS: usize = 32;

/// WGSL's `mix(a, b, s)`: a·(1 − s) + b·s.
#[inline(always)]
fn mix4(a: Vec4, b: Vec4, s: f32) -> Vec4 {
    a * (1.0 - s) + b * s
}

/// As `quat_rotate` in the shader.
#[inline(always)]
pub fn quat_rotate(q: Vec4, v: Vec3) -> Vec3 {
    let qv = q.truncate();
    let t = 2.0 * qv.cross(v);
    v + q.w * t + qv.cross(t)
}

/// The sensor world pose at `t` s after the scan start (rotation, position), as `pose_at`.
#[inline]
pub fn pose_at(lp: &GpuLidarParams, poses: &[GpuPoseSample], t: f32) -> (Vec4, Vec4) {
    let f = (t / lp.pose_dt).clamp(0.0, (lp.pose_count - 1) as f32);
    let i = (f.floor() as u32).min(lp.pose_count - 2);
    let s = f - i as f32;
    let (a, b) = (&poses[i as usize], &poses[i as usize + 1]);
    let qa = Vec4::from_array(a.rotation);
    let mut qb = Vec4::from_array(b.rotation);
    if qa.dot(qb) < 0.0 {
        qb = -qb;
    }
    let q = mix4(qa, qb, s);
    (q / q.length(), mix4(Vec4::from_array(a.position), Vec4::from_array(b.position), s))
}

/// As `beam_direction`.
#[inline(always)]
pub fn beam_direction(b: &GpuLidarBeam) -> Vec3 {
    let ce = b.elevation.cos();
    Vec3::new(ce * b.azimuth.cos(), ce * b.azimuth.sin(), b.elevation.sin())
}

/// As `sub_radius2`: normalised radius² of sub-ray `s` of `n` on the sunflower disk.
#[inline(always)]
pub fn sub_radius2(s: u32, n: u32) -> f32 {
    if n <= 1 {
        return 0.0;
    }
    (s as f32 + 0.5) / n as f32
}

/// As `sub_weight`: Gaussian footprint weight normalised over the `n` sub-rays.
pub fn sub_weight(s: u32, n: u32) -> f32 {
    let mut total = 0.0f32;
    for k in 0..n {
        total += (-2.0 * sub_radius2(k, n)).exp();
    }
    (-2.0 * sub_radius2(s, n)).exp() / total
}

/// Invocation `i = beam · n + s` of `make_rays` for the `n` sub-rays of beam `b` at once
/// (the per-beam values, the same for each of its invocations, are computed once):
/// `weights[s]` is `sub_weight(s, n)`.
#[inline]
fn beam_rays(
    lp: &GpuLidarParams,
    poses: &[GpuPoseSample],
    b: &GpuLidarBeam,
    weights: &[f32],
    rays: &mut [GpuRay],
    state: &mut [[f32; 4]],
) {
    let n = lp.subrays;
    let c = beam_direction(b);
    let axis = if c.z.abs() > 0.9 { Vec3::X } else { Vec3::Z };
    let u = normalize(c.cross(axis));
    let v = c.cross(u);
    let spin = TAU * rng_uniform(rng_key(lp.seed, lp.frame, lp.sensor, b.index), 7);
    let (rotation, position) = pose_at(lp, poses, b.time);
    for (s, (r, st)) in rays.iter_mut().zip(state.iter_mut()).enumerate() {
        let s = s as u32;
        let alpha = sub_radius2(s, n).sqrt() * 0.5 * lp.divergence;
        let beta = s as f32 * GOLDEN_ANGLE + spin;
        let d_sensor = normalize(c * alpha.cos() + (u * beta.cos() + v * beta.sin()) * alpha.sin());
        let d = normalize(quat_rotate(rotation, d_sensor));
        *r = GpuRay::new(position.truncate().to_array(), d.to_array(), 0.0, f32::INFINITY);
        *st = [0.0, 1.0, weights[s as usize], 0.0];
    }
}

/// `make_rays`: bindings (params, beams, poses, rays, hits, materials, state, echoes, outs).
pub fn make_rays(_n: u32, b: &mut [CpuBinding]) {
    let [params, beams, poses, rays, _hits, _materials, state, ..] = b else { panic!("lidar group has 9 bindings") };
    let lp: GpuLidarParams = params.uniform();
    let n = lp.subrays as usize;
    let count = lp.beam_count as usize * n;
    let (beams, poses) = (&beams.slice::<GpuLidarBeam>()[..lp.beam_count as usize], poses.slice::<GpuPoseSample>());
    let mut weights = [0.0f32; MAX_SUBRAYS];
    for (s, w) in weights.iter_mut().enumerate().take(n) {
        *w = sub_weight(s as u32, lp.subrays);
    }
    let weights = &weights[..n];
    let rays = &mut rays.slice_mut::<GpuRay>()[..count];
    let state = &mut state.slice_mut::<[f32; 4]>()[..count];
    // Beams in runs of 64 per task: enough to amortise the task, few enough to balance.
    let per_task = 64;
    rays.par_chunks_mut(n * per_task).zip(state.par_chunks_mut(n * per_task)).zip(beams.par_chunks(per_task)).for_each(
        |((rays, state), beams)| {
            for ((r, st), b) in rays.chunks_mut(n).zip(state.chunks_mut(n)).zip(beams) {
                beam_rays(&lp, poses, b, weights, r, st);
            }
        },
    );
}

/// As `echo_amplitude`: reflectivity × (Lambertian + specular lobe toward the sensor) / r²,
/// two-way atmospheric loss, two-way throughput, footprint weight; 0 below the smallest
/// normal float.
#[inline(always)]
pub fn echo_amplitude(lp: &GpuLidarParams, m: &GpuMaterial, cos_inc: f32, range: f32, st: [f32; 4]) -> f32 {
    let cos2 = 2.0 * cos_inc * cos_inc - 1.0;
    // Without a specular part the lobe adds 0·lobe = 0, and without extinction the loss is
    // exp(0) = 1: the same values without the `pow` and `exp`.
    let lobe = if m.specularity == 0.0 { 0.0 } else { cos2.max(0.0).powf(m.specular_exponent) };
    let angular = (1.0 - m.specularity) * cos_inc + m.specularity * lobe;
    let loss = if lp.extinction == 0.0 { 1.0 } else { (-2.0 * lp.extinction * range).exp() };
    let a = st[2] * st[1] * st[1] * m.reflectivity * angular * loss / (range * range);
    flush_subnormal(a)
}

/// One invocation of `accumulate`: the echo of sub-ray `r`'s hit `h`, and its continuation.
#[inline(always)]
fn accumulate_one(
    lp: &GpuLidarParams,
    materials: &[GpuMaterial],
    h: &GpuHit,
    r: &mut GpuRay,
    st: &mut [f32; 4],
    echo: &mut GpuLidarEcho,
) {
    let s = *st;
    if h.prim == NO_HIT || s[1] <= 0.0 {
        *echo = GpuLidarEcho { range: 0.0, amplitude: 0.0, prim: NO_HIT, _pad: 0 };
        *st = [s[0], 0.0, s[2], 0.0];
        r.tmax = 0.0;
        return;
    }
    let range = s[0] + h.t;
    let m = &materials[h.material as usize];
    let d = v3(r.dir);
    let amplitude = echo_amplitude(lp, m, v3(h.normal).dot(d).abs(), range, s);
    *echo = GpuLidarEcho { range, amplitude, prim: h.prim, _pad: 0 };
    if m.transmission > 0.0 && lp.layer + 1 < lp.layers {
        r.origin = (v3(r.origin) + d * (h.t + PASS_THROUGH)).to_array();
        *st = [range + PASS_THROUGH, s[1] * m.transmission, s[2], 0.0];
    } else {
        r.tmax = 0.0;
        *st = [range, 0.0, s[2], 0.0];
    }
}

/// `accumulate`: bindings (params, beams, poses, rays, hits, materials, state, echoes, outs).
pub fn accumulate(_n: u32, b: &mut [CpuBinding]) {
    let [params, _beams, _poses, rays, hits, materials, state, echoes, _outs] = b else {
        panic!("lidar group has 9 bindings")
    };
    let lp: GpuLidarParams = params.uniform();
    let count = (lp.beam_count * lp.subrays) as usize;
    let (hits, materials) = (&hits.slice::<GpuHit>()[..count], materials.slice::<GpuMaterial>());
    let rays = &mut rays.slice_mut::<GpuRay>()[..count];
    let state = &mut state.slice_mut::<[f32; 4]>()[..count];
    let e0 = lp.layer as usize * count;
    let echoes = &mut echoes.slice_mut::<GpuLidarEcho>()[e0..e0 + count];
    rays.par_iter_mut()
        .zip(state.par_iter_mut())
        .zip(echoes.par_iter_mut())
        .zip(hits.par_iter())
        .with_min_len(1024)
        .for_each(|(((r, st), e), h)| accumulate_one(&lp, materials, h, r, st, e));
}

/// As `report`: REP 118 classification after quantisation to the range resolution (WGSL's
/// `round` rounds half to even).
#[inline(always)]
pub fn report(lp: &GpuLidarParams, range: f32) -> f32 {
    let mut r = range;
    if lp.resolution > 0.0 {
        r = (r / lp.resolution).round_ties_even() * lp.resolution;
    }
    if r < lp.min_range {
        return f32::NEG_INFINITY;
    }
    if r > lp.max_range {
        return f32::INFINITY;
    }
    r
}

/// As `wrap_phase`: `p` into [0, 2π).
#[inline(always)]
pub fn wrap_phase(p: f32) -> f32 {
    p - TAU * (p / TAU).floor()
}

/// As `phasor`: the phasor sum of the echoes at modulation frequency `f` (amplitude, phase).
#[inline]
pub fn phasor(f: f32, er: &[f32], ea: &[f32]) -> Vec2 {
    let mut s = Vec2::ZERO;
    let k = 2.0 * TAU * f / SPEED_OF_LIGHT;
    for (r, a) in er.iter().zip(ea) {
        let phi = wrap_phase(k * r);
        s += *a * Vec2::new(phi.cos(), phi.sin());
    }
    Vec2::new(s.length(), wrap_phase(s.y.atan2(s.x)))
}

/// As `phase_range`: (reported range, amplitude) of phase-shift ranging over the sorted
/// echoes.
pub fn phase_range(lp: &GpuLidarParams, key: u32, er: &[f32], ea: &[f32]) -> Vec2 {
    let p1 = phasor(lp.modulation_hz, er, ea);
    if er.is_empty() || p1.x < lp.threshold {
        return Vec2::new(f32::NAN, 0.0);
    }
    let sigma = lp.phase_noise * (lp.threshold / p1.x).sqrt();
    let phi1 = wrap_phase(p1.y + sigma * rng_normal(key, 0));
    let ra1 = SPEED_OF_LIGHT / (2.0 * lp.modulation_hz);
    let mut d = phi1 / TAU * ra1;
    if lp.modulation2_hz > 0.0 {
        let p2 = phasor(lp.modulation2_hz, er, ea);
        let phi2 = wrap_phase(p2.y + lp.phase_noise * (lp.threshold / p2.x.max(1e-30)).sqrt() * rng_normal(key, 1));
        let wraps = ((lp.max_range / ra1).ceil() as u32).wrapping_add(1);
        let mut best = 1e9f32;
        let mut best_d = d;
        for w in 0..wraps.min(4096) {
            let cand = d + w as f32 * ra1;
            let pred = wrap_phase(2.0 * TAU * lp.modulation2_hz * cand / SPEED_OF_LIGHT);
            let diff = (wrap_phase(pred - phi2 + 0.5 * TAU) - 0.5 * TAU).abs();
            if diff < best {
                best = diff;
                best_d = cand;
            }
        }
        d = best_d;
    }
    Vec2::new(report(lp, d), p1.x)
}

/// One invocation of `form_returns`: beam `bi`'s echoes (`echoes[l · count + bi · subrays +
/// s]`) → its returns.
fn beam_returns(lp: &GpuLidarParams, bi: usize, b: &GpuLidarBeam, echoes: &[GpuLidarEcho]) -> GpuLidarOut {
    let count = (lp.beam_count * lp.subrays) as usize;
    let sub = lp.subrays as usize;
    // Range and amplitude of each echo, and of each the triangle, range and amplitude of its
    // strongest part (merging sums echoes; the label is the strongest part's).
    let mut er = [0.0f32; MAX_ECHOES];
    let mut ea = [0.0f32; MAX_ECHOES];
    let mut ep = [NO_HIT; MAX_ECHOES];
    let mut n = 0usize;
    for l in 0..lp.layers as usize {
        let base = l * count + bi * sub;
        for e in &echoes[base..base + sub] {
            if e.amplitude > 0.0 && n < MAX_ECHOES {
                // Insertion by range keeps the list sorted.
                let mut j = n;
                while j > 0 && er[j - 1] > e.range {
                    er[j] = er[j - 1];
                    ea[j] = ea[j - 1];
                    ep[j] = ep[j - 1];
                    j -= 1;
                }
                er[j] = e.range;
                ea[j] = e.amplitude;
                ep[j] = e.prim;
                n += 1;
            }
        }
    }
    let (mut es, mut em) = (er, ea);
    let key = rng_key(lp.seed, lp.frame, lp.sensor, b.index);
    let dir = beam_direction(b);
    let mut out = GpuLidarOut {
        p0: [f32::NAN; 4],
        p1: [f32::NAN; 4],
        range: [f32::NAN; 2],
        count: 0,
        _pad: 0,
        prim: [NO_HIT; 2],
        surface: [f32::NAN; 2],
    };
    if lp.ranging == 1 {
        let pr = phase_range(lp, key, &er[..n], &ea[..n]);
        out.range[0] = pr.x;
        out.p0 = (dir * pr.x).extend(pr.y).to_array();
        out.count = if pr.y > 0.0 { 1 } else { 0 };
        if out.count > 0 {
            // A phasor sum of every echo: the surface is the strongest echo's.
            let mut k = 0;
            for j in 1..n {
                if ea[j] > ea[k] {
                    k = j;
                }
            }
            out.prim[0] = ep[k];
            out.surface[0] = er[k];
        }
        return out;
    }
    // Pulsed: merge echoes the pulse cannot separate (amplitude-weighted range), drop the
    // ones below the detection threshold, then pick the reported returns.
    let mut nc = 0usize;
    let mut last = -1e30f32;
    for j in 0..n {
        let (rj, aj) = (er[j], ea[j]);
        if nc > 0 && rj - last < lp.min_separation {
            let a = ea[nc - 1] + aj;
            er[nc - 1] = (er[nc - 1] * ea[nc - 1] + rj * aj) / a;
            ea[nc - 1] = a;
            if em[j] > em[nc - 1] {
                ep[nc - 1] = ep[j];
                es[nc - 1] = es[j];
                em[nc - 1] = em[j];
            }
        } else {
            er[nc] = rj;
            ea[nc] = aj;
            ep[nc] = ep[j];
            es[nc] = es[j];
            em[nc] = em[j];
            nc += 1;
        }
        last = rj;
    }
    let mut kept = 0usize;
    for j in 0..nc {
        if ea[j] >= lp.threshold {
            er[kept] = er[j];
            ea[kept] = ea[j];
            ep[kept] = ep[j];
            es[kept] = es[j];
            kept += 1;
        }
    }
    if kept == 0 {
        return out;
    }
    let mut strongest = 0usize;
    for j in 1..kept {
        if ea[j] > ea[strongest] {
            strongest = j;
        }
    }
    let mut first = strongest;
    let mut second = None;
    if lp.returns == 0 {
        first = 0;
    } else if lp.returns == 2 {
        first = kept - 1;
    } else if lp.returns == 3 && kept > 1 {
        let mut s2 = kept - 1;
        if s2 == strongest {
            s2 = if strongest != 0 { 0 } else { 1 };
            for j in 0..kept {
                if j != strongest && ea[j] > ea[s2] {
                    s2 = j;
                }
            }
        }
        second = Some(s2);
    }
    let r0 = report(lp, er[first] + lp.range_noise * rng_normal(key, 0));
    out.range[0] = r0;
    out.p0 = (dir * r0).extend(ea[first]).to_array();
    out.count = 1;
    out.prim[0] = ep[first];
    out.surface[0] = es[first];
    if let Some(s) = second {
        let r1 = report(lp, er[s] + lp.range_noise * rng_normal(key, 1));
        out.range[1] = r1;
        out.p1 = (dir * r1).extend(ea[s]).to_array();
        out.count = 2;
        out.prim[1] = ep[s];
        out.surface[1] = es[s];
    }
    out
}

/// `form_returns`: bindings (params, beams, poses, rays, hits, materials, state, echoes, outs).
pub fn form_returns(_n: u32, b: &mut [CpuBinding]) {
    let [params, beams, _poses, _rays, _hits, _materials, _state, echoes, outs] = b else {
        panic!("lidar group has 9 bindings")
    };
    let lp: GpuLidarParams = params.uniform();
    let nb = lp.beam_count as usize;
    let (beams, echoes) = (&beams.slice::<GpuLidarBeam>()[..nb], echoes.slice::<GpuLidarEcho>());
    outs.slice_mut::<GpuLidarOut>()[..nb]
        .par_iter_mut()
        .enumerate()
        .with_min_len(256)
        .for_each(|(bi, o)| *o = beam_returns(&lp, bi, &beams[bi], echoes));
}
