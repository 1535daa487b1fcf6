//! Twin of `shaders/structured_light.wgsl`: camera rays, the IR image, the reference image and its window norms, and block matching.
//!
//! Matching is where the time goes (every row × disparity × column × window), so its two passes
//! are laid out for the host's vector units while keeping the shader's arithmetic: `correlate`
//! runs one row at a time with the disparities as the vector lanes (the shader's invocations
//! of one row), each lane summing its column and its ring of column sums in the shader's order,
//! so the window sums are the shader's bit for bit; `match_blocks` takes the IR window
//! statistics of a whole row with the pixels as lanes (again in the shader's order) and the
//! correlations of one pixel with the disparities as lanes.

use rayon::prelude::*;

use super::{normalize, v3, xyz};
use crate::cpu::rng::{rng_key, rng_uniform};
use crate::engine::CpuBinding;
use crate::gpu::layout::{GpuHit, GpuMaterial, GpuRay, GpuSlParams, NO_HIT};

/// Disparities one search can hold, as `MAX_DISPARITIES` in the shader.
const MAX_DISPARITIES: i32 = 256;

/// Vector lanes of the matching kernels (one AVX-512 register of f32).
const LANES: usize = 16;

/// Runs `$body` compiled for AVX-512 (or AVX2) when the CPU has it, else for the baseline: the
/// kernels are plain loops the compiler vectorises for whichever set it compiles them for. No
/// FMA contraction happens in Rust, so every variant computes the same bits.
macro_rules! with_isa {
    ($name:ident ( $($arg:ident : $ty:ty),* ) $body:block) => {
        fn $name($($arg: $ty),*) {
            #[inline(always)]
            fn body($($arg: $ty),*) $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f,avx512vl,avx512dq,avx512bw,avx2,fma")]
                unsafe fn avx512($($arg: $ty),*) { body($($arg),*) }
                #[target_feature(enable = "avx2,fma")]
                unsafe fn avx2($($arg: $ty),*) { body($($arg),*) }
                if std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("avx512vl")
                    && std::is_x86_feature_detected!("avx512dq") && std::is_x86_feature_detected!("avx512bw")
                {
                    // SAFETY: the CPU has the features the variant is compiled for.
                    return unsafe { avx512($($arg),*) };
                }
                if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
                    // SAFETY: as above.
                    return unsafe { avx2($($arg),*) };
                }
            }
            body($($arg),*)
        }
    };
}

/// `make_rays`: bindings (params, rays, …).
pub fn make_rays(_n: u32, b: &mut [CpuBinding]) {
    let sl: GpuSlParams = b[0].uniform();
    let count = (sl.width * sl.height) as usize;
    let f = sl.intrinsics;
    b[1].slice_mut::<GpuRay>()[..count].par_iter_mut().enumerate().for_each(|(i, r)| {
        let i = i as u32;
        let x = ((i % sl.width) as f32 + 0.5 - f[2]) / f[0];
        let y = ((i / sl.width) as f32 + 0.5 - f[3]) / f[1];
        let d = normalize(xyz(sl.axis_x) * x + xyz(sl.axis_y) * y + xyz(sl.axis_z));
        *r = GpuRay::new([sl.origin[0], sl.origin[1], sl.origin[2]], d.to_array(), 0.0, f32::INFINITY);
    });
}

/// WGSL's `mix(a, b, t)`: `a·(1 − t) + b·t`.
#[inline(always)]
fn mix(a: f32, b: f32, t: f32) -> f32 {
    a * (1.0 - t) + b * t
}

/// Bilinear sample of the pattern at projector pixel coordinates (u, v), as `sample_pattern`.
#[inline]
pub fn sample_pattern(sl: &GpuSlParams, pattern: &[f32], u: f32, v: f32) -> f32 {
    let x = u - 0.5;
    let y = v - 0.5;
    if x < 0.0 || y < 0.0 || x > (sl.width - 1) as f32 || y > (sl.height - 1) as f32 {
        return 0.0;
    }
    let x0 = x.floor() as u32;
    let y0 = y.floor() as u32;
    let x1 = (x0 + 1).min(sl.width - 1);
    let y1 = (y0 + 1).min(sl.height - 1);
    let fx = x - x0 as f32;
    let fy = y - y0 as f32;
    let w = sl.width;
    let p = |x: u32, y: u32| pattern[(y * w + x) as usize];
    let top = mix(p(x0, y0), p(x1, y0), fx);
    let bottom = mix(p(x0, y1), p(x1, y1), fx);
    mix(top, bottom, fy)
}

