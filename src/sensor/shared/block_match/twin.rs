//! Twin of `src/sensor/shared/block_match/block_match.wgsl`: the reference's window norms, the window sums of image ×
//! reference per pixel and disparity, and the search with its sub-pixel fit and depth.
//!
//! Matching is where the time goes (every row × disparity × column × window), so its two passes
//! are laid out for the host's vector units while keeping the shader's arithmetic: `correlate`
//! runs one row at a time with the disparities as the vector lanes (the shader's invocations
//! of one row), each lane summing its column and its ring of column sums in the shader's order,
//! so the window sums are the shader's bit for bit; `match_blocks` takes the image window
//! statistics of a whole row with the pixels as lanes (again in the shader's order) and the
//! correlations of one pixel with the disparities as lanes.

use rayon::prelude::*;

use crate::sensor::shared::twin::with_isa;

use crate::engine::CpuBinding;
use crate::sensor::shared::block_match::layout::GpuMatchParams;
use crate::sensor::shared::twin::LANES;

/// Disparities one search can hold, as `MAX_DISPARITIES` in the shader.
const MAX_DISPARITIES: i32 = 256;
/// `reference_norms`: bindings (params, image, reference, …). The reference from the image,
/// with the window norm and sum of every interior pixel (0 elsewhere). One task per row, the
/// pixels as the vector lanes, each summing its window in the shader's order.
pub fn reference_norms(_n: u32, b: &mut [CpuBinding]) {
    let [params, image, reference, ..] = b else { panic!("block-match group has 5 bindings") };
    let bm: GpuMatchParams = params.uniform();
    let (w, h) = (bm.width as usize, bm.height as usize);
    let r = &image.slice::<f32>()[..w * h];
    reference.slice_mut::<[f32; 4]>()[..w * h]
        .par_chunks_mut(w)
        .enumerate()
        .for_each_init(|| (Vec::new(), Vec::new()), |(s, ss), (y, row)| norms_row(&bm, r, y, s, ss, row));
}

with_isa!(norms_row(bm: &GpuMatchParams, r: &[f32], y: usize, s: &mut Vec<f32>, ss: &mut Vec<f32>, row: &mut [[f32; 4]]) {
    let (w, h, hw) = (bm.width as usize, bm.height as usize, bm.half_window as usize);
    for (p, v) in row.iter_mut().zip(&r[y * w..(y + 1) * w]) {
        *p = [*v, 0.0, 0.0, 0.0];
    }
    if y < hw || y + hw >= h || 2 * hw >= w {
        return;
    }
    // Pixels hw..w − hw; window pixel (dx, dy) of pixel x is column x + dx − hw of row y + dy − hw.
    let count = w - 2 * hw;
    s.clear();
    s.resize(count, 0.0);
    ss.clear();
    ss.resize(count, 0.0);
    for dy in 0..2 * hw + 1 {
        let src = &r[(y + dy - hw) * w..(y + dy - hw + 1) * w];
        for dx in 0..2 * hw + 1 {
            for ((s, ss), v) in s.iter_mut().zip(ss.iter_mut()).zip(&src[dx..dx + count]) {
                *s += v;
                *ss += v * v;
            }
        }
    }
    let n = ((2 * hw + 1) * (2 * hw + 1)) as f32;
    for ((p, s), ss) in row[hw..w - hw].iter_mut().zip(s.iter()).zip(ss.iter()) {
        p[1] = (ss - s * s / n).max(0.0).sqrt();
        p[2] = *s;
    }
});

/// Disparities searched, as `disparities()`.
fn disparities(bm: &GpuMatchParams) -> usize {
    (bm.disp_max - bm.disp_min + 1) as usize
}

/// The reference of image rows `rows` (`.x`) mirrored and zero-padded by `pad` on each side:
/// row `y`'s element `w − 1 + pad − c` is the reference at column `c` (0 outside the image),
/// so the reference at column `c − d` for consecutive disparities `d` is contiguous.
fn mirrored_reference(
    bm: &GpuMatchParams,
    reference: &[[f32; 4]],
    rows: std::ops::Range<usize>,
    pad: usize,
) -> Vec<f32> {
    let w = bm.width as usize;
    let len = w + 2 * pad;
    let mut out = vec![0f32; rows.len() * len];
    out.par_chunks_mut(len).zip(rows).for_each(|(o, y)| {
        for (c, r) in reference[y * w..(y + 1) * w].iter().enumerate() {
            o[w - 1 + pad - c] = r[0];
        }
    });
    out
}

