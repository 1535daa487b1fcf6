//! Twin of `src/sensor/structured_light/structured_light.wgsl`: camera rays, the IR image and the reference image
//! (the matching is `block_match`'s). The IR pass draws its noise LANES pixels at a time with
//! branch-free `ln` and `cos`, so the loop over lanes vectorises.

use rayon::prelude::*;

use crate::sensor::shared::twin::with_isa;

use crate::cpu::rng::{rng_key, rng_uniform};
use crate::engine::CpuBinding;
use crate::layout::{GpuHit, GpuMaterial, GpuRay, NO_HIT};
use crate::sensor::shared::projector::twin::sample_pattern;
use crate::sensor::shared::texture::{albedo, TextureData};
use crate::sensor::shared::twin::{pinhole_ray, v3, xyz, LANES};
use crate::sensor::structured_light::layout::GpuSlParams;

/// `make_rays`: bindings (params, rays, …).
pub fn make_rays(_n: u32, b: &mut [CpuBinding]) {
    let sl: GpuSlParams = b[0].uniform();
    let count = (sl.width * sl.height) as usize;
    let axes = [sl.axis_x, sl.axis_y, sl.axis_z];
    b[1].slice_mut::<GpuRay>()[..count]
        .par_iter_mut()
        .enumerate()
        .for_each(|(i, r)| *r = pinhole_ray(i as u32, sl.width, sl.intrinsics, sl.origin, axes));
}

/// The IR signal of a pixel before ambient and noise: pattern × reflectivity × cos / d² × the
/// transmission of both paths (`tp`).
#[inline]
fn signal(
    sl: &GpuSlParams,
    ray: &GpuRay,
    h: &GpuHit,
    tp: [f32; 2],
    materials: &[GpuMaterial],
    pattern: &[f32],
    tex: &TextureData,
) -> f32 {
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
            signal =
                sl.gain * sample_pattern(pattern, sl.width, sl.height, u, v) * albedo(tex, materials, h, p) * cos_p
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
    tex: &TextureData,
    out: &mut [f32]
) {
    for (cb, o) in out.chunks_mut(LANES).enumerate() {
        let i = i0 + cb * LANES;
        let mut clean = [0f32; LANES];
        for (l, c) in clean[..o.len()].iter_mut().enumerate() {
            *c = signal(sl, &rays[i + l], &surface[i + l], throughput[i + l], materials, pattern, tex) + sl.ambient;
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
    let [params, rays, surface, materials, throughput, pattern, ir, _, textures, texels, prim_uv] = b else {
        panic!("structured-light group has 11 bindings")
    };
    let sl: GpuSlParams = params.uniform();
    let count = (sl.width * sl.height) as usize;
    let (rays, surface, throughput) = (
        &rays.slice::<GpuRay>()[..count],
        &surface.slice::<GpuHit>()[..count],
        &throughput.slice::<[f32; 2]>()[..count],
    );
    let (materials, pattern) = (materials.slice::<GpuMaterial>(), pattern.slice::<f32>());
    let tex = TextureData::from_bindings(textures, texels, prim_uv);
    ir.slice_mut::<f32>()[..count].par_chunks_mut(SHADE_BLOCK).enumerate().for_each(|(c, out)| {
        shade_block(&sl, c * SHADE_BLOCK, rays, surface, throughput, materials, pattern, &tex, out)
    });
}

/// `make_reference`: bindings (params, …, pattern, ir, reference).
pub fn make_reference(_n: u32, b: &mut [CpuBinding]) {
    let [params, _, _, _, _, pattern, _, reference, ..] = b else { panic!("structured-light group has 11 bindings") };
    let sl: GpuSlParams = params.uniform();
    let count = (sl.width * sl.height) as usize;
    let pattern = pattern.slice::<f32>();
    reference.slice_mut::<f32>()[..count].par_iter_mut().enumerate().for_each(|(i, r)| {
        let i = i as u32;
        let u = (i % sl.width) as f32 + 0.5;
        let v = (i / sl.width) as f32 + 0.5;
        *r = sample_pattern(pattern, sl.width, sl.height, u - sl.fb / sl.ref_z, v);
    });
}

#[cfg(test)]
mod tests {
    use super::*;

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
