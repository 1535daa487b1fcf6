//! AVX2 transposes: half a group, eight lanes, is two rows of four consecutive records:
//! eight 32-byte loads or stores, and one 8 × 8 transpose (24 shuffles) turns them into the
//! eight fields' registers or back.

use std::arch::x86_64::*;
use std::mem::MaybeUninit;

use super::super::LANES;
use super::super::{Gathered, Packet};
use super::super::{PacketBvh, Tri};
use crate::layout::{GpuHit, GpuRay, NO_HIT};

/// Lanes per register.
const HALF: usize = 8;

/// What a miss reads in place of its triangle: a zero normal, the field of [`GpuHit::MISS`].
static MISS: Tri = Tri { a: [0.0; 3], b: [0.0; 3], c: [0.0; 3], n: [0.0; 3] };

/// Element f of row j becomes element j of row f (its own inverse).
#[inline(always)]
unsafe fn transpose(r: [__m256; 8]) -> [__m256; 8] {
    let lo = |a: usize| _mm256_unpacklo_ps(r[a], r[a + 1]);
    let hi = |a: usize| _mm256_unpackhi_ps(r[a], r[a + 1]);
    let t = [lo(0), hi(0), lo(2), hi(2), lo(4), hi(4), lo(6), hi(6)];
    // Per 128-bit half: fields 0–3 (then 4–7) of rows 0–3 (s[0..4]) and rows 4–7.
    let s = |a: usize, b: usize, upper: bool| {
        if upper {
            _mm256_shuffle_ps::<0xEE>(t[a], t[b])
        } else {
            _mm256_shuffle_ps::<0x44>(t[a], t[b])
        }
    };
    let s = [
        s(0, 2, false),
        s(0, 2, true),
        s(1, 3, false),
        s(1, 3, true),
        s(4, 6, false),
        s(4, 6, true),
        s(5, 7, false),
        s(5, 7, true),
    ];
    // Loops rather than `array::from_fn`, whose body would not be compiled for AVX.
    let mut f = [_mm256_setzero_ps(); 8];
    for k in 0..4 {
        f[k] = _mm256_permute2f128_ps::<0x20>(s[k], s[k + 4]);
        f[k + 4] = _mm256_permute2f128_ps::<0x31>(s[k], s[k + 4]);
    }
    f
}

/// Batch index of each record of half group `h`: its two rows of four.
#[inline(always)]
fn records(index: &[u32; LANES], h: usize) -> [usize; 8] {
    let at = HALF * h;
    let mut i = [0; 8];
    for (j, i) in i.iter_mut().enumerate() {
        *i = index[at + 4 * (j / 4)] as usize + j % 4;
    }
    i
}

/// Loads the packet's rays (origin, tmin, direction, tmax) by rows of four records.
///
/// # Safety
/// Each row of four lanes must index four consecutive rays of `rays`, and the CPU must
/// run AVX2.
#[inline(always)]
pub(in crate::cpu::packet) unsafe fn gather_rows(index: &[u32; LANES], rays: &[GpuRay], raw: &mut Gathered) {
    let base = rays.as_ptr().cast::<f32>();
    for h in 0..LANES / HALF {
        let at = HALF * h;
        let mut rec = [_mm256_setzero_ps(); 8];
        for (r, i) in rec.iter_mut().zip(records(index, h)) {
            *r = _mm256_loadu_ps(base.add(8 * i));
        }
        let f = transpose(rec);
        for (dst, v) in raw.fields().into_iter().zip(f) {
            _mm256_storeu_ps(dst[at..].as_mut_ptr(), v);
        }
    }
}

/// Writes the packet's hit records by rows of four, as the AVX-512 form does: each
/// lane's triangle record's second half (the normal) is loaded whole and transposed into
/// fields, beside its slot's scene triangle and material.
///
/// # Safety
/// As [`gather_rows`], with `out` indexed like the rays.
#[inline(always)]
pub(in crate::cpu::packet) unsafe fn scatter_rows(bvh: &PacketBvh, p: &Packet, out: &mut [MaybeUninit<GpuHit>]) {
    let base = out.as_mut_ptr().cast::<f32>();
    let load = |a: &[f32; LANES], at: usize| _mm256_loadu_ps(a[at..].as_ptr());
    for h in 0..LANES / HALF {
        let at = HALF * h;
        // Dwords 4–11 of each record: b.yz, c, the normal.
        let mut rec = [_mm256_setzero_ps(); 8];
        let (mut prim, mut material) = ([NO_HIT; 8], [NO_HIT; 8]);
        for (j, r) in rec.iter_mut().enumerate() {
            let slot = p.prim[at + j];
            let t = if slot == NO_HIT {
                &MISS
            } else {
                (prim[j], material[j]) =
                    (*bvh.prims.get_unchecked(slot as usize), *bvh.materials.get_unchecked(slot as usize));
                bvh.tris.get_unchecked(slot as usize)
            };
            *r = _mm256_loadu_ps((t as *const Tri).cast::<f32>().add(4));
        }
        let tri = transpose(rec);
        let n = [tri[5], tri[6], tri[7]];
        let prim = _mm256_loadu_ps(prim.as_ptr().cast());
        let material = _mm256_loadu_ps(material.as_ptr().cast());
        let slot = _mm256_loadu_si256(p.prim[at..].as_ptr().cast());
        let miss = _mm256_castsi256_ps(_mm256_cmpeq_epi32(slot, _mm256_set1_epi32(NO_HIT as i32)));
        let d = [load(&p.d[0], at), load(&p.d[1], at), load(&p.d[2], at)];
        // Unfused, in glam's order, so that the turn agrees with `PacketBvh::hit` bit for bit.
        let xy = _mm256_add_ps(_mm256_mul_ps(n[0], d[0]), _mm256_mul_ps(n[1], d[1]));
        let dot = _mm256_add_ps(xy, _mm256_mul_ps(n[2], d[2]));
        let facing = _mm256_cmp_ps::<_CMP_GT_OQ>(dot, _mm256_setzero_ps());
        let flip = |v: __m256| _mm256_xor_ps(v, _mm256_and_ps(facing, _mm256_set1_ps(-0.0)));
        let t = _mm256_blendv_ps(load(&p.t, at), _mm256_set1_ps(f32::INFINITY), miss);
        let u = _mm256_andnot_ps(miss, load(&p.u, at));
        let v = _mm256_andnot_ps(miss, load(&p.v, at));
        let rec = transpose([t, prim, u, v, flip(n[0]), flip(n[1]), flip(n[2]), material]);
        for (j, &i) in records(&p.index, h).iter().enumerate() {
            _mm256_storeu_ps(base.add(8 * i), rec[j]);
        }
    }
}