/// The IR signal of a pixel before ambient and noise: pattern × reflectivity × cos / d² × the
/// transmission of both paths (`tp`).
#[inline]
fn signal(sl: &GpuSlParams, ray: &GpuRay, h: &GpuHit, tp: [f32; 2], materials: &[GpuMaterial], pattern: &[f32]) -> f32 {
    let mut signal = 0.0;
    if h.prim != NO_HIT && tp[1] > 0.0 {
        let p = v3(ray.origin) + v3(ray.dir) * h.t;
        let q = p - xyz(sl.projector);
        let zp = q.dot(xyz(sl.axis_z));
        if zp > 0.0 {
            let f = sl.intrinsics;
            let u = f[0] * q.dot(xyz(sl.axis_x)) / zp + f[2];
            let v = f[1] * q.dot(xyz(sl.axis_y)) / zp + f[3];
            let dist2 = q.dot(q);
            let cos_p = v3(h.normal).dot(q).abs() / dist2.sqrt();
            signal = sl.gain * sample_pattern(sl, pattern, u, v) * materials[h.material as usize].reflectivity * cos_p
                / dist2
                * (tp[0] * tp[1]);
        }
    }
    signal
}

/// ln x for x in [2⁻²⁴, 1] (Cephes' `logf`: a polynomial on the mantissa in [√½, √2)), branch
/// free so a loop over lanes vectorises; within 2 ulp of the exact value.
#[inline(always)]
fn ln_unit(x: f32) -> f32 {
    let bits = x.to_bits();
    let e = ((bits >> 23) & 0xff) as i32 - 126;
    let m0 = f32::from_bits((bits & 0x007f_ffff) | 0x3f00_0000);
    let small = m0 < std::f32::consts::FRAC_1_SQRT_2;
    let e = if small { e - 1 } else { e };
    let m = if small { m0 + m0 - 1.0 } else { m0 - 1.0 };
    let z = m * m;
    let mut y = 7.037_683_6e-2;
    for c in [-1.151_461e-1, 1.167_699_9e-1, -1.242_014_1e-1, 1.424_932_3e-1, -1.666_805_8e-1, 2.000_071_5e-1] {
        y = y * m + c;
    }
    y = (y * m + -2.499_999_4e-1) * m + 3.333_333_1e-1;
    y = y * m * z;
    let fe = e as f32;
    y += -2.121_944_4e-4 * fe;
    y += -0.5 * z;
    (m + y) + 0.693_359_4 * fe
}

/// cos t for t in [0, 2π] (Cephes' `cosf`: octant reduction, sine or cosine polynomial),
/// branch free; within 1e-7 of the exact value.
#[inline(always)]
fn cos_turn(t: f32) -> f32 {
    // The even octant index nearest above t·4/π.
    let j = ((t * 1.273_239_5) as i32 + 1) & !1;
    let y = j as f32;
    let x = ((t - y * 0.785_156_25) - y * 2.418_756_5e-4) - y * 3.774_895e-8;
    let j = j & 7;
    let neg = (j > 3) != ((j & 3) > 1);
    let z = x * x;
    let sin = ((-1.951_529_6e-4 * z + 8.332_161e-3) * z - 1.666_665_5e-1) * z * x + x;
    let cos = ((2.443_315_7e-5 * z - 1.388_731_6e-3) * z + 4.166_664_6e-2) * z * z - 0.5 * z + 1.0;
    let r = if (j & 3) == 1 || (j & 3) == 2 { sin } else { cos };
    if neg {
        -r
    } else {
        r
    }
}

/// `rng_normal(key[l], n)` for every lane, with the polynomial `ln` and `cos` above in place
/// of the platform's (the same draws; the value differs by float rounding).
#[inline(always)]
fn rng_normal_lanes(key: &[u32; LANES], n: u32) -> [f32; LANES] {
    let mut out = [0f32; LANES];
    for l in 0..LANES {
        let u1 = rng_uniform(key[l], 2 * n).max(1.0 / 16777216.0);
        let u2 = rng_uniform(key[l], 2 * n + 1);
        out[l] = (-2.0 * ln_unit(u1)).sqrt() * cos_turn(6.283_185_3 * u2);
    }
    out
}

