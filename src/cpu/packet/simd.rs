// Lanes, groups and their bit masks, the kernel variants, and the helpers the kernel is written
// in: group masks and blends, dot products, prefetches, branch-free selects, min/max and
// reductions over the lanes.

/// Rays per packet: an 8 × 8 image tile, four 512-bit registers of f32 per quantity.
pub const LANES: usize = 64;
/// One bit per lane.
type Mask = u64;

type Fx = [f32; LANES];

/// Kernel variants (the `K` parameter): baseline ISA, AVX2 + FMA, AVX-512.
const BASE: u8 = 0;
const AVX2: u8 = 1;
const AVX512: u8 = 2;

/// Lanes per group: one 512-bit register of f32. The kernel works on a packet's groups one at a
/// time and skips those with no lane in play, so a packet that fans out at the leaves (a wide
/// tile far away, a scan's far beams) pays for the groups its rays are in, not for all four.
const GROUP: usize = 16;
/// Groups per packet.
const GROUPS: usize = LANES / GROUP;

/// The non-empty groups of `m`, in lane order.
#[inline(always)]
fn groups(m: Mask) -> impl Iterator<Item = usize> {
    (0..GROUPS).filter(move |&g| (m >> (GROUP * g)) as u16 != 0)
}

/// Bit per lane of one group's `ok` (all ones or zero per lane): one mask instruction on
/// AVX-512, sign moves elsewhere. Inlined into the variant's entry point, which enables the
/// features.
#[inline(always)]
fn group_mask<const K: u8>(ok: &[u32; GROUP]) -> Mask {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::*;
        let ptr = ok.as_ptr();
        // SAFETY: the loads stay inside `ok`'s 16 lanes (unaligned loads); the AVX-512 and AVX2
        // forms run only inside entry points that enable those features (K says which), and
        // SSE is part of the x86-64 baseline.
        unsafe {
            if K == AVX512 {
                _mm512_movepi32_mask(_mm512_loadu_si512(ptr.cast())) as Mask
            } else if K == AVX2 {
                let lo = _mm256_movemask_ps(_mm256_loadu_ps(ptr.cast())) as Mask;
                let hi = _mm256_movemask_ps(_mm256_loadu_ps(ptr.add(8).cast())) as Mask;
                lo | hi << 8
            } else {
                let q = |k: usize| _mm_movemask_ps(_mm_loadu_ps(ptr.add(4 * k).cast())) as Mask;
                q(0) | q(1) << 4 | q(2) << 8 | q(3) << 12
            }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    ok.iter().enumerate().fold(0, |m, (i, &v)| m | ((v & 1) as Mask) << i)
}

/// Lanes `at..at + GROUP` of `dst` take `new` where `mask` is all ones: a blend and a whole
/// store. Written as a select of `dst` on itself, it would compile to a masked store, slow on
/// AMD's Zen 3 (the hit updates' masked stores took 13–24 % of a cast there).
#[inline(always)]
fn update<const K: u8>(dst: &mut [u32; LANES], at: usize, new: &[u32; GROUP], mask: &[u32; GROUP]) {
    let dst: &mut [u32; GROUP] = (&mut dst[at..at + GROUP]).try_into().expect("a group is GROUP lanes");
    #[cfg(target_arch = "x86_64")]
    if K > BASE {
        use std::arch::x86_64::*;
        // SAFETY: the loads and stores stay inside the 16 lanes of `dst`, `new` and `mask`
        // (unaligned); AVX runs only inside entry points that enable it (K says which).
        unsafe {
            for h in [0, 8] {
                let m = _mm256_loadu_ps(mask.as_ptr().add(h).cast());
                let (old, new) =
                    (_mm256_loadu_ps(dst.as_ptr().add(h).cast()), _mm256_loadu_ps(new.as_ptr().add(h).cast()));
                // Volatile, or the compiler folds the blend back into a masked store (as a
                // [u32; 8], whose alignment `dst` has; `__m256` asks for 32 bytes).
                let lanes = std::mem::transmute::<__m256, [u32; 8]>(_mm256_blendv_ps(old, new, m));
                std::ptr::write_volatile(dst.as_mut_ptr().add(h).cast::<[u32; 8]>(), lanes);
            }
        }
        return;
    }
    for j in 0..GROUP {
        dst[j] = select(mask[j], new[j], dst[j]);
    }
}

/// Group `g` of a packet-wide array.
#[inline(always)]
fn group<T>(a: &[T; LANES], g: usize) -> &[T; GROUP] {
    a[GROUP * g..][..GROUP].try_into().expect("a group is GROUP lanes")
}

/// Bit per lane of `ok`, all groups.
#[inline(always)]
fn lane_mask<const K: u8>(ok: &[u32; LANES]) -> Mask {
    let mut m = 0;
    for g in 0..GROUPS {
        m |= group_mask::<K>(group(ok, g)) << (GROUP * g);
    }
    m
}

/// a · b, fused on the variants with FMA.
#[inline(always)]
fn dot<const K: u8>(a: [f32; 3], b: [f32; 3]) -> f32 {
    if K > BASE {
        a[0].mul_add(b[0], a[1].mul_add(b[1], a[2] * b[2]))
    } else {
        a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    }
}

/// Asks for the cache line at `ptr` (a hint: never faults, whatever the address).
#[inline(always)]
fn prefetch<T>(ptr: *const T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch is a hint that never faults, even for an invalid address; SSE is part
    // of the x86-64 baseline.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(ptr.cast());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = ptr;
}

/// Prefetches every cache line of the `count` records from `ptr` on.
#[inline(always)]
fn prefetch_records<T>(ptr: *const T, count: usize) {
    let line = ptr.cast::<u8>().wrapping_sub(ptr as usize & 63);
    let bytes = (ptr as usize & 63) + count * std::mem::size_of::<T>();
    for j in 0..bytes.div_ceil(64) {
        prefetch(line.wrapping_add(64 * j));
    }
}

/// Whether a subtree whose entry is bounded below by `dist` lies beyond `far` (every lane's
/// closest hit), with the interval cull's margin.
#[inline(always)]
fn beyond(dist: f32, far: f32) -> bool {
    dist - far > 1e-5 * (dist.abs() + far.abs()) + 1e-12
}

/// `a`'s bits where `mask`'s are set, `b`'s elsewhere: free of branches.
#[inline(always)]
fn select(mask: u32, a: u32, b: u32) -> u32 {
    a & mask | b & !mask
}

/// `a` where `mask` is all ones, `b` where it is zero.
#[inline(always)]
fn pick(mask: u32, a: f32, b: f32) -> f32 {
    f32::from_bits(select(mask, a.to_bits(), b.to_bits()))
}

/// Reciprocal that keeps 0 · inf out of the slab test (as `safe_inv` in the WGSL core).
#[inline(always)]
fn safe_inv(x: f32) -> f32 {
    let big = if x >= 0.0 { 1e30 } else { -1e30 };
    let inv = 1.0 / x;
    if x.abs() < 1e-30 {
        big
    } else {
        inv
    }
}

#[inline(always)]
fn min(a: f32, b: f32) -> f32 {
    if a < b {
        a
    } else {
        b
    }
}

#[inline(always)]
fn max(a: f32, b: f32) -> f32 {
    if a > b {
        a
    } else {
        b
    }
}

/// Smallest lane value (a halving tree, so that each step is one vector operation).
#[inline(always)]
fn hmin(v: &Fx) -> f32 {
    reduce(v, min)
}

/// Largest lane value.
#[inline(always)]
fn hmax(v: &Fx) -> f32 {
    reduce(v, max)
}

#[inline(always)]
fn reduce(v: &Fx, op: impl Fn(f32, f32) -> f32) -> f32 {
    let mut a = *v;
    let mut n = LANES;
    while n > 1 {
        n /= 2;
        for i in 0..n {
            a[i] = op(a[i], a[i + n]);
        }
    }
    a[0]
}
