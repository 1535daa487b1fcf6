// The transcendentals, written out (Cephes' single-precision polynomials) so that the device
// and the Rust twin compute them operation for operation: the builtins differ between drivers,
// and from Rust's, in the last bits, and that moves energies across bin and threshold edges.
// Rust twins of the same names in sensor::shared::math.

// (sin x, cos x): reduced to r in [-π/4, π/4] by quadrant (Cody–Waite, π/2 in three parts).
fn sin_cos(x: f32) -> vec2<f32> {
    let q = floor(x * 0.63661977 + 0.5);
    let r = ((x - q * 1.5703125) - q * 4.8375129699707031e-4) - q * 7.5497899548918821e-8;
    let z = r * r;
    let s = ((-1.9515295891e-4 * z + 8.3321608736e-3) * z - 1.6666654611e-1) * z * r + r;
    let c = ((2.443315711809948e-5 * z - 1.388731625493765e-3) * z + 4.166664568298827e-2) * z * z - 0.5 * z + 1.0;
    switch i32(q) & 3 {
        case 0: {
            return vec2<f32>(s, c);
        }
        case 1: {
            return vec2<f32>(c, -s);
        }
        case 2: {
            return vec2<f32>(-s, -c);
        }
        default: {
            return vec2<f32>(-c, s);
        }
    }
}

// asin a for |a| ≤ 0.5.
fn asin_small(a: f32) -> f32 {
    let z = a * a;
    return ((((4.2163199048e-2 * z + 2.4181311049e-2) * z + 4.5470025998e-2) * z + 7.4953002686e-2) * z + 1.6666752422e-1) * z * a + a;
}

// acos x for x in [-1, 1].
fn acos_p(x: f32) -> f32 {
    if x < -0.5 {
        return 3.14159265 - 2.0 * asin_small(sqrt(0.5 * (1.0 + x)));
    }
    if x > 0.5 {
        return 2.0 * asin_small(sqrt(0.5 * (1.0 - x)));
    }
    return 1.57079633 - asin_small(x);
}

// exp x for x ≤ 88; 0 below −86 (no denormals, which drivers may flush).
fn exp_p(x: f32) -> f32 {
    if x < -86.0 {
        return 0.0;
    }
    let n = floor(min(x, 88.0) * 1.44269504 + 0.5);
    let r = (x - n * 0.693359375) + n * 2.12194440e-4;
    let z = r * r;
    let p = (((((1.9875691500e-4 * r + 1.3981999507e-3) * r + 8.3334519073e-3) * r + 4.1665795894e-2) * r + 1.6666665459e-1) * r + 5.0000001201e-1) * z + r + 1.0;
    return p * bitcast<f32>(u32(i32(n) + 127) << 23u);
}

// Bessel J1 (Abramowitz & Stegun 9.4.4 and 9.4.6). Rust twin: sensor::shared::math::bessel_j1.
fn bessel_j1(x: f32) -> f32 {
    let ax = abs(x);
    if ax <= 3.0 {
        let y = (x * (1.0 / 3.0)) * (x * (1.0 / 3.0));
        return x * (0.5 + y * (-0.56249985 + y * (0.21093573 + y * (-0.03954289 + y * (0.00443319 + y * (-0.00031761 + y * 0.00001109))))));
    }
    let y = 3.0 / ax;
    let f1 = 0.79788456 + y * (0.00000156 + y * (0.01659667 + y * (0.00017105 + y * (-0.00249511 + y * (0.00113653 - y * 0.00020033)))));
    let t1 = ax - 2.35619449 + y * (0.12499612 + y * (0.00005650 + y * (-0.00637879 + y * (0.00074348 + y * (0.00079824 - y * 0.00029166)))));
    return sign(x) * f1 * sin_cos(t1).y / sqrt(ax);
}
