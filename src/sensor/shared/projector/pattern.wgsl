// A projected dot pattern (structured light, active stereo). Contract: a shader that includes
// this file declares `pattern: array<f32>` at module scope, the projector's image row by row.
// Rust twin: sensor::shared::projector::twin::sample_pattern.

// Bilinear sample of the `width` × `height` pattern at projector pixel coordinates (u, v)
// (centres at +0.5); 0 outside the projector's image.
fn sample_pattern(u: f32, v: f32, width: u32, height: u32) -> f32 {
    let x = u - 0.5;
    let y = v - 0.5;
    if x < 0.0 || y < 0.0 || x > f32(width - 1u) || y > f32(height - 1u) {
        return 0.0;
    }
    let x0 = u32(floor(x));
    let y0 = u32(floor(y));
    let x1 = min(x0 + 1u, width - 1u);
    let y1 = min(y0 + 1u, height - 1u);
    let fx = x - f32(x0);
    let fy = y - f32(y0);
    let top = mix(pattern[y0 * width + x0], pattern[y0 * width + x1], fx);
    let bottom = mix(pattern[y1 * width + x0], pattern[y1 * width + x1], fx);
    return mix(top, bottom, fy);
}
