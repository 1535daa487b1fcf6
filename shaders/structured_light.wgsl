// Structured-light depth camera passes (pipelines rangesim.structured_light.*): camera rays
// (cast through glass by shaders/projector.wgsl), the IR image (pattern × reflectivity × cos /
// d² × the transmission of both paths + ambient + shot and read noise), the reference image
// (the pattern on a plane at ref_z), and block matching (9 × 9 normalised cross-correlation along the horizontal epipolar line, from
// window sums of products per disparity; parabolic sub-pixel refinement quantised to 1/8 px,
// depth from disparity).
// Includes shared/types.wgsl and shared/rng.wgsl. Rust side: src/sensor/structured_light.rs.

// Rust twin: GpuSlParams.
struct SlParams {
    axis_x: vec4<f32>,
    axis_y: vec4<f32>,
    axis_z: vec4<f32>,
    origin: vec4<f32>,
    projector: vec4<f32>,
    intrinsics: vec4<f32>,
    width: u32,
    height: u32,
    half_window: u32,
    seed: u32,
    frame: u32,
    sensor: u32,
    disp_min: i32,
    disp_max: i32,
    fb: f32,
    ref_z: f32,
    gain: f32,
    ambient: f32,
    read_noise: f32,
    shot_k: f32,
    ncc_min: f32,
    ncc_margin: f32,
    min_depth: f32,
    max_depth: f32,
    subpixel: f32,
    // The block-matching chunk: first row and rows (its correlations fit `cross`).
    row0: u32,
    rows: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> sl: SlParams;
@group(0) @binding(1) var<storage, read_write> rays: array<Ray>;
// The casts' products (src/sensor/projector.rs): the surface each camera path ends on (through
// glass), and the transmission along the camera path (x) and toward the projector (y).
@group(0) @binding(2) var<storage, read> surface: array<Hit>;
@group(0) @binding(3) var<storage, read> materials: array<Material>;
@group(0) @binding(4) var<storage, read> throughput: array<vec2<f32>>;
// The projected pattern, projector pixels (same size as the image), row-major.
@group(0) @binding(5) var<storage, read> pattern: array<f32>;
// The IR image.
@group(0) @binding(6) var<storage, read_write> ir: array<f32>;
// The reference image (the pattern seen on the plane at ref_z): value, the norm √Σ(r − r̄)²
// and the sum Σr of the window centred on the pixel; w unused.
@group(0) @binding(7) var<storage, read_write> reference: array<vec4<f32>>;
// Per pixel: depth (m, REP 118), disparity (px), best correlation, valid (1/0).
@group(0) @binding(8) var<storage, read_write> depth: array<vec4<f32>>;
// Per pixel of the chunk and disparity (disparity fastest): Σ ir · reference over the window.
@group(0) @binding(9) var<storage, read_write> cross: array<f32>;

@compute @workgroup_size(64)
fn make_rays(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    if i >= sl.width * sl.height {
        return;
    }
    let f = sl.intrinsics;
    let x = (f32(i % sl.width) + 0.5 - f.z) / f.x;
    let y = (f32(i / sl.width) + 0.5 - f.w) / f.y;
    let d = normalize(sl.axis_x.xyz * x + sl.axis_y.xyz * y + sl.axis_z.xyz);
    rays[i] = Ray(sl.origin.xyz, 0.0, d, f32_inf());
}

// Bilinear sample of the pattern at projector pixel coordinates (u, v) (centres at +0.5);
// 0 outside the projector's image.
fn sample_pattern(u: f32, v: f32) -> f32 {
    let x = u - 0.5;
    let y = v - 0.5;
    if x < 0.0 || y < 0.0 || x > f32(sl.width - 1u) || y > f32(sl.height - 1u) {
        return 0.0;
    }
    let x0 = u32(floor(x));
    let y0 = u32(floor(y));
    let x1 = min(x0 + 1u, sl.width - 1u);
    let y1 = min(y0 + 1u, sl.height - 1u);
    let fx = x - f32(x0);
    let fy = y - f32(y0);
    let top = mix(pattern[y0 * sl.width + x0], pattern[y0 * sl.width + x1], fx);
    let bottom = mix(pattern[y1 * sl.width + x0], pattern[y1 * sl.width + x1], fx);
    return mix(top, bottom, fy);
}

@compute @workgroup_size(64)
fn shade(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    if i >= sl.width * sl.height {
        return;
    }
    let h = surface[i];
    let tp = throughput[i];
    var signal = 0.0;
    if h.prim != NO_HIT && tp.y > 0.0 {
        let p = rays[i].origin + rays[i].dir * h.t;
        let q = p - sl.projector.xyz;
        let zp = dot(q, sl.axis_z.xyz);
        if zp > 0.0 {
            let f = sl.intrinsics;
            let u = f.x * dot(q, sl.axis_x.xyz) / zp + f.z;
            let v = f.y * dot(q, sl.axis_y.xyz) / zp + f.w;
            let dist2 = dot(q, q);
            let cos_p = abs(dot(h.normal, q)) / sqrt(dist2);
            signal = sl.gain * sample_pattern(u, v) * materials[h.material].reflectivity * cos_p / dist2 * (tp.x * tp.y);
        }
    }
    let key = rng_key(sl.seed, sl.frame, sl.sensor, i);
    let clean = signal + sl.ambient;
    let noise = sqrt(sl.shot_k * clean) * rng_normal(key, 0u) + sl.read_noise * rng_normal(key, 1u);
    ir[i] = max(clean + noise, 0.0);
}

// The reference: on a plane at ref_z facing the camera, pixel u sees projector column
// u − f·b/ref_z of the same row.
@compute @workgroup_size(64)
fn make_reference(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    if i >= sl.width * sl.height {
        return;
    }
    let u = f32(i % sl.width) + 0.5;
    let v = f32(i / sl.width) + 0.5;
    reference[i] = vec4<f32>(sample_pattern(u - sl.fb / sl.ref_z, v), 0.0, 0.0, 0.0);
}

// Window norms of the reference, once per run: matching then needs one product per window
// pixel and disparity (the IR window is made zero-mean, so Σ a'·r = Σ a'·(r − r̄)).
@compute @workgroup_size(64)
fn reference_norms(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    if i >= sl.width * sl.height {
        return;
    }
    let x = i32(i % sl.width);
    let y = i32(i / sl.width);
    let hw = i32(sl.half_window);
    if x < hw || y < hw || x >= i32(sl.width) - hw || y >= i32(sl.height) - hw {
        return;
    }
    var s = 0.0;
    var ss = 0.0;
    for (var dy = -hw; dy <= hw; dy++) {
        for (var dx = -hw; dx <= hw; dx++) {
            let r = reference[u32((y + dy) * i32(sl.width) + x + dx)].x;
            s += r;
            ss += r * r;
        }
    }
    let n = f32((2 * hw + 1) * (2 * hw + 1));
    reference[i].y = sqrt(max(ss - s * s / n, 0.0));
    reference[i].z = s;
}

// Disparities one search can hold (the config keeps the range within it).
const MAX_DISPARITIES: i32 = 256;
// Window width at most.
const MAX_WINDOW_WIDTH: u32 = 31u;

// Disparities searched.
fn disparities() -> u32 {
    return u32(sl.disp_max - sl.disp_min + 1);
}

// Reference value at column c of row r, 0 outside the image.
fn reference_at(c: i32, r: i32) -> f32 {
    if c < 0 || c >= i32(sl.width) {
        return 0.0;
    }
    return reference[u32(r * i32(sl.width) + c)].x;
}

// Matching, first half: Σ ir · reference over the window of every pixel of the chunk at every
// disparity. One invocation per (row, disparity) walks the row: each step adds one column's
// products to a ring of the window's column sums. Neighbouring invocations take neighbouring
// disparities, so they read the same IR pixel and neighbouring reference pixels.
@compute @workgroup_size(64)
fn correlate(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    let nd = disparities();
    let blocks = (nd + 63u) / 64u;
    let row = i / (blocks * 64u);
    let k = (i % (blocks * 64u) / 64u) * 64u + i % 64u;
    let hw = i32(sl.half_window);
    let w = i32(sl.width);
    let y = i32(sl.row0 + row);
    if row >= sl.rows || k >= nd || y < hw || y >= i32(sl.height) - hw {
        return;
    }
    let d = sl.disp_min + i32(k);
    let win = 2 * hw + 1;
    var ring: array<f32, MAX_WINDOW_WIDTH>;
    for (var x = -hw; x < w - hw; x++) {
        // Column x + hw completes the window of pixel x; the ring holds the last `win` columns.
        let c = x + hw;
        var col = 0.0;
        for (var dy = -hw; dy <= hw; dy++) {
            col += ir[(y + dy) * w + c] * reference_at(c - d, y + dy);
        }
        ring[c % win] = col;
        if x < hw || d < x + hw - w + 1 || d > x - hw {
            continue;
        }
        var sum = 0.0;
        for (var j = 0; j < win; j++) {
            sum += ring[j];
        }
        cross[(row * sl.width + u32(x)) * nd + k] = sum;
    }
}

// The normalised cross-correlation of pixel (x, y) at disparity d from the window sums: with
// the IR window made zero-mean, Σ a'·r = Σ a·r − ā·Σr.
fn ncc(base: u32, k: u32, mean_a: f32, norm_a: f32, ref_i: u32) -> f32 {
    let r = reference[ref_i];
    return (cross[base + k] - mean_a * r.z) / max(norm_a * r.y, 1e-20);
}

// Matching, second half: per pixel of the chunk, the best disparity and its runner-up away
// from it, the parabolic sub-pixel fit and depth.
@compute @workgroup_size(64)
fn match_blocks(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let li = linear_index(gid, groups);
    if li >= sl.rows * sl.width {
        return;
    }
    let i = sl.row0 * sl.width + li;
    let x = i32(i % sl.width);
    let y = i32(i / sl.width);
    let hw = i32(sl.half_window);
    let w = i32(sl.width);
    var out = vec4<f32>(f32_nan(), f32_nan(), 0.0, 0.0);
    let d_lo = max(sl.disp_min, x + hw - w + 1);
    let d_hi = min(min(sl.disp_max, x - hw), d_lo + MAX_DISPARITIES - 1);
    if y < hw || y >= i32(sl.height) - hw || x < hw || x >= w - hw || d_lo > d_hi {
        depth[i] = out;
        return;
    }
    // The IR window's mean and the norm of its zero-mean values.
    var s = 0.0;
    for (var dy = -hw; dy <= hw; dy++) {
        for (var dx = -hw; dx <= hw; dx++) {
            s += ir[(y + dy) * w + x + dx];
        }
    }
    let mean = s / f32((2 * hw + 1) * (2 * hw + 1));
    var ss = 0.0;
    for (var dy = -hw; dy <= hw; dy++) {
        for (var dx = -hw; dx <= hw; dx++) {
            let a = ir[(y + dy) * w + x + dx] - mean;
            ss += a * a;
        }
    }
    let norm_a = sqrt(ss);
    let nd = disparities();
    let base = li * nd;
    var best = -2.0;
    var best_d = d_lo;
    for (var d = d_lo; d <= d_hi; d++) {
        let v = ncc(base, u32(d - sl.disp_min), mean, norm_a, u32(y * w + x - d));
        if v > best {
            best = v;
            best_d = d;
        }
    }
    var second = -2.0;
    for (var d = d_lo; d <= d_hi; d++) {
        if abs(d - best_d) >= 2 {
            second = max(second, ncc(base, u32(d - sl.disp_min), mean, norm_a, u32(y * w + x - d)));
        }
    }
    out.z = best;
    // At the ends of the search range the true match may lie outside it.
    if best < sl.ncc_min || best - second < sl.ncc_margin || best_d == d_lo || best_d == d_hi {
        depth[i] = out;
        return;
    }
    let cm = ncc(base, u32(best_d - 1 - sl.disp_min), mean, norm_a, u32(y * w + x - best_d + 1));
    let cp = ncc(base, u32(best_d + 1 - sl.disp_min), mean, norm_a, u32(y * w + x - best_d - 1));
    let den = cm - 2.0 * best + cp;
    var off = 0.0;
    if den < 0.0 {
        off = clamp(0.5 * (cm - cp) / den, -0.5, 0.5);
    }
    let disp = round((f32(best_d) + off) * sl.subpixel) / sl.subpixel;
    let inv_z = disp / sl.fb + 1.0 / sl.ref_z;
    var z = f32_inf();
    if inv_z > 0.0 {
        z = 1.0 / inv_z;
    }
    if z < sl.min_depth {
        z = f32_neg_inf();
    } else if z > sl.max_depth {
        z = f32_inf();
    }
    out = vec4<f32>(z, disp, best, select(0.0, 1.0, z > -1e30 && z < 1e30));
    depth[i] = out;
}
