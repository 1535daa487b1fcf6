// Counter-based hash RNG keyed on (seed, frame, sensor, index). Rust twin: src/cpu/rng.rs.

// PCG-style 32-bit permutation (hash of one word).
fn pcg_hash(x: u32) -> u32 {
    let state = x * 747796405u + 2891336453u;
    let word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}

// Hash of a key of four words.
fn rng_key(seed: u32, frame: u32, sensor: u32, index: u32) -> u32 {
    return pcg_hash(index ^ pcg_hash(sensor ^ pcg_hash(frame ^ pcg_hash(seed))));
}

// The `n`-th uniform number in [0, 1) of stream `key`.
fn rng_uniform(key: u32, n: u32) -> f32 {
    return f32(pcg_hash(key ^ pcg_hash(n + 0x9e3779b9u)) >> 8u) * (1.0 / 16777216.0);
}

// The `n`-th standard normal number of stream `key` (Box–Muller on draws 2n, 2n+1).
fn rng_normal(key: u32, n: u32) -> f32 {
    let u1 = max(rng_uniform(key, 2u * n), 1.0 / 16777216.0);
    let u2 = rng_uniform(key, 2u * n + 1u);
    return sqrt(-2.0 * log(u1)) * cos(6.2831853 * u2);
}

// Both standard normal numbers of Box–Muller on draws 2n, 2n+1: the first is
// rng_normal(key, n), the second its sine partner.
fn rng_normal_pair(key: u32, n: u32) -> vec2<f32> {
    let u1 = max(rng_uniform(key, 2u * n), 1.0 / 16777216.0);
    let u2 = rng_uniform(key, 2u * n + 1u);
    let r = sqrt(-2.0 * log(u1));
    let a = 6.2831853 * u2;
    return vec2<f32>(r * cos(a), r * sin(a));
}