/// Pixels per task of `shade`.
const SHADE_BLOCK: usize = 16 * LANES;

with_isa!(shade_block(
    sl: &GpuSlParams,
    i0: usize,
    rays: &[GpuRay],
    surface: &[GpuHit],
    throughput: &[[f32; 2]],
    materials: &[GpuMaterial],
    pattern: &[f32],
    out: &mut [f32]
) {
    for (cb, o) in out.chunks_mut(LANES).enumerate() {
        let i = i0 + cb * LANES;
        let mut clean = [0f32; LANES];
        for (l, c) in clean[..o.len()].iter_mut().enumerate() {
            *c = signal(sl, &rays[i + l], &surface[i + l], throughput[i + l], materials, pattern) + sl.ambient;
        }
        let key: [u32; LANES] = std::array::from_fn(|l| rng_key(sl.seed, sl.frame, sl.sensor, (i + l) as u32));
        let (n0, n1) = (rng_normal_lanes(&key, 0), rng_normal_lanes(&key, 1));
        let mut v = [0f32; LANES];
        for l in 0..LANES {
            let noise = (sl.shot_k * clean[l]).sqrt() * n0[l] + sl.read_noise * n1[l];
            v[l] = (clean[l] + noise).max(0.0);
        }
        o.copy_from_slice(&v[..o.len()]);
    }
});

/// `shade`: bindings (params, rays, surface, materials, throughput, pattern, ir, …). The signal
/// per pixel as the shader, the noise LANES pixels at a time.
pub fn shade(_n: u32, b: &mut [CpuBinding]) {
    let [params, rays, surface, materials, throughput, pattern, ir, ..] = b else {
        panic!("structured-light group has 10 bindings")
    };
    let sl: GpuSlParams = params.uniform();
    let count = (sl.width * sl.height) as usize;
    let (rays, surface, throughput) = (
        &rays.slice::<GpuRay>()[..count],
        &surface.slice::<GpuHit>()[..count],
        &throughput.slice::<[f32; 2]>()[..count],
    );
    let (materials, pattern) = (materials.slice::<GpuMaterial>(), pattern.slice::<f32>());
    ir.slice_mut::<f32>()[..count]
        .par_chunks_mut(SHADE_BLOCK)
        .enumerate()
        .for_each(|(c, out)| shade_block(&sl, c * SHADE_BLOCK, rays, surface, throughput, materials, pattern, out));
}

/// `make_reference`: bindings (params, …, pattern, ir, reference, …).
pub fn make_reference(_n: u32, b: &mut [CpuBinding]) {
    let [params, _, _, _, _, pattern, _, reference, ..] = b else { panic!("structured-light group has 10 bindings") };
    let sl: GpuSlParams = params.uniform();
    let count = (sl.width * sl.height) as usize;
    let pattern = pattern.slice::<f32>();
    reference.slice_mut::<[f32; 4]>()[..count].par_iter_mut().enumerate().for_each(|(i, r)| {
        let i = i as u32;
        let u = (i % sl.width) as f32 + 0.5;
        let v = (i / sl.width) as f32 + 0.5;
        *r = [sample_pattern(&sl, pattern, u - sl.fb / sl.ref_z, v), 0.0, 0.0, 0.0];
    });
}

/// `reference_norms`: bindings (params, …, reference, …). Writes the window norm and sum of
/// every interior pixel (each invocation reads only `.x`, which no invocation writes).
pub fn reference_norms(_n: u32, b: &mut [CpuBinding]) {
    let sl: GpuSlParams = b[0].uniform();
    let (w, h, hw) = (sl.width as i32, sl.height as i32, sl.half_window as i32);
    let count = (w * h) as usize;
    let reference = b[7].slice_mut::<[f32; 4]>();
    let r: Vec<f32> = reference[..count].iter().map(|p| p[0]).collect();
    let n = ((2 * hw + 1) * (2 * hw + 1)) as f32;
    reference[..count].par_chunks_mut(w as usize).enumerate().for_each(|(y, row)| {
        let y = y as i32;
        if y < hw || y >= h - hw {
            return;
        }
        for x in hw..w - hw {
            let mut s = 0.0f32;
            let mut ss = 0.0f32;
            for dy in -hw..=hw {
                for dx in -hw..=hw {
                    let v = r[((y + dy) * w + x + dx) as usize];
                    s += v;
                    ss += v * v;
                }
            }
            let p = &mut row[x as usize];
            p[1] = (ss - s * s / n).max(0.0).sqrt();
            p[2] = s;
        }
    });
}

