// Block matching (pipelines rangesim.block_match.*): an image against a reference image along
// the horizontal epipolar line. The window norms of the reference (once per reference); window
// sums Σ image · reference per pixel and disparity, chunk of rows by chunk; per pixel the best
// normalised cross-correlation, its lead over the runner-up, the parabolic sub-pixel fit
// quantised to 1/subpixel px, and depth from 1/z = d/fb + inv_ref_z. Pixel x of the image
// matches reference column x − d. Includes types.wgsl. Rust side:
// src/sensor/shared/block_match/mod.rs; twin: src/sensor/shared/block_match/twin.rs.

// Rust twin: GpuMatchParams.
struct MatchParams {
    width: u32,
    height: u32,
    half_window: u32,
    // The chunk being matched: first row and rows (its correlations fit `cross`).
    row0: u32,
    rows: u32,
    disp_min: i32,
    disp_max: i32,
    subpixel: f32,
    fb: f32,
    inv_ref_z: f32,
    ncc_min: f32,
    ncc_margin: f32,
    min_depth: f32,
    max_depth: f32,
    texture_min: f32,
    _pad: u32,
}

@group(0) @binding(0) var<uniform> bm: MatchParams;
// The image matched (or, for `reference_norms`, the reference image itself), row-major.
@group(0) @binding(1) var<storage, read> image: array<f32>;
// The reference: value, the norm √Σ(r − r̄)² and the sum Σr of the window centred on the
// pixel (0 within half a window of the border); w unused.
@group(0) @binding(2) var<storage, read_write> reference: array<vec4<f32>>;
// Per pixel: depth (m, REP 118), disparity (px), best correlation, valid (1/0).
@group(0) @binding(3) var<storage, read_write> output: array<vec4<f32>>;
// Per pixel of the chunk and disparity (disparity fastest): Σ image · reference over the window.
@group(0) @binding(4) var<storage, read_write> cross: array<f32>;

// The reference from the image bound at 1, with its window norms and sums: matching then
// needs one product per window pixel and disparity (the image window is made zero-mean, so
// Σ a'·r = Σ a'·(r − r̄)).
@compute @workgroup_size(64)
fn reference_norms(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    if i >= bm.width * bm.height {
        return;
    }
    let x = i32(i % bm.width);
    let y = i32(i / bm.width);
    let hw = i32(bm.half_window);
    var out = vec4<f32>(image[i], 0.0, 0.0, 0.0);
    if x >= hw && y >= hw && x < i32(bm.width) - hw && y < i32(bm.height) - hw {
        var s = 0.0;
        var ss = 0.0;
        for (var dy = -hw; dy <= hw; dy++) {
            for (var dx = -hw; dx <= hw; dx++) {
                let r = image[u32((y + dy) * i32(bm.width) + x + dx)];
                s += r;
                ss += r * r;
            }
        }
        let n = f32((2 * hw + 1) * (2 * hw + 1));
        out.y = sqrt(max(ss - s * s / n, 0.0));
        out.z = s;
    }
    reference[i] = out;
}

// Disparities one search can hold (the config keeps the range within it).
const MAX_DISPARITIES: i32 = 256;
// Window width at most.
const MAX_WINDOW_WIDTH: u32 = 31u;

// Disparities searched.
fn disparities() -> u32 {
    return u32(bm.disp_max - bm.disp_min + 1);
}

// Reference value at column c of row r, 0 outside the image.
fn reference_at(c: i32, r: i32) -> f32 {
    if c < 0 || c >= i32(bm.width) {
        return 0.0;
    }
    return reference[u32(r * i32(bm.width) + c)].x;
}

// Matching, first half: Σ image · reference over the window of every pixel of the chunk at every
// disparity. One invocation per (row, disparity) walks the row: each step adds one column's
// products to a ring of the window's column sums. Neighbouring invocations take neighbouring
// disparities, so they read the same image pixel and neighbouring reference pixels.
@compute @workgroup_size(64)
fn correlate(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    let nd = disparities();
    let blocks = (nd + 63u) / 64u;
    let row = i / (blocks * 64u);
    let k = (i % (blocks * 64u) / 64u) * 64u + i % 64u;
    let hw = i32(bm.half_window);
    let w = i32(bm.width);
    let y = i32(bm.row0 + row);
    if row >= bm.rows || k >= nd || y < hw || y >= i32(bm.height) - hw {
        return;
    }
    let d = bm.disp_min + i32(k);
    let win = 2 * hw + 1;
    var ring: array<f32, MAX_WINDOW_WIDTH>;
    for (var x = -hw; x < w - hw; x++) {
        // Column x + hw completes the window of pixel x; the ring holds the last `win` columns.
        let c = x + hw;
        var col = 0.0;
        for (var dy = -hw; dy <= hw; dy++) {
            col += image[(y + dy) * w + c] * reference_at(c - d, y + dy);
        }
        ring[c % win] = col;
        if x < hw || d < x + hw - w + 1 || d > x - hw {
            continue;
        }
        var sum = 0.0;
        for (var j = 0; j < win; j++) {
            sum += ring[j];
        }
        cross[(row * bm.width + u32(x)) * nd + k] = sum;
    }
}

