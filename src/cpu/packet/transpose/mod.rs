//! AVX-512 transposes from the batch's 32-byte ray records to the packet's lanes: a group's
//! 16 lanes are four rows of four consecutive records, eight 64-byte loads, and 24 two-source
//! permutes turn them into the eight fields' registers. The AVX2 forms are in [`avx2`];
//! [`gather`] picks a kernel variant's, and both variants store their hits by the AVX2 form
//! ([`scatter`]).

pub(super) mod avx2;

use std::arch::x86_64::*;
use std::mem::MaybeUninit;

use super::PacketBvh;
use super::{Gathered, Packet};
use super::{AVX512, GROUP, GROUPS, LANES};
use crate::layout::{GpuHit, GpuRay};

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

const F: [[[i32; 16]; 2]; 3] =
    [[forward(1, 0), forward(1, 1)], [forward(2, 0), forward(2, 1)], [forward(3, 0), forward(3, 1)]];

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

/// Writes the packet's hit records by rows of four, on both kernel variants by the AVX2 form
/// ([`avx2::scatter_rows`]): its eight-lane loads of whole triangle records and one shuffle
/// transpose beat sixteen-lane gathers of their fields, which the 48-byte records would need
/// (measured on the AMD EPYC of the README: 4–16 % of a 1M-triangle camera cast, over two
/// paired runs).
///
/// # Safety
/// As [`gather_rows`], with `out` indexed like the rays, on a CPU that runs AVX2.
#[inline(always)]
pub(super) unsafe fn scatter(bvh: &PacketBvh, p: &Packet, out: &mut [MaybeUninit<GpuHit>]) {
    avx2::scatter_rows(bvh, p, out)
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
