//! Twin of `src/sensor/sonar/sonar.wgsl`: rays over each emitter's beam, the live echoes of every hit
//! at every receiver (counted, prefix-summed and written compactly), their binning into the
//! fixed-point envelopes, and the specular continuation of the paths.

use std::sync::atomic::{AtomicU32, Ordering};

use glam::Vec3;
use rayon::prelude::*;

use crate::cpu::rng::{rng_key, rng_uniform};
use crate::engine::CpuBinding;
use crate::layout::{GpuHit, GpuMaterial, GpuRay, NO_HIT};
use crate::sensor::shared::math::{acos_p, bessel_j1, exp_p, sin_cos};
use crate::sensor::shared::twin::{v3, xyz};
use crate::sensor::sonar::layout::{GpuSonarParams, GpuTransducer};

const TAU: f32 = 6.2831853;
const GOLDEN_ANGLE: f32 = 2.3999632;
const SURFACE_OFFSET: f32 = 1e-4;
/// Fixed-point scale of the envelope: units per threshold.
pub const ENVELOPE_SCALE: f32 = 1024.0;
/// Paths per block of the prefix sum.
pub const SCAN_BLOCK: u32 = 256;

/// v / |v|, as `unit`.
#[inline(always)]
fn unit(v: Vec3) -> Vec3 {
    v / v.length()
}

/// Pressure directivity D(θ): the piston's 2·J1(x)/x or the cos² lobe.
#[inline]
pub fn directivity(sp: &GpuSonarParams, theta: f32) -> f32 {
    if theta > sp.max_angle {
        return 0.0;
    }
    if sp.beam == 1 {
        if theta >= sp.half_angle {
            return 0.0;
        }
        let c = sin_cos(0.5 * 3.14159265 * theta / sp.half_angle).1;
        return c * c;
    }
    let x = sp.ka * sin_cos(theta).0;
    if x.abs() < 1e-4 {
        return 1.0;
    }
    2.0 * bessel_j1(x) / x
}

/// The bindings every sonar pass reads.
struct Inputs<'a> {
    sp: GpuSonarParams,
    transducers: &'a [GpuTransducer],
    rays: &'a [GpuRay],
    hits: &'a [GpuHit],
    materials: &'a [GpuMaterial],
    paths: &'a [[f32; 4]],
}

