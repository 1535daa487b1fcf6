//! The transcendentals the passes compute themselves, once on each side: here for Rust (the
//! twins, and the host's f64 set-up) and in `math.wgsl` for the passes. Cephes' single-precision
//! polynomials, written out so that the device and the twin compute them operation for
//! operation: the builtins differ between drivers, and from Rust's, in the last bits, and that
//! moves energies across bin and threshold edges. The sonar's checked-engine tests pin the two
//! sides to each other through its passes.

use crate::engine::wgsl::Include;

/// The WGSL side: `sin_cos`, `asin_small`, `acos_p`, `exp_p`, `bessel_j1`.
pub const WGSL: Include = Include { name: "math.wgsl", text: include_str!("math.wgsl") };

/// (sin x, cos x), as `sin_cos` in the shader (Cephes' polynomials on r in [−π/4, π/4]).
#[inline]
pub fn sin_cos(x: f32) -> (f32, f32) {
    let q = (x * 0.63661977 + 0.5).floor();
    let r = ((x - q * 1.5703125) - q * 4.8375129699707031e-4) - q * 7.5497899548918821e-8;
    let z = r * r;
    let s = ((-1.9515295891e-4 * z + 8.3321608736e-3) * z - 1.6666654611e-1) * z * r + r;
    let c = ((2.443315711809948e-5 * z - 1.388731625493765e-3) * z + 4.166664568298827e-2) * z * z - 0.5 * z + 1.0;
    match q as i32 & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// asin a for |a| ≤ 0.5, as `asin_small`.
#[inline]
pub fn asin_small(a: f32) -> f32 {
    let z = a * a;
    ((((4.2163199048e-2 * z + 2.4181311049e-2) * z + 4.5470025998e-2) * z + 7.4953002686e-2) * z + 1.6666752422e-1)
        * z
        * a
        + a
}

/// acos x for x in [−1, 1], as `acos_p`.
#[inline]
pub fn acos_p(x: f32) -> f32 {
    if x < -0.5 {
        return 3.14159265 - 2.0 * asin_small((0.5 * (1.0 + x)).sqrt());
    }
    if x > 0.5 {
        return 2.0 * asin_small((0.5 * (1.0 - x)).sqrt());
    }
    1.57079633 - asin_small(x)
}

/// exp x for x ≤ 88 (0 below −86), as `exp_p`.
#[inline]
pub fn exp_p(x: f32) -> f32 {
    if x < -86.0 {
        return 0.0;
    }
    let n = (x.min(88.0) * 1.44269504 + 0.5).floor();
    let r = (x - n * 0.693359375) + n * 2.12194440e-4;
    let z = r * r;
    let p = (((((1.9875691500e-4 * r + 1.3981999507e-3) * r + 8.3334519073e-3) * r + 4.1665795894e-2) * r
        + 1.6666665459e-1)
        * r
        + 5.0000001201e-1)
        * z
        + r
        + 1.0;
    p * f32::from_bits(((n as i32 + 127) as u32) << 23)
}

/// Abramowitz & Stegun 9.4.4: J1(x) = x · P(y), y = (x/3)², for |x| ≤ 3; P's coefficients,
/// lowest power first.
const J1_SMALL: [f64; 7] = [0.5, -0.56249985, 0.21093573, -0.03954289, 0.00443319, -0.00031761, 0.00001109];
/// A&S 9.4.6 for |x| > 3, y = 3/|x|: J1 = f1(y) cos θ1 / √|x|, θ1 = |x| − 3π/4 + y · T(y). f1's
/// coefficients, then T's, lowest power first.
const J1_F1: [f64; 7] = [0.79788456, 0.00000156, 0.01659667, 0.00017105, -0.00249511, 0.00113653, -0.00020033];
const J1_T1: [f64; 6] = [0.12499612, 0.00005650, -0.00637879, 0.00074348, 0.00079824, -0.00029166];
/// 3π/4 as A&S round it.
const J1_PHASE: f64 = 2.35619449;

/// Horner's rule over coefficients lowest power first, in f32 as the shader nests it:
/// c0 + y·(c1 + y·(… + y·c_n)). (Each coefficient's f32 is the one its decimal rounds to.)
#[inline]
fn horner_f32(y: f32, c: &[f64]) -> f32 {
    c.iter().rev().skip(1).fold(c[c.len() - 1] as f32, |acc, &k| k as f32 + y * acc)
}

fn horner_f64(y: f64, c: &[f64]) -> f64 {
    c.iter().rev().skip(1).fold(c[c.len() - 1], |acc, &k| k + y * acc)
}

/// Bessel J1 (Abramowitz & Stegun 9.4.4 and 9.4.6), in f32 as the shader.
#[inline]
pub fn bessel_j1(x: f32) -> f32 {
    let ax = x.abs();
    if ax <= 3.0 {
        let y = (x * (1.0 / 3.0)) * (x * (1.0 / 3.0));
        return x * horner_f32(y, &J1_SMALL);
    }
    let y = 3.0 / ax;
    let f1 = horner_f32(y, &J1_F1);
    let t1 = ax - J1_PHASE as f32 + y * horner_f32(y, &J1_T1);
    x.signum() * f1 * sin_cos(t1).1 / ax.sqrt()
}

/// Bessel function J1 (Abramowitz & Stegun 9.4.4, 9.4.6; |error| < 1e-7) in f64, for the
/// host's beam set-up (energy normalisation, lobe limits). The f32 one the passes use
/// is [`bessel_j1`] and its WGSL side in `math.wgsl`.
pub fn bessel_j1_f64(x: f64) -> f64 {
    let ax = x.abs();
    if ax <= 3.0 {
        let y = (x / 3.0) * (x / 3.0);
        return x * horner_f64(y, &J1_SMALL);
    }
    let y = 3.0 / ax;
    let f1 = horner_f64(y, &J1_F1);
    let t1 = ax - J1_PHASE + y * horner_f64(y, &J1_T1);
    x.signum() * f1 * t1.cos() / ax.sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// J1 against tabulated values: J1(1) = 0.4400506, J1(3.8317060) = 0 (first zero of J1),
    /// J1(5) = −0.3275791, J1(10) = 0.0434727.
    #[test]
    fn bessel_table() {
        for (x, want) in [(1.0, 0.4400506), (3.831706, 0.0), (5.0, -0.3275791), (10.0, 0.0434727), (-1.0, -0.4400506)] {
            assert!((bessel_j1_f64(x) - want).abs() < 2e-7, "J1({x}) = {} vs {want}", bessel_j1_f64(x));
        }
    }

    /// The twins' f32 J1 follows the host's f64 one within f32 rounding over the piston's range.
    #[test]
    fn bessel_f32_follows_f64() {
        for i in 0..2000 {
            let x = -20.0 + 40.0 * i as f64 / 1999.0;
            let (a, b) = (bessel_j1(x as f32) as f64, bessel_j1_f64(x));
            assert!((a - b).abs() < 2e-6, "J1({x}): f32 {a} vs f64 {b}");
        }
    }

    /// sin_cos and exp_p agree with the library's within a few ulps.
    #[test]
    fn transcendentals_follow_the_library() {
        for i in 0..4000 {
            let x = -50.0 + 100.0 * i as f32 / 3999.0;
            let (s, c) = sin_cos(x);
            assert!((s - x.sin()).abs() < 2e-6 && (c - x.cos()).abs() < 2e-6, "sin_cos({x})");
            let e = x.min(20.0);
            assert!((exp_p(e) / e.exp() - 1.0).abs() < 1e-6, "exp_p({e})");
        }
    }
}