/// Blocks of lanes `correlate` sums side by side (independent chains).
const GROUP: usize = 4;

/// Disparities a `correlate` ring slot holds: `nd` rounded up to whole blocks of lanes.
fn ring_lanes(nd: usize) -> usize {
    nd.div_ceil(LANES) * LANES
}

/// Runs `f::<B>(block)` over the blocks `blocks`, GROUP at a time, then the rest together.
macro_rules! by_groups {
    ($blocks:expr, $f:ident($($arg:expr),*)) => {{
        let blocks: std::ops::Range<usize> = $blocks;
        let mut b = blocks.start;
        while b + GROUP <= blocks.end {
            $f::<GROUP>(b, $($arg),*);
            b += GROUP;
        }
        match blocks.end - b {
            1 => $f::<1>(b, $($arg),*),
            2 => $f::<2>(b, $($arg),*),
            3 => $f::<3>(b, $($arg),*),
            _ => {}
        }
    }};
}

/// For the `B` blocks of lanes from `block`: Σ over rows r < `rows` of `weight(r)` ×
/// `data[r · stride + offset + k]`, lane k by lane in row order, into `dst[k]`. A column's
/// products (the mirrored reference rows weighted by the image column) and a window's sums (the
/// ring's slots, weight 1, which is exact) both.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn strided_sums<const B: usize>(
    block: usize,
    rows: usize,
    data: &[f32],
    stride: usize,
    offset: usize,
    weight: impl Fn(usize) -> f32,
    dst: &mut [f32],
) {
    let k0 = block * LANES;
    let mut acc = [[0f32; LANES]; B];
    for r in 0..rows {
        let a = weight(r);
        let m = r * stride + offset + k0;
        let v = &data[m..m + B * LANES];
        for (b, acc) in acc.iter_mut().enumerate() {
            for l in 0..LANES {
                acc[l] += a * v[b * LANES + l];
            }
        }
    }
    for (b, acc) in acc.iter().enumerate() {
        dst[k0 + b * LANES..k0 + (b + 1) * LANES].copy_from_slice(acc);
    }
}

/// What every row of one `correlate` call reads: the parameters, the IR image, and the
/// mirrored reference rows from `mirrored_y0` on, padded by `pad` on each side.
#[derive(Clone, Copy)]
struct CorrelateInput<'a> {
    bm: &'a GpuMatchParams,
    image: &'a [f32],
    mirrored: &'a [f32],
    mirrored_y0: usize,
    pad: usize,
}

with_isa!(correlate_row(input: &CorrelateInput<'_>, y: usize, ring: &mut [f32], sums: &mut [f32], out: &mut [f32]) {
    // The common windows with their loops unrolled.
    match input.bm.half_window {
        4 => correlate_row_win::<9>(input, y, ring, sums, out),
        3 => correlate_row_win::<7>(input, y, ring, sums, out),
        2 => correlate_row_win::<5>(input, y, ring, sums, out),
        5 => correlate_row_win::<11>(input, y, ring, sums, out),
        _ => correlate_row_win::<0>(input, y, ring, sums, out),
    }
});

