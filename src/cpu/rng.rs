//! Counter-based hash RNG keyed on (seed, frame, sensor, index): the CPU twin of
//! `shaders/rng.wgsl`, bit for bit.

/// PCG-style 32-bit permutation.
pub fn pcg_hash(x: u32) -> u32 {
    let state = x.wrapping_mul(747796405).wrapping_add(2891336453);
    let word = ((state >> ((state >> 28) + 4)) ^ state).wrapping_mul(277803737);
    (word >> 22) ^ word
}

/// Stream key of (seed, frame, sensor, index).
pub fn rng_key(seed: u32, frame: u32, sensor: u32, index: u32) -> u32 {
    pcg_hash(index ^ pcg_hash(sensor ^ pcg_hash(frame ^ pcg_hash(seed))))
}

/// The `n`-th uniform number in [0, 1) of stream `key`.
pub fn rng_uniform(key: u32, n: u32) -> f32 {
    (pcg_hash(key ^ pcg_hash(n.wrapping_add(0x9e3779b9))) >> 8) as f32 * (1.0 / 16777216.0)
}

/// The `n`-th standard normal number of stream `key` (Box–Muller on draws 2n, 2n+1), as
/// `rng_normal` in the shader (equal to float rounding: `log` and `cos` are the platform's).
pub fn rng_normal(key: u32, n: u32) -> f32 {
    let u1 = rng_uniform(key, 2 * n).max(1.0 / 16777216.0);
    let u2 = rng_uniform(key, 2 * n + 1);
    (-2.0 * u1.ln()).sqrt() * (6.2831853 * u2).cos()
}

/// Both standard normal numbers of Box–Muller on draws 2n, 2n+1 of stream `key`, as
/// `rng_normal_pair` in the shader: the first is [`rng_normal`]`(key, n)`, the second its
/// sine partner, independent of it.
pub fn rng_normal_pair(key: u32, n: u32) -> (f32, f32) {
    let u1 = rng_uniform(key, 2 * n).max(1.0 / 16777216.0);
    let u2 = rng_uniform(key, 2 * n + 1);
    let r = (-2.0 * u1.ln()).sqrt();
    let a = 6.2831853 * u2;
    (r * a.cos(), r * a.sin())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Uniform draws fill [0, 1) evenly: mean ≈ 1/2, variance ≈ 1/12 over 100 000 draws.
    #[test]
    fn uniform_moments() {
        let key = rng_key(1, 2, 3, 4);
        let n = 100_000;
        let xs: Vec<f64> = (0..n).map(|i| rng_uniform(key, i) as f64).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!((mean - 0.5).abs() < 0.005, "mean {mean}");
        assert!((var - 1.0 / 12.0).abs() < 0.002, "variance {var}");
        assert!(xs.iter().all(|x| (0.0..1.0).contains(x)));
        assert_ne!(rng_key(1, 2, 3, 4), rng_key(1, 2, 3, 5));
    }
}
