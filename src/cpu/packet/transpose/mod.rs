//! AVX-512 transposes between the batch's 32-byte records and the packet's lanes: a group's
//! 16 lanes are four rows of four consecutive records, eight 64-byte loads or stores, and 24
//! two-source permutes turn them into the eight fields' registers or back. The AVX2 forms are
//! in [`avx2`]; [`gather`] and [`scatter`] pick a kernel variant's.

pub(super) mod avx2;

use std::arch::x86_64::*;
use std::mem::MaybeUninit;

use super::PacketBvh;
use super::{Gathered, Packet};
use super::{AVX512, GROUP, GROUPS, LANES};
use crate::layout::{GpuHit, GpuRay, NO_HIT};

/// Permute indices, per step and output half, of the records-to-fields transpose. A
/// lane j of a group is row j / 4, column j % 4; a record has eight fields.
/// Step 1, per row: (columns 0–1, columns 2–3) → (fields 0–3, fields 4–7) of the 4 columns.
/// Step 2, per pair of rows: (row 2s, row 2s + 1) → (fields 0–1, fields 2–3) of both.
/// Step 3: (rows 0–1, rows 2–3) → (field 0, field 1) of all 16 lanes.
const fn forward(step: usize, h: usize) -> [i32; 16] {
    let mut idx = [0i32; 16];
    let mut e = 0;
    while e < 16 {
        idx[e] = match step {
            1 => {
                let (c, f) = (e / 4, 4 * h + e % 4);
                if c < 2 {
                    c * 8 + f
                } else {
                    16 + (c - 2) * 8 + f
                }
            }
            2 => (e / 8) * 16 + ((e / 2) % 4) * 4 + 2 * h + e % 2,
            _ => {
                let (r, c) = (e / 4, e % 4);
                (r / 2) * 16 + (r % 2) * 8 + c * 2 + h
            }
        } as i32;
        e += 1;
    }
    idx
}

/// The inverse steps, fields to records (step 3 first).
const fn inverse(step: usize, h: usize) -> [i32; 16] {
    let mut idx = [0i32; 16];
    let mut e = 0;
    while e < 16 {
        idx[e] = match step {
            3 => {
                let (rr, c, f) = (e / 8, (e / 2) % 4, e % 2);
                f * 16 + (2 * h + rr) * 4 + c
            }
            2 => {
                let (c, f) = (e / 4, e % 4);
                if f < 2 {
                    h * 8 + c * 2 + f
                } else {
                    16 + h * 8 + c * 2 + f - 2
                }
            }
            _ => {
                let (c, f) = (2 * h + e / 8, e % 8);
                if f < 4 {
                    c * 4 + f
                } else {
                    16 + c * 4 + f - 4
                }
            }
        } as i32;
        e += 1;
    }
    idx
}

const F: [[[i32; 16]; 2]; 3] =
    [[forward(1, 0), forward(1, 1)], [forward(2, 0), forward(2, 1)], [forward(3, 0), forward(3, 1)]];
const I: [[[i32; 16]; 2]; 3] =
    [[inverse(1, 0), inverse(1, 1)], [inverse(2, 0), inverse(2, 1)], [inverse(3, 0), inverse(3, 1)]];

/// [`gather_rows`] of kernel variant `K` (AVX2 or AVX-512).
///
/// # Safety
/// As [`gather_rows`], on a CPU that runs variant `K`.
#[inline(always)]
pub(super) unsafe fn gather<const K: u8>(index: &[u32; LANES], rays: &[GpuRay], raw: &mut Gathered) {
    if K == AVX512 {
        gather_rows(index, rays, raw)
    } else {
        avx2::gather_rows(index, rays, raw)
    }
}

/// [`scatter_rows`] of kernel variant `K` (AVX2 or AVX-512).
///
/// # Safety
/// As [`scatter_rows`], on a CPU that runs variant `K`.
#[inline(always)]
pub(super) unsafe fn scatter<const K: u8>(bvh: &PacketBvh, p: &Packet, out: &mut [MaybeUninit<GpuHit>]) {
    if K == AVX512 {
        scatter_rows(bvh, p, out)
    } else {
        avx2::scatter_rows(bvh, p, out)
    }
}

#[inline(always)]
unsafe fn idx(v: &[i32; 16]) -> __m512i {
    _mm512_loadu_si512(v.as_ptr().cast())
}

/// Eight 16-dword registers, two records each (rows 0–3, columns 0–1 then 2–3), to the
/// eight fields' registers.
#[inline(always)]
unsafe fn to_fields(rec: [__m512; 8]) -> [__m512; 8] {
    let p = |k: usize, r: usize| _mm512_permutex2var_ps(rec[2 * r], idx(&F[0][k]), rec[2 * r + 1]);
    let half = [[p(0, 0), p(0, 1), p(0, 2), p(0, 3)], [p(1, 0), p(1, 1), p(1, 2), p(1, 3)]];
    let mut f = [_mm512_setzero_ps(); 8];
    for (x, rows) in half.iter().enumerate() {
        for h in 0..2 {
            let q = |s: usize| _mm512_permutex2var_ps(rows[2 * s], idx(&F[1][h]), rows[2 * s + 1]);
            let (u, v) = (q(0), q(1));
            f[4 * x + 2 * h] = _mm512_permutex2var_ps(u, idx(&F[2][0]), v);
            f[4 * x + 2 * h + 1] = _mm512_permutex2var_ps(u, idx(&F[2][1]), v);
        }
    }
    f
}