/// One row (`y`) of `correlate` for a window `WIN` wide (0: any, from the parameters).
#[inline(always)]
fn correlate_row_win<const WIN: usize>(
    input: &CorrelateInput<'_>,
    y: usize,
    ring: &mut [f32],
    sums: &mut [f32],
    out: &mut [f32],
) {
    let CorrelateInput { bm, image, mirrored, mirrored_y0, pad } = *input;
    let (w, hw) = (bm.width as usize, bm.half_window as usize);
    let win = if WIN == 0 { 2 * hw + 1 } else { WIN };
    let nd = disparities(bm);
    let ndp = ring_lanes(nd);
    let len = w + 2 * pad;
    // Lane k of column c reads the mirrored row at w − 1 + pad − c + disp_min + k.
    let base = (w - 1 + pad) as isize + bm.disp_min as isize;
    // The window's rows of the image and of the mirrored reference, from its top row down.
    let top = y - hw;
    let image_rows = &image[top * w..(top + win) * w];
    let mirrored_rows = &mirrored[(top - mirrored_y0) * len..(top - mirrored_y0 + win) * len];
    let k_max = nd as isize - 1;
    for c in 0..w {
        // Column c's products, at the disparities of the pixels whose windows hold it
        // (x = c − hw..=c + hw): lanes max(0, c − w + 1 − disp_min) ..= min(nd − 1, c − disp_min),
        // in whole blocks. The other lanes of its slot keep older values, which only lanes
        // outside every such pixel's range sum.
        let ci = c as isize;
        let lo = (ci - w as isize + 1 - bm.disp_min as isize).max(0);
        let hi = (ci - bm.disp_min as isize).min(k_max);
        let slot = &mut ring[(c % win) * ndp..(c % win + 1) * ndp];
        if lo <= hi {
            let j0 = (base - ci) as usize;
            let blocks = lo as usize / LANES..hi as usize / LANES + 1;
            by_groups!(blocks, strided_sums(win, mirrored_rows, len, j0, |dy| image_rows[dy * w + c], slot));
        }
        // Column c completes the window of pixel x = c − hw.
        if c < 2 * hw {
            continue;
        }
        let x = (c - hw) as i32;
        let k_lo = (x + hw as i32 - w as i32 + 1 - bm.disp_min).max(0);
        let k_hi = (x - hw as i32 - bm.disp_min).min(nd as i32 - 1);
        if k_lo > k_hi {
            continue;
        }
        // The window sums of the blocks holding the pixel's range, then that range copied out.
        let (k_lo, k_hi) = (k_lo as usize, k_hi as usize + 1);
        by_groups!(k_lo / LANES..(k_hi - 1) / LANES + 1, strided_sums(win, ring, ndp, 0, |_| 1.0, sums));
        out[x as usize * nd + k_lo..x as usize * nd + k_hi].copy_from_slice(&sums[k_lo..k_hi]);
    }
}

/// `correlate`: bindings (params, …, image, reference, depth, cross). Σ image · reference over the
/// window of every pixel of the chunk at every disparity. One task per row; within it the
/// disparities are the lanes, each running the shader's invocation (column sums in the order
/// of the window's rows, the ring of the last `win` columns summed in ring order).
pub fn correlate(_n: u32, b: &mut [CpuBinding]) {
    let [params, image, reference, _, cross] = b else { panic!("block-match group has 5 bindings") };
    let bm: GpuMatchParams = params.uniform();
    let (w, h, hw) = (bm.width as usize, bm.height as usize, bm.half_window as usize);
    let nd = disparities(&bm);
    let ndp = ring_lanes(nd);
    let (image, reference) = (image.slice::<f32>(), reference.slice::<[f32; 4]>());
    let (row0, rows) = (bm.row0 as usize, bm.rows as usize);
    let y0 = row0.max(hw);
    let y1 = (row0 + rows).min(h.saturating_sub(hw));
    if y0 >= y1 {
        return;
    }
    let pad = (bm.disp_min.unsigned_abs() + bm.disp_max.unsigned_abs()) as usize + ndp + 1;
    let mirrored = mirrored_reference(&bm, reference, y0 - hw..y1 + hw, pad);
    let input = CorrelateInput { bm: &bm, image, mirrored: &mirrored, mirrored_y0: y0 - hw, pad };
    let cross = cross.slice_mut::<f32>();
    cross[(y0 - row0) * w * nd..(y1 - row0) * w * nd].par_chunks_mut(w * nd).enumerate().for_each_init(
        || (vec![0f32; (2 * hw + 1) * ndp], vec![0f32; ndp]),
        |(ring, sums), (r, out)| correlate_row(&input, y0 + r, ring, sums, out),
    );
}

/// The normalised cross-correlation from a window sum, as `ncc`: with the image window made
/// zero-mean, Σ a'·r = Σ a·r − ā·Σr.
#[inline(always)]
fn ncc(cross: f32, mean_a: f32, norm_a: f32, ref_norm: f32, ref_sum: f32) -> f32 {
    (cross - mean_a * ref_sum) / (norm_a * ref_norm).max(1e-20)
}

