// Light-striper passes (pipelines rangesim.light_striper.*): camera rays (cast through glass
// by src/sensor/shared/projector/projector.wgsl), the camera image of the light sheets (each
// Gaussian across its plane, its width the laser's divergence combined with the pixel
// footprint) on the scene's albedo under ambient light, with the detection score of each pixel;
// per stripe and image column (per crossing sheet and image row) the sub-pixel peak inside the
// sheet's band and its triangulation with the sheet's plane; and the grid's crossings. Includes
// types.wgsl, rng.wgsl and texture.wgsl. Rust side: src/sensor/light_striper/mod.rs, twin
// twin.rs.

// Rust twin: GpuStriperParams.
struct StriperParams {
    axis_x: vec4<f32>,
    axis_y: vec4<f32>,
    axis_z: vec4<f32>,
    origin: vec4<f32>,
    projector: vec4<f32>,
    body_x: vec4<f32>,
    body_y: vec4<f32>,
    body_z: vec4<f32>,
    intrinsics: vec4<f32>,
    laser: vec4<f32>,
    weights: vec4<f32>,
    depth: vec4<f32>,
    width: u32,
    height: u32,
    seed: u32,
    frame: u32,
    sheet_sigma: f32,
    gain: f32,
    ambient: f32,
    read_noise: f32,
    threshold: f32,
    sensor: u32,
    stripes: u32,
    columns: u32,
    rgb: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

// Rust twin: GpuStripePoint. point: body-frame x, y, z and the range from the camera (NaN
// where not found or not triangulated); pixel: u, v (NaN where not found), the peak's contrast
// over its background and the background (NaN where the band is empty); found: 1 when the
// peak stood the threshold.
struct StripePoint {
    point: vec4<f32>,
    pixel: vec4<f32>,
    found: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> lsp: StriperParams;
@group(0) @binding(1) var<storage, read_write> rays: array<Ray>;
// The casts' products (src/sensor/shared/projector/mod.rs): the surface each camera path ends on (through
// glass), and the transmission along the camera path (x) and toward the projector (y).
@group(0) @binding(2) var<storage, read> surface: array<Hit>;
@group(0) @binding(3) var<storage, read> materials: array<Material>;
@group(0) @binding(4) var<storage, read> throughput: array<vec2<f32>>;
// Per pixel: red, green, blue (a monochrome camera: its brightness in all three) and the score.
@group(0) @binding(5) var<storage, read_write> image: array<vec4<f32>>;
// Stripes × width entries (stripe k, column c at k·width + c), then columns × height (crossing
// sheet j, row r at stripes·width + j·height + r).
@group(0) @binding(6) var<storage, read_write> profile: array<StripePoint>;
// Every sheet's plane in the world: unit normal, w = its offset n·projector. Stripes, then
// crossing sheets.
@group(0) @binding(7) var<storage, read> planes: array<vec4<f32>>;
// Stripes × columns crossings (stripe k, crossing sheet j at k·columns + j).
@group(0) @binding(8) var<storage, read_write> crossings: array<StripePoint>;
// The scene's textures (shared/texture.wgsl): the camera sees the albedo.
@group(0) @binding(9) var<storage, read> textures: array<Texture>;
@group(0) @binding(10) var<storage, read> texels: array<f32>;
@group(0) @binding(11) var<storage, read> prim_uv: array<vec2<f32>>;

fn camera_dir(u: f32, v: f32) -> vec3<f32> {
    let f = lsp.intrinsics;
    return normalize(lsp.axis_x.xyz * ((u - f.z) / f.x) + lsp.axis_y.xyz * ((v - f.w) / f.y) + lsp.axis_z.xyz);
}

@compute @workgroup_size(64)
fn make_rays(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    if i >= lsp.width * lsp.height {
        return;
    }
    let d = camera_dir(f32(i % lsp.width) + 0.5, f32(i / lsp.width) + 0.5);
    rays[i] = Ray(lsp.origin.xyz, 0.0, d, f32_inf());
}

// The detection score of a pixel: its brightness (monochrome), or its colour excess along the
// laser's colour over its brightness (zero on a grey surface under white light, 1 for the pure
// laser colour).
fn score(c: vec3<f32>) -> f32 {
    if lsp.rgb == 0u {
        return c.x;
    }
    return dot(c, lsp.weights.xyz) / (c.x + c.y + c.z + lsp.weights.w);
}

@compute @workgroup_size(64)
fn shade(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    if i >= lsp.width * lsp.height {
        return;
    }
    let h = surface[i];
    let tp = throughput[i];
    var clean = vec3<f32>(0.0);
    if h.prim != NO_HIT {
        let dir = rays[i].dir;
        let p = rays[i].origin + dir * h.t;
        var signal = 0.0;
        if tp.y > 0.0 {
            let q = p - lsp.projector.xyz;
            let dist = length(q);
            // Each sheet's width at the surface: the laser's divergence combined with the
            // surface patch one pixel covers, measured along the sheet's normal n: the patch is
            // t/f across the ray's track on the surface and t/(f cos θ) along it, so its extent
            // along n is (t/f)·sqrt((n·along)²/cos² θ + |n in the surface|² − (n·along)²).
            let cos_cam = max(abs(dot(h.normal, dir)), 0.05);
            let along = normalize(dir - h.normal * dot(dir, h.normal));
            let spread = lsp.sheet_sigma * dist;
            let pixel = h.t / lsp.intrinsics.y;
            var sheets = 0.0;
            for (var s = 0u; s < lsp.stripes + lsp.columns; s++) {
                let pl = planes[s];
                let off = dot(p, pl.xyz) - pl.w;
                let na = dot(pl.xyz, along);
                let nn = dot(pl.xyz, h.normal);
                let cross_track = max(1.0 - nn * nn - na * na, 0.0);
                let footprint2 = pixel * pixel * (na * na / (cos_cam * cos_cam) + cross_track);
                let sigma = sqrt(spread * spread + 0.25 * footprint2);
                sheets += exp(-0.5 * (off / sigma) * (off / sigma));
            }
            let cos_p = abs(dot(h.normal, q)) / dist;
            signal = lsp.gain * cos_p / (dist * dist) * sheets * (tp.x * tp.y);
        }
        if lsp.rgb == 0u {
            clean = vec3<f32>(albedo(h, p) * (lsp.ambient * tp.x + signal));
        } else {
            clean = albedo_rgb(h, p) * (vec3<f32>(lsp.ambient * tp.x) + lsp.laser.xyz * signal);
        }
    }
    let key = rng_key(lsp.seed, lsp.frame, lsp.sensor, i);
    var c = vec3<f32>(0.0);
    if lsp.rgb == 0u {
        c = vec3<f32>(max(clean.x + lsp.read_noise * rng_normal(key, 0u), 0.0));
    } else {
        c.x = max(clean.x + lsp.read_noise * rng_normal(key, 0u), 0.0);
        c.y = max(clean.y + lsp.read_noise * rng_normal(key, 1u), 0.0);
        c.z = max(clean.z + lsp.read_noise * rng_normal(key, 2u), 0.0);
    }
    image[i] = vec4<f32>(c, score(c));
}

// The band of a sheet along one image line: the pixels (rows of column `line`, or columns of
// row `line` when `across`) where the sheet's plane `pl` can appear for depths along the
// optical axis within lsp.depth.xy; (lo, hi) inclusive, empty when lo > hi.
fn band(pl: vec4<f32>, line: u32, across: bool) -> vec2<i32> {
    let f = lsp.intrinsics;
    let n = pl.xyz;
    let e = pl.w - dot(n, lsp.origin.xyz);
    var a = 0.0;
    var b = 0.0;
    var focal = f.y;
    var centre = f.w;
    var extent = lsp.height;
    if across {
        let yo = (f32(line) + 0.5 - f.w) / f.y;
        a = dot(n, lsp.axis_y.xyz * yo + lsp.axis_z.xyz);
        b = dot(n, lsp.axis_x.xyz);
        focal = f.x;
        centre = f.z;
        extent = lsp.width;
    } else {
        let xo = (f32(line) + 0.5 - f.z) / f.x;
        a = dot(n, lsp.axis_x.xyz * xo + lsp.axis_z.xyz);
        b = dot(n, lsp.axis_y.xyz);
    }
    if abs(b) < 1e-6 {
        return vec2<i32>(1, 0);
    }
    let top = f32(extent) + 1.0;
    let v1 = clamp(centre + focal * ((e / lsp.depth.x - a) / b), -1.0, top);
    let v2 = clamp(centre + focal * ((e / lsp.depth.y - a) / b), -1.0, top);
    let lo = max(i32(floor(min(v1, v2))), 0);
    let hi = min(i32(floor(max(v1, v2))), i32(extent) - 1);
    return vec2<i32>(lo, hi);
}

// The camera ray through image point (u, v) met with the plane `pl`: body-frame point and the
// range from the camera; NaN where the ray meets the plane at less than the least angle
// (lsp.depth.z, its sine).
fn triangulate(u: f32, v: f32, pl: vec4<f32>) -> vec4<f32> {
    let d = camera_dir(u, v);
    let denom = dot(d, pl.xyz);
    if abs(denom) < lsp.depth.z {
        return vec4<f32>(f32_nan());
    }
    let t = (pl.w - dot(lsp.origin.xyz, pl.xyz)) / denom;
    let p = lsp.origin.xyz + d * t - lsp.origin.xyz;
    return vec4<f32>(dot(p, lsp.body_x.xyz), dot(p, lsp.body_y.xyz), dot(p, lsp.body_z.xyz), t);
}

// The score of pixel `k` along an image line: row k of column `line`, or column k of row `line`
// when `across`.
fn line_score(line: u32, k: i32, across: bool) -> f32 {
    if across {
        return image[line * lsp.width + u32(k)].w;
    }
    return image[u32(k) * lsp.width + line].w;
}

// Per stripe and column (and per crossing sheet and row): the highest score inside the sheet's
// band; its background, the mean score 5 and 6 pixels to either side; found when the peak
// stands the threshold above it; refined by the centroid of the score over the background on
// the pixels within 2 of the peak down to where it rises again; triangulated with the sheet's plane.
@compute @workgroup_size(64)
fn extract(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let e = linear_index(gid, groups);
    let per_columns = lsp.stripes * lsp.width;
    if e >= per_columns + lsp.columns * lsp.height {
        return;
    }
    var across = false;
    var sheet = e / lsp.width;
    var line = e % lsp.width;
    var extent = lsp.height;
    if e >= per_columns {
        across = true;
        sheet = lsp.stripes + (e - per_columns) / lsp.height;
        line = (e - per_columns) % lsp.height;
        extent = lsp.width;
    }
    let pl = planes[sheet];
    let span = band(pl, line, across);
    var out = StripePoint(vec4<f32>(f32_nan()), vec4<f32>(f32_nan()), 0u, 0u, 0u, 0u);
    if span.x > span.y {
        profile[e] = out;
        return;
    }
    var best = -1e30;
    var best_k = span.x;
    for (var k = span.x; k <= span.y; k++) {
        let s = line_score(line, k, across);
        if s > best {
            best = s;
            best_k = k;
        }
    }
    var bsum = 0.0;
    var bn = 0.0;
    for (var o = 5; o <= 6; o++) {
        if best_k - o >= 0 {
            bsum += line_score(line, best_k - o, across);
            bn += 1.0;
        }
        if best_k + o < i32(extent) {
            bsum += line_score(line, best_k + o, across);
            bn += 1.0;
        }
    }
    let background = bsum / max(bn, 1.0);
    let contrast = best - background;
    out.pixel.z = contrast;
    out.pixel.w = background;
    if contrast < lsp.threshold {
        profile[e] = out;
        return;
    }
    // The centroid's pixels: those within 2 of the peak down to where the score rises again, so
    // that a second peak close by (the other side of an edge) does not pull it.
    var lo = best_k;
    while lo > max(best_k - 2, 0) && line_score(line, lo - 1, across) <= line_score(line, lo, across) {
        lo -= 1;
    }
    var hi = best_k;
    while hi < min(best_k + 2, i32(extent) - 1) && line_score(line, hi + 1, across) <= line_score(line, hi, across) {
        hi += 1;
    }
    var sw = 0.0;
    var swk = 0.0;
    for (var k = lo; k <= hi; k++) {
        let v = max(line_score(line, k, across) - background, 0.0);
        sw += v;
        swk += v * (f32(k) + 0.5);
    }
    let at = swk / max(sw, 1e-20);
    var u = f32(line) + 0.5;
    var v = at;
    if across {
        u = at;
        v = f32(line) + 0.5;
    }
    out.point = triangulate(u, v, pl);
    out.pixel.x = u;
    out.pixel.y = v;
    out.found = 1u;
    profile[e] = out;
}

// Whether stripe k's row is known at the (continuous) column u: both columns around it found.
fn stripe_known_at(k: u32, u: f32) -> bool {
    let c0 = i32(floor(u - 0.5));
    if c0 < 0 || c0 + 1 >= i32(lsp.width) {
        return false;
    }
    return profile[k * lsp.width + u32(c0)].found == 1u && profile[k * lsp.width + u32(c0) + 1u].found == 1u;
}

// Stripe k's sub-pixel row at the column u, interpolated between the two columns around it
// (both found: stripe_known_at).
fn stripe_row_at(k: u32, u: f32) -> f32 {
    let c0 = u32(floor(u - 0.5));
    let a = profile[k * lsp.width + c0].pixel.y;
    let b = profile[k * lsp.width + c0 + 1u].pixel.y;
    return a + (b - a) * (u - 0.5 - f32(c0));
}

// Least-squares line through the found points of profile entries base + i (i in lo..=hi,
// skipping those within 3 px of `at`), of the pixel coordinate `coord` (0: u, 1: v) against
// i + 0.5 − at: (value at `at`, slope, points); points 0 when fewer than 4 or degenerate.
fn local_line(base: u32, lo: i32, hi: i32, at: f32, coord: u32) -> vec3<f32> {
    var n = 0.0;
    var sx = 0.0;
    var sy = 0.0;
    var sxx = 0.0;
    var sxy = 0.0;
    for (var i = lo; i <= hi; i++) {
        let x = f32(i) + 0.5 - at;
        let e = profile[base + u32(i)];
        if abs(x) <= 3.0 || e.found == 0u {
            continue;
        }
        let y = e.pixel[coord];
        n += 1.0;
        sx += x;
        sy += y;
        sxx += x * x;
        sxy += x * y;
    }
    let det = n * sxx - sx * sx;
    if n < 4.0 || det < 1e-3 {
        return vec3<f32>(0.0);
    }
    let slope = (n * sxy - sx * sy) / det;
    return vec3<f32>((sy - slope * sx) / n, slope, n);
}

// Per stripe k and crossing sheet j: where j's curve (a column per row) meets k's (a row per
// column). First a guess: the first pair of neighbouring rows, both found, between which the
// stripe's row passes the crossing's (their differences less than 2 px apart, so both are one
// surface). Near a crossing each sheet's light biases the other's peak, so each curve is then
// fitted by a line on its found points 4 to 10 px from the guess on either side, and the
// crossing is where the two lines meet; triangulated with the stripe's plane (the crossing
// sheets nearly hold the baseline, the stripes do not).
@compute @workgroup_size(64)
fn cross(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    if i >= lsp.stripes * lsp.columns {
        return;
    }
    let k = i / lsp.columns;
    let j = i % lsp.columns;
    let base = lsp.stripes * lsp.width + j * lsp.height;
    var out = StripePoint(vec4<f32>(f32_nan()), vec4<f32>(f32_nan()), 0u, 0u, 0u, 0u);
    var have = false;
    var prev = 0.0;
    var prev_u = 0.0;
    var guess = vec2<f32>(-1.0);
    var contrast = 0.0;
    for (var r = 0u; r < lsp.height; r++) {
        let here = profile[base + r];
        let u = here.pixel.x;
        if here.found == 0u || !stripe_known_at(k, u) {
            have = false;
            continue;
        }
        let f = stripe_row_at(k, u) - (f32(r) + 0.5);
        if have && abs(f - prev) < 2.0 && (prev <= 0.0) != (f <= 0.0) {
            let a = prev / (prev - f);
            guess = vec2<f32>(prev_u + (u - prev_u) * a, f32(r) - 0.5 + a);
            contrast = here.pixel.z;
            break;
        }
        have = true;
        prev = f;
        prev_u = u;
    }
    if guess.x < 0.0 {
        crossings[i] = out;
        return;
    }
    let c0 = i32(floor(guess.x));
    let r0 = i32(floor(guess.y));
    let row = local_line(k * lsp.width, max(c0 - 10, 0), min(c0 + 10, i32(lsp.width) - 1), guess.x, 1u);
    let col = local_line(base, max(r0 - 10, 0), min(r0 + 10, i32(lsp.height) - 1), guess.y, 0u);
    let den = 1.0 - col.y * row.y;
    if row.z == 0.0 || col.z == 0.0 || abs(den) < 1e-3 {
        crossings[i] = out;
        return;
    }
    // v − v₀ = (α − v₀) + β (u − u₀) and u − u₀ = (γ − u₀) + δ (v − v₀).
    let a = row.x - guess.y;
    let g = col.x - guess.x;
    let du = (g + col.y * a) / den;
    let dv = a + row.y * du;
    let cu = guess.x + du;
    let cv = guess.y + dv;
    let column = min(u32(max(cu, 0.0)), lsp.width - 1u);
    out.point = triangulate(cu, cv, planes[k]);
    out.pixel = vec4<f32>(cu, cv, min(contrast, profile[k * lsp.width + column].pixel.z), 0.0);
    out.found = 1u;
    crossings[i] = out;
}