impl<'a> Inputs<'a> {
    fn new(b: &'a [CpuBinding]) -> Inputs<'a> {
        let [params, transducers, rays, hits, materials, paths, ..] = b else { panic!("sonar group has 13 bindings") };
        Inputs {
            sp: params.uniform(),
            transducers: transducers.slice(),
            rays: rays.slice(),
            hits: hits.slice(),
            materials: materials.slice(),
            paths: paths.slice(),
        }
    }

    fn paths_n(&self) -> usize {
        (self.sp.transducers * self.sp.rays) as usize
    }
}

fn scan_blocks_of(paths: usize) -> usize {
    paths.div_ceil(SCAN_BLOCK as usize)
}

/// The ray of path `i` (emitter i / rays, Fibonacci cell i % rays) and its path record.
#[inline]
fn sonar_ray(sp: &GpuSonarParams, transducers: &[GpuTransducer], i: u32) -> (GpuRay, [f32; 4]) {
    let e = i / sp.rays;
    let k = i % sp.rays;
    let t = &transducers[e as usize];
    let key = rng_key(sp.seed, sp.frame, sp.sensor, e);
    let cos_t = 1.0 - (k as f32 + rng_uniform(key, k)) / sp.rays as f32 * (1.0 - sp.cos_max_angle);
    let theta = acos_p(cos_t.clamp(-1.0, 1.0));
    let phi = k as f32 * GOLDEN_ANGLE + TAU * rng_uniform(key, 0xffff);
    let (axis, side) = (xyz(t.axis), xyz(t.side));
    let up = axis.cross(side);
    let (sin_phi, cos_phi) = sin_cos(phi);
    let d = unit(axis * cos_t + (side * cos_phi + up * sin_phi) * sin_cos(theta).0);
    let dtx = directivity(sp, theta);
    let ray = GpuRay::new([t.position[0], t.position[1], t.position[2]], d.to_array(), 0.0, f32::INFINITY);
    (ray, [0.0, dtx * dtx * sp.energy_norm, f32::from_bits(e), 0.0])
}

/// `make_rays`: every emitter's rays and paths.
pub fn make_rays(_n: u32, b: &mut [CpuBinding]) {
    let [params, transducers, rays, _, _, paths, ..] = b else { panic!("sonar group has 13 bindings") };
    let sp: GpuSonarParams = params.uniform();
    let transducers = transducers.slice::<GpuTransducer>();
    let n = (sp.transducers * sp.rays) as usize;
    rays.slice_mut::<GpuRay>()[..n]
        .par_iter_mut()
        .zip(&mut paths.slice_mut::<[f32; 4]>()[..n])
        .enumerate()
        .for_each(|(i, (r, p))| (*r, *p) = sonar_ray(&sp, transducers, i as u32));
}

/// Energy scattered from a hit toward a receiver, as `back_scatter`.
#[inline]
fn back_scatter(
    sp: &GpuSonarParams,
    m: &GpuMaterial,
    mirror: Vec3,
    to_rx: Vec3,
    cos_rx: f32,
    path: f32,
    energy: f32,
) -> f32 {
    let psi = acos_p(mirror.dot(to_rx).clamp(-1.0, 1.0));
    let sigma = m.acoustic_roughness.max(0.01) * 1.5707963;
    let lobe = exp_p(-0.5 * (psi / sigma) * (psi / sigma));
    let drx = directivity(sp, acos_p(cos_rx.clamp(-1.0, 1.0)));
    let absorb = exp_p(-0.23025851 * sp.absorption_db_per_m * path);
    energy * m.acoustic_reflectivity * lobe * drx * drx * absorb / (path * path)
}

/// A path at its hit (energy 0: the path ended), as `Bounce`.
struct Bounce {
    point: Vec3,
    t_emit: f32,
    normal: Vec3,
    length: f32,
    mirror: Vec3,
    energy: f32,
    material: GpuMaterial,
}

#[inline]
fn bounce_of(s: &Inputs, i: usize) -> Bounce {
    let (h, r, p) = (&s.hits[i], &s.rays[i], s.paths[i]);
    let alive = h.prim != NO_HIT && p[1] > 0.0;
    let material = if alive { s.materials[h.material as usize] } else { s.materials[0] };
    let (dir, normal) = (v3(r.dir), v3(h.normal));
    let point = v3(r.origin) + dir * if alive { h.t } else { 0.0 };
    let mirror = dir - 2.0 * dir.dot(normal) * normal;
    let t_emit = s.transducers[p[2].to_bits() as usize].position[3];
    Bounce { point, t_emit, normal, length: p[0] + h.t, mirror, energy: if alive { p[1] } else { 0.0 }, material }
}

/// One echo: energy (0: none) and envelope word.
struct Echo {
    energy: f32,
    word: u32,
}

/// The visibility ray from bounce `b` to receiver `rx_first + c`, as `shadow_to`.
#[inline]
fn shadow_to(s: &Inputs, b: &Bounce, c: u32) -> GpuRay {
    let v = xyz(s.transducers[(s.sp.rx_first + c) as usize].position) - b.point;
    let dist = v.length();
    let u = v / dist.max(1e-6);
    GpuRay::new((b.point + b.normal * SURFACE_OFFSET).to_array(), u.to_array(), 0.0, dist - 2.0 * SURFACE_OFFSET)
}

/// The echo of bounce `b` at receiver `rx_first + c`, as `echo_at`.
#[inline]
fn echo_at(s: &Inputs, b: &Bounce, c: u32) -> Echo {
    let sp = &s.sp;
    let mut echo = Echo { energy: 0.0, word: 0 };
    let rx = &s.transducers[(sp.rx_first + c) as usize];
    let v = xyz(rx.position) - b.point;
    let along = -xyz(rx.axis).dot(v);
    if along <= 0.0 || along * along <= sp.cos_max_angle * sp.cos_max_angle * v.dot(v) {
        return echo;
    }
    let dist = v.length();
    let u = v / dist.max(1e-6);
    let cos_rx = xyz(rx.axis).dot(-u);
    let path = b.length + dist;
    let arrival = b.t_emit + path / sp.speed - rx.position[3];
    let range = 0.5 * arrival * sp.speed;
    if u.dot(b.normal) > 0.0 && arrival >= 0.0 && range < sp.max_range {
        let energy = back_scatter(sp, &b.material, b.mirror, u, cos_rx, path, b.energy);
        let bin = (range / sp.bin_m) as u32;
        if energy > 1e-4 * sp.threshold && bin < sp.bins {
            echo.energy = energy;
            echo.word = (sp.rx_first + c) * sp.bins + bin;
        }
    }
    echo
}

/// `count_echoes`: live echoes of each path at the chunk's receivers, and their bit mask.
pub fn count_echoes(_n: u32, b: &mut [CpuBinding]) {
    let (inputs, rest) = b.split_at_mut(10);
    let s = Inputs::new(inputs);
    let [scan, echoes, prim_label] = rest else { panic!("sonar group has 13 bindings") };
    let n = s.paths_n();
    let (counts, rest) = scan.slice_mut::<u32>().split_at_mut(n);
    let masks = &mut rest[scan_blocks_of(n) + 1..][..n];
    let rx = s.sp.rx_count as usize;
    let echoes = &mut echoes.slice_mut::<[f32; 4]>()[..n * rx];
    let prim_label = prim_label.slice::<u32>();
    counts.par_iter_mut().zip(masks).zip(echoes.par_chunks_mut(rx)).enumerate().for_each(
        |(i, ((live, mask), echoes))| {
            let b = bounce_of(&s, i);
            *mask = 0;
            if b.energy > 0.0 {
                let label = f32::from_bits(prim_label[s.hits[i].prim as usize]);
                for c in 0..s.sp.rx_count {
                    let echo = echo_at(&s, &b, c);
                    if echo.energy > 0.0 {
                        *mask |= 1 << c;
                        echoes[c as usize] = [echo.energy, f32::from_bits(echo.word), label, 0.0];
                    }
                }
            }
            *live = mask.count_ones();
        },
    );
}

/// `scan_blocks`: per block, counts → offsets in the block; the block's total after the paths.
pub fn scan_blocks(_n: u32, b: &mut [CpuBinding]) {
    let sp: GpuSonarParams = b[0].uniform();
    let n = (sp.transducers * sp.rays) as usize;
    let (per_path, per_block) = b[10].slice_mut::<u32>().split_at_mut(n);
    per_path.par_chunks_mut(SCAN_BLOCK as usize).zip(&mut per_block[..scan_blocks_of(n)]).for_each(|(block, total)| {
        let mut sum = 0;
        for v in block {
            let live = *v;
            *v = sum;
            sum += live;
        }
        *total = sum;
    });
}

/// `scan_totals`: block totals → block offsets; their sum after them.
pub fn scan_totals(_n: u32, b: &mut [CpuBinding]) {
    let sp: GpuSonarParams = b[0].uniform();
    let n = (sp.transducers * sp.rays) as usize;
    let blocks = scan_blocks_of(n);
    let scan = &mut b[10].slice_mut::<u32>()[n..=n + blocks];
    let mut sum = 0;
    for v in &mut scan[..blocks] {
        let live = *v;
        *v = sum;
        sum += live;
    }
    scan[blocks] = sum;
}

/// The marked echoes of path `i`, into its own slots (`shadows`, `contribs` start at its
/// offset).
#[inline]
fn scatter_path(
    s: &Inputs,
    i: usize,
    mut mask: u32,
    echoes: &[[f32; 4]],
    shadows: &mut [GpuRay],
    contribs: &mut [[f32; 4]],
) {
    if mask == 0 {
        return;
    }
    let b = bounce_of(s, i);
    let mut slot = 0;
    while mask != 0 {
        let c = mask.trailing_zeros();
        contribs[slot] = echoes[i * s.sp.rx_count as usize + c as usize];
        shadows[slot] = shadow_to(s, &b, c);
        slot += 1;
        mask &= mask - 1;
    }
}

/// `scatter`: every path's live echoes at its offset. Each block of paths owns the contiguous
/// slots from its offset to the next block's, so blocks run in parallel, paths in order.
pub fn scatter(_n: u32, b: &mut [CpuBinding]) {
    let (inputs, rest) = b.split_at_mut(6);
    let s = Inputs::new(inputs);
    let [shadows, contribs, _, _, scan, echoes, _] = rest else { panic!("sonar group has 13 bindings") };
    let echoes = echoes.slice::<[f32; 4]>();
    let n = s.paths_n();
    let blocks = scan_blocks_of(n);
    let scan = scan.slice::<u32>();
    let (mut shadows, mut contribs) = (shadows.slice_mut::<GpuRay>(), contribs.slice_mut::<[f32; 4]>());
    let mut parts = Vec::with_capacity(blocks);
    for k in 0..blocks {
        let len = (scan[n + k + 1] - scan[n + k]) as usize;
        let (sh, rest) = std::mem::take(&mut shadows).split_at_mut(len);
        let (co, rest_c) = std::mem::take(&mut contribs).split_at_mut(len);
        (shadows, contribs) = (rest, rest_c);
        parts.push((k, sh, co));
    }
    parts.into_par_iter().for_each(|(k, sh, co)| {
        let first = k * SCAN_BLOCK as usize;
        for i in first..n.min(first + SCAN_BLOCK as usize) {
            let slot = scan[i] as usize;
            scatter_path(&s, i, scan[n + blocks + 1 + i], echoes, &mut sh[slot..], &mut co[slot..]);
        }
    });
}

/// `bin_echoes`: every echo whose visibility ray reached its receiver, into the envelope
/// (integer atomics: the sum is the same in any order).
pub fn bin_echoes(_n: u32, b: &mut [CpuBinding]) {
    let [params, _, _, _, _, _, _, contribs, shadow_hits, envelope, scan, _, _] = b else {
        panic!("sonar group has 13 bindings")
    };
    let sp: GpuSonarParams = params.uniform();
    let n = (sp.transducers * sp.rays) as usize;
    let live = scan.slice::<u32>()[n + scan_blocks_of(n)] as usize;
    let (contribs, shadow_hits) = (&contribs.slice::<[f32; 4]>()[..live], &shadow_hits.slice::<GpuHit>()[..live]);
    let strongest = (sp.transducers * sp.bins) as usize;
    let words: &mut [u32] = envelope.slice_mut();
    // SAFETY: AtomicU32 has the size, alignment and bit validity of u32, and `words` is
    // borrowed exclusively for as long as `env` lives.
    let env: &[AtomicU32] = unsafe { &*(words as *mut [u32] as *const [AtomicU32]) };
    contribs.par_iter().zip(shadow_hits).with_min_len(4096).for_each(|(c, h)| {
        if h.prim != NO_HIT {
            return;
        }
        let units = (c[0] / sp.threshold * ENVELOPE_SCALE).min(262144.0) as u32;
        if units > 0 {
            let word = c[1].to_bits() as usize;
            env[word].fetch_add(units, Ordering::Relaxed);
            env[strongest + word].fetch_max(label_key(units, c[2].to_bits()), Ordering::Relaxed);
        }
    });
}

/// As `label_key`: 8 log₂(units) in eighths of an octave above the label id, so the strongest
/// echo of a bin wins (ties by the larger id).
#[inline]
pub fn label_key(units: u32, label: u32) -> u32 {
    let top = 31 - units.leading_zeros();
    let eighths = if top == 0 { 0 } else { ((units << (31 - top)) >> 28) & 7 };
    ((top * 8 + eighths) << 24) | label
}

/// The continuation of path `i` along its mirror direction, as `reflect_paths`.
#[inline]
fn reflect_path(r: &GpuRay, h: &GpuHit, p: [f32; 4], materials: &[GpuMaterial]) -> (GpuRay, [f32; 4]) {
    if h.prim == NO_HIT || p[1] <= 0.0 {
        return (GpuRay::new(r.origin, r.dir, 0.0, 0.0), [p[0], 0.0, p[2], 0.0]);
    }
    let m = &materials[h.material as usize];
    let (dir, normal) = (v3(r.dir), v3(h.normal));
    let hit_point = v3(r.origin) + dir * h.t;
    let mirror = unit(dir - 2.0 * dir.dot(normal) * normal);
    let ray = GpuRay::new((hit_point + normal * SURFACE_OFFSET).to_array(), mirror.to_array(), 0.0, f32::INFINITY);
    (ray, [p[0] + h.t, p[1] * m.acoustic_reflectivity, p[2], 0.0])
}

/// `reflect_paths`: every live path continues along its mirror direction.
pub fn reflect_paths(_n: u32, b: &mut [CpuBinding]) {
    let [params, _, rays, hits, materials, paths, ..] = b else { panic!("sonar group has 13 bindings") };
    let sp: GpuSonarParams = params.uniform();
    let n = (sp.transducers * sp.rays) as usize;
    let (hits, materials) = (&hits.slice::<GpuHit>()[..n], materials.slice::<GpuMaterial>());
    rays.slice_mut::<GpuRay>()[..n]
        .par_iter_mut()
        .zip(&mut paths.slice_mut::<[f32; 4]>()[..n])
        .zip(hits)
        .for_each(|((r, p), h)| (*r, *p) = reflect_path(r, h, *p, materials));
}