/// Disparities searched, as `disparities()`.
fn disparities(sl: &GpuSlParams) -> usize {
    (sl.disp_max - sl.disp_min + 1) as usize
}

/// The reference of image rows `rows` (`.x`) mirrored and zero-padded by `pad` on each side:
/// row `y`'s element `w − 1 + pad − c` is the reference at column `c` (0 outside the image),
/// so the reference at column `c − d` for consecutive disparities `d` is contiguous.
fn mirrored_reference(sl: &GpuSlParams, reference: &[[f32; 4]], rows: std::ops::Range<usize>, pad: usize) -> Vec<f32> {
    let w = sl.width as usize;
    let len = w + 2 * pad;
    let mut out = vec![0f32; rows.len() * len];
    out.par_chunks_mut(len).zip(rows).for_each(|(o, y)| {
        for (c, r) in reference[y * w..(y + 1) * w].iter().enumerate() {
            o[w - 1 + pad - c] = r[0];
        }
    });
    out
}

/// Blocks of lanes `correlate` sums side by side.
const GROUP: usize = 4;

/// Disparities a `correlate` ring slot holds: `nd` rounded up to whole groups of blocks.
fn ring_lanes(nd: usize) -> usize {
    nd.div_ceil(GROUP * LANES) * GROUP * LANES
}

/// What every row of one `correlate` call reads: the parameters, the IR image, and the
/// mirrored reference rows from `mirrored_y0` on, padded by `pad` on each side.
#[derive(Clone, Copy)]
struct CorrelateInput<'a> {
    sl: &'a GpuSlParams,
    ir: &'a [f32],
    mirrored: &'a [f32],
    mirrored_y0: usize,
    pad: usize,
}

with_isa!(correlate_row(input: &CorrelateInput<'_>, y: usize, ring: &mut [f32], out: &mut [f32]) {
    // The common windows with their loops unrolled.
    match input.sl.half_window {
        4 => correlate_row_win::<9>(input, y, ring, out),
        3 => correlate_row_win::<7>(input, y, ring, out),
        2 => correlate_row_win::<5>(input, y, ring, out),
        5 => correlate_row_win::<11>(input, y, ring, out),
        _ => correlate_row_win::<0>(input, y, ring, out),
    }
});