/// Per-row scratch of `match_blocks`.
#[derive(Default)]
struct MatchScratch {
    /// image window sum, then mean, per column.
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
    // The correlations, then one pass over them LANES at a time: per lane the largest (strict
    // `>` from −2, as the scan) with its first index. Lanes past the range hold −2, which
    // never beats the initial −2.
    for (((o, s), rn), rs) in v.iter_mut().zip(sums).zip(ref_norm).zip(ref_sum) {
        *o = ncc(*s, mean, norm_a, *rn, *rs);
    }
    v[count..].fill(-2.0);
    let mut lane_best = [-2f32; LANES];
    let mut lane_k = [0u32; LANES];
    for (cb, c) in v.chunks_exact(LANES).enumerate() {
        for l in 0..LANES {
            let better = c[l] > lane_best[l];
            lane_best[l] = if better { c[l] } else { lane_best[l] };
            lane_k[l] = if better { (cb * LANES + l) as u32 } else { lane_k[l] };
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

with_isa!(match_row(bm: &GpuMatchParams, y: usize, image: &[f32], reference: &[[f32; 4]], cross: &[f32], s: &mut MatchScratch, out: &mut [[f32; 4]]) {
    let (w, h, hw) = (bm.width as i32, bm.height as i32, bm.half_window as i32);
    let nd = disparities(bm);
    let yi = y as i32;
    let invalid = [f32::NAN, f32::NAN, 0.0, 0.0];
    if yi < hw || yi >= h - hw {
        out.fill(invalid);
        return;
    }
    let (wu, hwu, win) = (w as usize, hw as usize, (2 * hw + 1) as usize);
    // The image window's mean and the norm of its zero-mean values, for every column at once.
    s.mean.clear();
    s.mean.resize(wu, 0.0);
    s.norm.clear();
    s.norm.resize(wu, 0.0);
    let xs = hwu..wu - hwu;
    for dy in 0..win {
        let row = &image[(y + dy - hwu) * wu..(y + dy - hwu + 1) * wu];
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
        let row = &image[(y + dy - hwu) * wu..(y + dy - hwu + 1) * wu];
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
        let d_lo = bm.disp_min.max(xi + hw - w + 1);
        let d_hi = bm.disp_max.min(xi - hw).min(d_lo + MAX_DISPARITIES - 1);
        if xi < hw || xi >= w - hw || d_lo > d_hi {
            *o = invalid;
            continue;
        }
        let (mean, norm_a) = (s.mean[x], s.norm[x]);
        // Too little texture to match: the window's standard deviation below texture_min.
        if norm_a / (win as f32) < bm.texture_min {
            *o = invalid;
            continue;
        }
        let k_lo = (d_lo - bm.disp_min) as usize;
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
        if best < bm.ncc_min || best - second < bm.ncc_margin || best_d == d_lo || best_d == d_hi {
            *o = r;
            continue;
        }
        let (cm, cp) = (v[kb - 1], v[kb + 1]);
        let den = cm - 2.0 * best + cp;
        let mut off = 0.0;
        if den < 0.0 {
            off = (0.5 * (cm - cp) / den).clamp(-0.5, 0.5);
        }
        let disp = ((best_d as f32 + off) * bm.subpixel).round_ties_even() / bm.subpixel;
        let inv_z = disp / bm.fb + bm.inv_ref_z;
        let mut z = f32::INFINITY;
        if inv_z > 0.0 {
            z = 1.0 / inv_z;
        }
        if z < bm.min_depth {
            z = f32::NEG_INFINITY;
        } else if z > bm.max_depth {
            z = f32::INFINITY;
        }
        r = [z, disp, best, if z > -1e30 && z < 1e30 { 1.0 } else { 0.0 }];
        *o = r;
    }
});

/// `match_blocks`: bindings (params, …, image, reference, depth, cross). Per pixel of the chunk:
/// the best disparity, its runner-up at least 2 px away, the parabolic sub-pixel fit on the
/// 1/8 px grid and the depth. One task per row.
pub fn match_blocks(_n: u32, b: &mut [CpuBinding]) {
    let [params, image, reference, output, cross] = b else { panic!("block-match group has 5 bindings") };
    let bm: GpuMatchParams = params.uniform();
    let (w, nd) = (bm.width as usize, disparities(&bm));
    let (row0, rows) = (bm.row0 as usize, bm.rows as usize);
    let (image, reference, cross) = (image.slice::<f32>(), reference.slice::<[f32; 4]>(), cross.slice::<f32>());
    output.slice_mut::<[f32; 4]>()[row0 * w..(row0 + rows) * w]
        .par_chunks_mut(w)
        .enumerate()
        .for_each_init(MatchScratch::default, |s, (r, out)| {
            match_row(&bm, row0 + r, image, reference, &cross[r * w * nd..(r + 1) * w * nd], s, out)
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
}