// The normalised cross-correlation of pixel (x, y) at disparity d from the window sums: with
// the image window made zero-mean, Σ a'·r = Σ a·r − ā·Σr.
fn ncc(base: u32, k: u32, mean_a: f32, norm_a: f32, ref_i: u32) -> f32 {
    let r = reference[ref_i];
    return (cross[base + k] - mean_a * r.z) / max(norm_a * r.y, 1e-20);
}

// Matching, second half: per pixel of the chunk, the best disparity and its runner-up away
// from it, the parabolic sub-pixel fit and depth.
@compute @workgroup_size(64)
fn match_blocks(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let li = linear_index(gid, groups);
    if li >= bm.rows * bm.width {
        return;
    }
    let i = bm.row0 * bm.width + li;
    let x = i32(i % bm.width);
    let y = i32(i / bm.width);
    let hw = i32(bm.half_window);
    let w = i32(bm.width);
    var out = vec4<f32>(f32_nan(), f32_nan(), 0.0, 0.0);
    let d_lo = max(bm.disp_min, x + hw - w + 1);
    let d_hi = min(min(bm.disp_max, x - hw), d_lo + MAX_DISPARITIES - 1);
    if y < hw || y >= i32(bm.height) - hw || x < hw || x >= w - hw || d_lo > d_hi {
        output[i] = out;
        return;
    }
    // The image window's mean and the norm of its zero-mean values.
    var s = 0.0;
    for (var dy = -hw; dy <= hw; dy++) {
        for (var dx = -hw; dx <= hw; dx++) {
            s += image[(y + dy) * w + x + dx];
        }
    }
    let mean = s / f32((2 * hw + 1) * (2 * hw + 1));
    var ss = 0.0;
    for (var dy = -hw; dy <= hw; dy++) {
        for (var dx = -hw; dx <= hw; dx++) {
            let a = image[(y + dy) * w + x + dx] - mean;
            ss += a * a;
        }
    }
    let norm_a = sqrt(ss);
    // Too little texture to match: the window's standard deviation below texture_min.
    if norm_a / f32(2 * hw + 1) < bm.texture_min {
        output[i] = out;
        return;
    }
    let nd = disparities();
    let base = li * nd;
    var best = -2.0;
    var best_d = d_lo;
    for (var d = d_lo; d <= d_hi; d++) {
        let v = ncc(base, u32(d - bm.disp_min), mean, norm_a, u32(y * w + x - d));
        if v > best {
            best = v;
            best_d = d;
        }
    }
    var second = -2.0;
    for (var d = d_lo; d <= d_hi; d++) {
        if abs(d - best_d) >= 2 {
            second = max(second, ncc(base, u32(d - bm.disp_min), mean, norm_a, u32(y * w + x - d)));
        }
    }
    out.z = best;
    // At the ends of the search range the true match may lie outside it.
    if best < bm.ncc_min || best - second < bm.ncc_margin || best_d == d_lo || best_d == d_hi {
        output[i] = out;
        return;
    }
    let cm = ncc(base, u32(best_d - 1 - bm.disp_min), mean, norm_a, u32(y * w + x - best_d + 1));
    let cp = ncc(base, u32(best_d + 1 - bm.disp_min), mean, norm_a, u32(y * w + x - best_d - 1));
    let den = cm - 2.0 * best + cp;
    var off = 0.0;
    if den < 0.0 {
        off = clamp(0.5 * (cm - cp) / den, -0.5, 0.5);
    }
    let disp = round((f32(best_d) + off) * bm.subpixel) / bm.subpixel;
    let inv_z = disp / bm.fb + bm.inv_ref_z;
    var z = f32_inf();
    if inv_z > 0.0 {
        z = 1.0 / inv_z;
    }
    if z < bm.min_depth {
        z = f32_neg_inf();
    } else if z > bm.max_depth {
        z = f32_inf();
    }
    out = vec4<f32>(z, disp, best, select(0.0, 1.0, z > -1e30 && z < 1e30));
    output[i] = out;
}