/// One row (`y`) of `correlate` for a window `WIN` wide (0: any, from the parameters).
#[inline(always)]
fn correlate_row_win<const WIN: usize>(input: &CorrelateInput<'_>, y: usize, ring: &mut [f32], out: &mut [f32]) {
    let CorrelateInput { sl, ir, mirrored, mirrored_y0, pad } = *input;
    let (w, hw) = (sl.width as usize, sl.half_window as usize);
    let win = if WIN == 0 { 2 * hw + 1 } else { WIN };
    let nd = disparities(sl);
    let ndp = ring_lanes(nd);
    let len = w + 2 * pad;
    // Lane k of column c reads the mirrored row at w − 1 + pad − c + disp_min + k.
    let base = (w - 1 + pad) as isize + sl.disp_min as isize;
    for c in 0..w {
        // Column c's products at every disparity, summed over the window's rows in order;
        // GROUP blocks of lanes at a time, so that their sums are independent chains.
        let slot = &mut ring[(c % win) * ndp..(c % win + 1) * ndp];
        let j0 = (base - c as isize) as usize;
        for (g, acc_out) in slot.chunks_exact_mut(GROUP * LANES).enumerate() {
            let mut acc = [0f32; GROUP * LANES];
            for dy in 0..win {
                let yy = y + dy - hw;
                let a = ir[yy * w + c];
                let m = (yy - mirrored_y0) * len + j0 + g * GROUP * LANES;
                let r: &[f32; GROUP * LANES] = mirrored[m..m + GROUP * LANES].try_into().unwrap();
                for l in 0..GROUP * LANES {
                    acc[l] += a * r[l];
                }
            }
            let acc_out: &mut [f32; GROUP * LANES] = acc_out.try_into().unwrap();
            *acc_out = acc;
        }
        // Column c completes the window of pixel x = c − hw.
        if c < 2 * hw {
            continue;
        }
        let x = (c - hw) as i32;
        let k_lo = (x + hw as i32 - w as i32 + 1 - sl.disp_min).max(0);
        let k_hi = (x - hw as i32 - sl.disp_min).min(nd as i32 - 1);
        if k_lo > k_hi {
            continue;
        }
        let dst = &mut out[x as usize * nd..(x as usize + 1) * nd];
        for g in 0..ndp / (GROUP * LANES) {
            let mut sum = [0f32; GROUP * LANES];
            for j in 0..win {
                let o = j * ndp + g * GROUP * LANES;
                let r: &[f32; GROUP * LANES] = ring[o..o + GROUP * LANES].try_into().unwrap();
                for l in 0..GROUP * LANES {
                    sum[l] += r[l];
                }
            }
            for (bl, sum) in sum.chunks_exact(LANES).enumerate() {
                let kb = g * GROUP + bl;
                let lo = (kb * LANES).max(k_lo as usize);
                let hi = ((kb + 1) * LANES).min(k_hi as usize + 1);
                if lo == kb * LANES && hi == lo + LANES {
                    let d: &mut [f32; LANES] = (&mut dst[lo..lo + LANES]).try_into().unwrap();
                    d.copy_from_slice(sum);
                } else {
                    for k in lo..hi {
                        dst[k] = sum[k - kb * LANES];
                    }
                }
            }
        }
    }
}

/// `correlate`: bindings (params, …, ir, reference, depth, cross). Σ ir · reference over the
/// window of every pixel of the chunk at every disparity. One task per row; within it the
/// disparities are the lanes, each running the shader's invocation (column sums in the order
/// of the window's rows, the ring of the last `win` columns summed in ring order).
pub fn correlate(_n: u32, b: &mut [CpuBinding]) {
    let [params, _, _, _, _, _, ir, reference, _, cross] = b else { panic!("structured-light group has 10 bindings") };
    let sl: GpuSlParams = params.uniform();
    let (w, h, hw) = (sl.width as usize, sl.height as usize, sl.half_window as usize);
    let nd = disparities(&sl);
    let ndp = ring_lanes(nd);
    let (ir, reference) = (ir.slice::<f32>(), reference.slice::<[f32; 4]>());
    let (row0, rows) = (sl.row0 as usize, sl.rows as usize);
    let y0 = row0.max(hw);
    let y1 = (row0 + rows).min(h.saturating_sub(hw));
    if y0 >= y1 {
        return;
    }
    let pad = (sl.disp_min.unsigned_abs() + sl.disp_max.unsigned_abs()) as usize + ndp + 1;
    let mirrored = mirrored_reference(&sl, reference, y0 - hw..y1 + hw, pad);
    let input = CorrelateInput { sl: &sl, ir, mirrored: &mirrored, mirrored_y0: y0 - hw, pad };
    let cross = cross.slice_mut::<f32>();
    cross[(y0 - row0) * w * nd..(y1 - row0) * w * nd]
        .par_chunks_mut(w * nd)
        .enumerate()
        .for_each_init(|| vec![0f32; (2 * hw + 1) * ndp], |ring, (r, out)| correlate_row(&input, y0 + r, ring, out));
}

/// The normalised cross-correlation from a window sum, as `ncc`: with the IR window made
/// zero-mean, Σ a'·r = Σ a·r − ā·Σr.
#[inline(always)]
fn ncc(cross: f32, mean_a: f32, norm_a: f32, ref_norm: f32, ref_sum: f32) -> f32 {
    (cross - mean_a * ref_sum) / (norm_a * ref_norm).max(1e-20)
}

/// Per-row scratch of `match_blocks`.
#[derive(Default)]
struct MatchScratch {
    /// IR window sum, then mean, per column.
    mean: Vec<f32>,
    /// Sum of squared deviations, then the norm, per column.
    norm: Vec<f32>,
    /// The row's reference norms and sums, mirrored (`w − 1 − x` holds column x).
    ref_norm: Vec<f32>,
    ref_sum: Vec<f32>,
    /// One pixel's correlations.
    ncc: Vec<f32>,
}