/// The inverse of [`to_fields`].
#[inline(always)]
unsafe fn to_records(f: [__m512; 8]) -> [__m512; 8] {
    let mut half = [[_mm512_setzero_ps(); 4]; 2];
    for (x, rows) in half.iter_mut().enumerate() {
        let mut pair = [[_mm512_setzero_ps(); 2]; 2];
        for (h, pr) in pair.iter_mut().enumerate() {
            let (lo, hi) = (f[4 * x + 2 * h], f[4 * x + 2 * h + 1]);
            pr[0] = _mm512_permutex2var_ps(lo, idx(&I[2][0]), hi);
            pr[1] = _mm512_permutex2var_ps(lo, idx(&I[2][1]), hi);
        }
        for s in 0..2 {
            for rr in 0..2 {
                rows[2 * s + rr] = _mm512_permutex2var_ps(pair[0][s], idx(&I[1][rr]), pair[1][s]);
            }
        }
    }
    let mut rec = [_mm512_setzero_ps(); 8];
    for r in 0..4 {
        rec[2 * r] = _mm512_permutex2var_ps(half[0][r], idx(&I[0][0]), half[1][r]);
        rec[2 * r + 1] = _mm512_permutex2var_ps(half[0][r], idx(&I[0][1]), half[1][r]);
    }
    rec
}

/// Loads the packet's rays (origin, tmin, direction, tmax) by rows of four records.
///
/// # Safety
/// Each row of four lanes must index four consecutive rays of `rays`, and the CPU must run
/// AVX-512 F.
#[inline(always)]
pub(super) unsafe fn gather_rows(index: &[u32; LANES], rays: &[GpuRay], raw: &mut Gathered) {
    let base = rays.as_ptr().cast::<f32>();
    for g in 0..GROUPS {
        let mut rec = [_mm512_setzero_ps(); 8];
        for r in 0..4 {
            let start = index[GROUP * g + 4 * r] as usize;
            rec[2 * r] = _mm512_loadu_ps(base.add(8 * start));
            rec[2 * r + 1] = _mm512_loadu_ps(base.add(8 * start + 16));
        }
        let f = to_fields(rec);
        let at = GROUP * g;
        for (dst, v) in raw.fields().into_iter().zip(f) {
            _mm512_storeu_ps(dst[at..].as_mut_ptr(), v);
        }
    }
}

/// Writes the packet's hit records by rows of four: distance, scene triangle, barycentrics,
/// the normal turned to face the ray, material; the miss record where there is no hit.
///
/// # Safety
/// As [`gather_rows`], with `out` indexed like the rays.
#[inline(always)]
pub(super) unsafe fn scatter_rows(bvh: &PacketBvh, p: &Packet, out: &mut [MaybeUninit<GpuHit>]) {
    let tris = bvh.tris.as_ptr().cast::<i32>();
    let base = out.as_mut_ptr().cast::<f32>();
    for g in 0..GROUPS {
        let at = GROUP * g;
        let load = |a: &[f32; 64]| _mm512_loadu_ps(a[at..].as_ptr());
        let slot = _mm512_loadu_si512(p.prim[at..].as_ptr().cast());
        let hit = _mm512_cmpneq_epi32_mask(slot, _mm512_set1_epi32(NO_HIT as i32));
        // The 48-byte records as eights of bytes: record `slot` starts at 6 · slot, and its
        // normal's component k is read from the base moved by 9 + k dwords, so that the index
        // stays within i32 for 2^31 / 6 records.
        let rec = _mm512_mullo_epi32(slot, _mm512_set1_epi32(6));
        let zero = _mm512_setzero_si512();
        let none = _mm512_set1_epi32(NO_HIT as i32);
        let n = [9, 10, 11].map(|k| _mm512_castsi512_ps(_mm512_mask_i32gather_epi32::<8>(zero, hit, rec, tris.add(k))));
        let by_slot = |v: &[u32]| _mm512_mask_i32gather_epi32::<4>(none, hit, slot, v.as_ptr().cast());
        let (prim, material) = (by_slot(&bvh.prims), by_slot(&bvh.materials));
        let d = [load(&p.d[0]), load(&p.d[1]), load(&p.d[2])];
        // Unfused, in glam's order, so that the turn agrees with `PacketBvh::hit` bit for bit.
        let xy = _mm512_add_ps(_mm512_mul_ps(n[0], d[0]), _mm512_mul_ps(n[1], d[1]));
        let dot = _mm512_add_ps(xy, _mm512_mul_ps(n[2], d[2]));
        // Turned where n · d > 0 (as `PacketBvh::hit`): the sign flipped by xor.
        let facing = _mm512_cmp_ps_mask::<_CMP_GT_OQ>(dot, _mm512_setzero_ps());
        let flip = |v: __m512| _mm512_mask_xor_ps(v, facing, v, _mm512_set1_ps(-0.0));
        let zf = _mm512_setzero_ps();
        let t = _mm512_mask_mov_ps(_mm512_set1_ps(f32::INFINITY), hit, load(&p.t));
        let u = _mm512_mask_mov_ps(zf, hit, load(&p.u));
        let v = _mm512_mask_mov_ps(zf, hit, load(&p.v));
        let fields =
            [t, _mm512_castsi512_ps(prim), u, v, flip(n[0]), flip(n[1]), flip(n[2]), _mm512_castsi512_ps(material)];
        let rec = to_records(fields);
        for r in 0..4 {
            let start = p.index[at + 4 * r] as usize;
            _mm512_storeu_ps(base.add(8 * start), rec[2 * r]);
            _mm512_storeu_ps(base.add(8 * start + 16), rec[2 * r + 1]);
        }
    }
}