/// `f` folded over the lanes pairwise (for an associative, commutative `f`).
#[inline(always)]
fn tree<T: Copy>(mut a: [T; LANES], f: impl Fn(T, T) -> T) -> T {
    let mut half = LANES / 2;
    while half > 0 {
        for l in 0..half {
            a[l] = f(a[l], a[l + half]);
        }
        half /= 2;
    }
    a[0]
}

/// The shader's search over the correlations of one pixel, `ncc(sums[j], mean, norm_a,
/// ref_norm[j], ref_sum[j])` for j in 0..count (stored in `v`, which holds at least `count`
/// rounded up to LANES): the first index of the largest (`if v > best` from −2), that value
/// (−2 at index 0 when none beats it) and the largest at least 2 indices away.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn search(
    count: usize,
    sums: &[f32],
    mean: f32,
    norm_a: f32,
    ref_norm: &[f32],
    ref_sum: &[f32],
    v: &mut [f32],
) -> (usize, f32, f32) {
    let (sums, ref_norm, ref_sum) = (&sums[..count], &ref_norm[..count], &ref_sum[..count]);
    let v = &mut v[..count.div_ceil(LANES) * LANES];
    // One pass over the disparities, LANES at a time: the correlations, and per lane the
    // largest (strict `>` from −2, as the scan) with its first index. Lanes past the range
    // hold −2, which never beats the initial −2.
    let mut lane_best = [-2f32; LANES];
    let mut lane_k = [0u32; LANES];
    for (cb, out) in v.chunks_exact_mut(LANES).enumerate() {
        let j0 = cb * LANES;
        let mut c = [-2f32; LANES];
        if j0 + LANES <= count {
            let s: &[f32; LANES] = sums[j0..j0 + LANES].try_into().unwrap();
            let rn: &[f32; LANES] = ref_norm[j0..j0 + LANES].try_into().unwrap();
            let rs: &[f32; LANES] = ref_sum[j0..j0 + LANES].try_into().unwrap();
            for l in 0..LANES {
                c[l] = ncc(s[l], mean, norm_a, rn[l], rs[l]);
            }
        } else {
            for l in 0..count - j0 {
                c[l] = ncc(sums[j0 + l], mean, norm_a, ref_norm[j0 + l], ref_sum[j0 + l]);
            }
        }
        out.copy_from_slice(&c);
        for l in 0..LANES {
            let better = c[l] > lane_best[l];
            lane_best[l] = if better { c[l] } else { lane_best[l] };
            lane_k[l] = if better { (j0 + l) as u32 } else { lane_k[l] };
        }
    }
    // The scan keeps the first index reaching the maximum: the least among the lanes holding
    // it. The lanes never hold NaN (strict `>` from −2), so the reductions may go in any order.
    let m = tree(lane_best, |a, b| if b > a { b } else { a });
    let mut kb = 0usize;
    if m > -2.0 {
        let k: [u32; LANES] = std::array::from_fn(|l| if lane_best[l] == m { lane_k[l] } else { u32::MAX });
        kb = tree(k, u32::min) as usize;
    }
    let best = if m > -2.0 { v[kb] } else { -2.0 };
    // The runner-up at least 2 indices away: the largest with kb − 1..=kb + 1 set to −2.
    let near = kb.saturating_sub(1)..(kb + 2).min(v.len());
    let mut saved = [0f32; 3];
    saved[..near.len()].copy_from_slice(&v[near.clone()]);
    v[near.clone()].fill(-2.0);
    let mut acc = [-2f32; LANES];
    for c in v.chunks_exact(LANES) {
        for l in 0..LANES {
            acc[l] = if c[l] > acc[l] { c[l] } else { acc[l] };
        }
    }
    v[near.clone()].copy_from_slice(&saved[..near.len()]);
    let second = tree(acc, |a, b| if b > a { b } else { a });
    (kb, best, second)
}

with_isa!(match_row(sl: &GpuSlParams, y: usize, ir: &[f32], reference: &[[f32; 4]], cross: &[f32], s: &mut MatchScratch, out: &mut [[f32; 4]]) {
    let (w, h, hw) = (sl.width as i32, sl.height as i32, sl.half_window as i32);
    let nd = disparities(sl);
    let yi = y as i32;
    let invalid = [f32::NAN, f32::NAN, 0.0, 0.0];
    if yi < hw || yi >= h - hw {
        out.fill(invalid);
        return;
    }
    let (wu, hwu, win) = (w as usize, hw as usize, (2 * hw + 1) as usize);
    // The IR window's mean and the norm of its zero-mean values, for every column at once.
    s.mean.clear();
    s.mean.resize(wu, 0.0);
    s.norm.clear();
    s.norm.resize(wu, 0.0);
    let xs = hwu..wu - hwu;
    for dy in 0..win {
        let row = &ir[(y + dy - hwu) * wu..(y + dy - hwu + 1) * wu];
        for dx in 0..win {
            let src = &row[dx..dx + xs.len()];
            for (m, v) in s.mean[xs.clone()].iter_mut().zip(src) {
                *m += v;
            }
        }
    }
    let n = (win * win) as f32;
    for m in &mut s.mean[xs.clone()] {
        *m /= n;
    }
    for dy in 0..win {
        let row = &ir[(y + dy - hwu) * wu..(y + dy - hwu + 1) * wu];
        for dx in 0..win {
            let src = &row[dx..dx + xs.len()];
            for ((ss, v), m) in s.norm[xs.clone()].iter_mut().zip(src).zip(&s.mean[xs.clone()]) {
                let a = v - m;
                *ss += a * a;
            }
        }
    }
    for ss in &mut s.norm[xs.clone()] {
        *ss = ss.sqrt();
    }
    s.ref_norm.clear();
    s.ref_sum.clear();
    s.ncc.resize(MAX_DISPARITIES as usize + LANES, 0.0);
    let ref_row = &reference[y * wu..(y + 1) * wu];
    s.ref_norm.extend(ref_row.iter().rev().map(|r| r[1]));
    s.ref_sum.extend(ref_row.iter().rev().map(|r| r[2]));
    for (x, o) in out.iter_mut().enumerate() {
        let xi = x as i32;
        let d_lo = sl.disp_min.max(xi + hw - w + 1);
        let d_hi = sl.disp_max.min(xi - hw).min(d_lo + MAX_DISPARITIES - 1);
        if xi < hw || xi >= w - hw || d_lo > d_hi {
            *o = invalid;
            continue;
        }
        let (mean, norm_a) = (s.mean[x], s.norm[x]);
        let k_lo = (d_lo - sl.disp_min) as usize;
        let count = (d_hi - d_lo + 1) as usize;
        // Correlation at d = d_lo + j; the reference pixel y·w + x − d is mirrored index
        // w − 1 − x + d.
        let j0 = (w - 1 - xi + d_lo) as usize;
        let sums = &cross[x * nd + k_lo..x * nd + k_lo + count];
        let (rn, rs) = (&s.ref_norm[j0..j0 + count], &s.ref_sum[j0..j0 + count]);
        let (kb, best, second) =
            search(count, sums, mean, norm_a, rn, rs, &mut s.ncc);
        let best_d = d_lo + kb as i32;
        let v = &s.ncc;
        let mut r = [f32::NAN, f32::NAN, best, 0.0];
        // At the ends of the search range the true match may lie outside it.
        if best < sl.ncc_min || best - second < sl.ncc_margin || best_d == d_lo || best_d == d_hi {
            *o = r;
            continue;
        }
        let (cm, cp) = (v[kb - 1], v[kb + 1]);
        let den = cm - 2.0 * best + cp;
        let mut off = 0.0;
        if den < 0.0 {
            off = (0.5 * (cm - cp) / den).clamp(-0.5, 0.5);
        }
        let disp = ((best_d as f32 + off) * sl.subpixel).round_ties_even() / sl.subpixel;
        let inv_z = disp / sl.fb + 1.0 / sl.ref_z;
        let mut z = f32::INFINITY;
        if inv_z > 0.0 {
            z = 1.0 / inv_z;
        }
        if z < sl.min_depth {
            z = f32::NEG_INFINITY;
        } else if z > sl.max_depth {
            z = f32::INFINITY;
        }
        r = [z, disp, best, if z > -1e30 && z < 1e30 { 1.0 } else { 0.0 }];
        *o = r;
    }
});

/// `match_blocks`: bindings (params, …, ir, reference, depth, cross). Per pixel of the chunk:
/// the best disparity, its runner-up at least 2 px away, the parabolic sub-pixel fit on the
/// 1/8 px grid and the depth. One task per row.
pub fn match_blocks(_n: u32, b: &mut [CpuBinding]) {
    let [params, _, _, _, _, _, ir, reference, depth, cross] = b else {
        panic!("structured-light group has 10 bindings")
    };
    let sl: GpuSlParams = params.uniform();
    let (w, nd) = (sl.width as usize, disparities(&sl));
    let (row0, rows) = (sl.row0 as usize, sl.rows as usize);
    let (ir, reference, cross) = (ir.slice::<f32>(), reference.slice::<[f32; 4]>(), cross.slice::<f32>());
    depth.slice_mut::<[f32; 4]>()[row0 * w..(row0 + rows) * w]
        .par_chunks_mut(w)
        .enumerate()
        .for_each_init(MatchScratch::default, |s, (r, out)| {
            match_row(&sl, row0 + r, ir, reference, &cross[r * w * nd..(r + 1) * w * nd], s, out)
        });
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The search is the shader's two scans: strict `>` from −2 (first of equals), NaN
    /// skipped, the runner-up at least 2 indices away.
    #[test]
    fn search_is_the_scan() {
        let scan = |v: &[f32]| {
            let (mut best, mut kb) = (-2f32, 0usize);
            for (k, &x) in v.iter().enumerate() {
                if x > best {
                    best = x;
                    kb = k;
                }
            }
            let mut second = -2f32;
            for (k, &x) in v.iter().enumerate() {
                if (k as i32 - kb as i32).abs() >= 2 && x > second {
                    second = x;
                }
            }
            (kb, best, second)
        };
        let mut cases: Vec<Vec<f32>> = vec![vec![], vec![-3.0], vec![f32::NAN, -3.0, 0.5], vec![0.25; 40]];
        for n in [1, 2, 3, 15, 16, 17, 33, 61, 256] {
            cases.push((0..n).map(|i| ((i * 7919 + n) % 23) as f32 / 11.0 - 1.0).collect());
        }
        let mut v = vec![0f32; 256 + LANES];
        for c in &cases {
            let (ones, zeros) = (vec![1f32; c.len()], vec![0f32; c.len()]);
            assert_eq!(search(c.len(), c, 0.0, 1.0, &ones, &zeros, &mut v), scan(c), "{c:?}");
            assert_eq!(
                &v[..c.len()].iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                &c.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
            );
        }
    }

    /// The polynomial `ln` and `cos` over every value the draws give (u = k / 2²⁴, sampled):
    /// within 2 ulp and 1e-7 of the exact values; the normal draws within 5e-7 of
    /// `rng_normal` (libm), far inside the IR pass's tolerance once scaled by the noise σ.
    #[test]
    fn noise_polynomials_are_accurate() {
        let (mut ln_ulp, mut cos_err, mut normal_err) = (0f64, 0f64, 0f64);
        for k in (1..1u32 << 24).step_by(61) {
            let u = k as f32 / 16777216.0;
            let exact = (u as f64).ln();
            let ulp = f32::from_bits((exact.abs() as f32).to_bits() + 1) as f64 - exact.abs() as f32 as f64;
            ln_ulp = ln_ulp.max((ln_unit(u) as f64 - exact).abs() / ulp);
            let t = 6.283_185_3 * u;
            cos_err = cos_err.max((cos_turn(t) as f64 - (t as f64).cos()).abs());
        }
        for i in 0..100_000u32 {
            let key = [rng_key(7, 1, 0, i); LANES];
            for n in 0..2 {
                normal_err = normal_err
                    .max((rng_normal_lanes(&key, n)[0] - crate::cpu::rng::rng_normal(key[0], n)).abs() as f64);
            }
        }
        eprintln!("ln {ln_ulp:.2} ulp, cos {cos_err:.2e}, normal {normal_err:.2e}");
        assert!(
            ln_ulp <= 2.0 && cos_err <= 1e-7 && normal_err <= 5e-7,
            "ln {ln_ulp} ulp, cos {cos_err}, normal {normal_err}"
        );
    }
}
