// Time-of-flight camera passes (pipelines rangesim.tof.*): sub-rays over every pixel's
// footprint; their returns as phasors per modulation frequency (continuing through
// transmissive surfaces); one diffuse bounce per multipath sample from where each path ended,
// and a visibility ray from the bounce's hit back to the emitter (which lights the camera's
// field of view); then per pixel the phasor
// sum (direct + multipath), the four correlation taps with shot and read noise and
// saturation, the phase and amplitude per frequency, unwrapping across the frequencies,
// confidence, validity and depth.
// Includes types.wgsl, rng.wgsl and shared/projector.wgsl. Rust side:
// src/sensor/tof/mod.rs; twins: src/sensor/tof/twin.rs.

// Rust twin: GpuTofParams.
struct TofParams {
    axis_x: vec4<f32>,
    axis_y: vec4<f32>,
    axis_z: vec4<f32>,
    origin: vec4<f32>,
    intrinsics: vec4<f32>,
    frequencies: vec4<f32>,
    width: u32,
    height: u32,
    samples: u32,
    freq_count: u32,
    layer: u32,
    layers: u32,
    multipath_rays: u32,
    candidates: u32,
    seed: u32,
    frame: u32,
    sensor: u32,
    _pad0: u32,
    gain: f32,
    ambient: f32,
    read_noise: f32,
    full_well: f32,
    min_amplitude: f32,
    min_confidence: f32,
    min_range: f32,
    max_range: f32,
}

// Rust twin: GpuTofPixel.
struct TofPixel {
    depth: f32,
    distance: f32,
    amplitude: f32,
    confidence: f32,
    status: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> tp: TofParams;
// Sub-rays: the image at n × its resolution, row-major (n = samples).
@group(0) @binding(1) var<storage, read_write> rays: array<Ray>;
@group(0) @binding(2) var<storage, read> hits: array<Hit>;
@group(0) @binding(3) var<storage, read> materials: array<Material>;
// Per sub-ray: path length so far (m), one-way throughput of the surfaces passed, unused ×2.
@group(0) @binding(4) var<storage, read_write> state: array<vec4<f32>>;
// Per sub-ray, ACC_STRIDE entries: its phasor (electrons) at each frequency, then
// (Σ amplitudes: the light's own offset, unused).
@group(0) @binding(5) var<storage, read_write> acc: array<vec2<f32>>;
// Per sub-ray, two entries: the point its path ended on with w = throughput × albedo
// (0: no surface), and that surface's normal (facing the camera side; w unused).
@group(0) @binding(6) var<storage, read_write> surface: array<vec4<f32>>;
// Per pixel and multipath sample (pixel · multipath_rays + j): the bounce ray and its hit.
@group(0) @binding(7) var<storage, read_write> bounces: array<Ray>;
@group(0) @binding(8) var<storage, read> bounce_hits: array<Hit>;
// The visibility ray from each bounce hit toward the emitter, and its hit (a miss: lit).
@group(0) @binding(9) var<storage, read_write> lights: array<Ray>;
@group(0) @binding(10) var<storage, read> light_hits: array<Hit>;
@group(0) @binding(11) var<storage, read_write> pixels: array<TofPixel>;
// The scene's textures (shared/texture.wgsl): surfaces return light by their albedo ρ·tex.
@group(0) @binding(12) var<storage, read> textures: array<Texture>;
@group(0) @binding(13) var<storage, read> texels: array<f32>;
@group(0) @binding(14) var<storage, read> prim_uv: array<vec2<f32>>;

const TAU: f32 = 6.2831853;
// Modulation frequencies at most.
const MAX_FREQS: u32 = 4u;
// Entries of `acc` per sub-ray: MAX_FREQS phasors and the offset.
const ACC_STRIDE: u32 = 5u;
// Step past a transmissive surface before continuing, m.
const PASS_THROUGH: f32 = 1e-4;
// Bounds of the loops over wrap candidates and multipath samples (the config keeps within).
const MAX_CANDIDATES: u32 = 4096u;
const MAX_MULTIPATH: u32 = 64u;
// First uniform draw of the bounce directions (the tap noise uses draws 0..63).
const BOUNCE_DRAWS: u32 = 64u;

const VALID: u32 = 0u;
const LOW_AMPLITUDE: u32 = 1u;
const SATURATED: u32 = 2u;
const LOW_CONFIDENCE: u32 = 3u;
const OUT_OF_RANGE: u32 = 4u;

fn sub_ray_count() -> u32 {
    return tp.width * tp.height * tp.samples * tp.samples;
}

fn wrap_phase(p: f32) -> f32 {
    return p - TAU * floor(p / TAU);
}

// `p` wrapped into [−π, π).
fn wrap_signed(p: f32) -> f32 {
    return wrap_phase(p + 0.5 * TAU) - 0.5 * TAU;
}

// Ambiguity range c/(2f) of frequency `f`, m.
fn ambiguity(f: u32) -> f32 {
    return SPEED_OF_LIGHT / (2.0 * tp.frequencies[f]);
}

@compute @workgroup_size(64)
fn make_rays(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    if i >= sub_ray_count() {
        return;
    }
    let n = tp.samples;
    let sw = tp.width * n;
    // Sub-ray (X, Y) of the n-times image sees pixel coordinates ((X + ½)/n, (Y + ½)/n).
    let f = tp.intrinsics;
    let x = ((f32(i % sw) + 0.5) / f32(n) - f.z) / f.x;
    let y = ((f32(i / sw) + 0.5) / f32(n) - f.w) / f.y;
    let d = normalize(tp.axis_x.xyz * x + tp.axis_y.xyz * y + tp.axis_z.xyz);
    rays[i] = Ray(tp.origin.xyz, 0.0, d, f32_inf());
    state[i] = vec4<f32>(0.0, 1.0, 0.0, 0.0);
    for (var k = 0u; k < ACC_STRIDE; k++) {
        acc[i * ACC_STRIDE + k] = vec2<f32>(0.0);
    }
    surface[2u * i] = vec4<f32>(0.0);
    surface[2u * i + 1u] = vec4<f32>(0.0);
}

// Electrons of a surface's return to one sub-ray: gain × albedo ρ × (Lambertian cos +
// specular lobe toward the camera) / r², × T² of the panes passed, ÷ the n² sub-rays; 0 below
// the smallest normal float (a glancing glossy pane's lobe gets there).
fn direct_amplitude(m: Material, rho: f32, cos_inc: f32, range: f32, st: vec4<f32>) -> f32 {
    let cos2 = 2.0 * cos_inc * cos_inc - 1.0;
    let lobe = pow(max(cos2, 0.0), m.specular_exponent);
    let angular = (1.0 - m.specularity) * cos_inc + m.specularity * lobe;
    let footprint = f32(tp.samples * tp.samples);
    return flush_subnormal(tp.gain * st.y * st.y * rho * angular / (range * range) / footprint);
}

// Phase of one-way distance d at frequency f: 4π f d / c, in [0, 2π).
fn phase_of(f: u32, d: f32) -> f32 {
    return wrap_phase(2.0 * TAU * tp.frequencies[f] * d / SPEED_OF_LIGHT);
}

@compute @workgroup_size(64)
fn accumulate(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    if i >= sub_ray_count() {
        return;
    }
    let h = hits[i];
    let st = state[i];
    var r = rays[i];
    if h.prim == NO_HIT || st.y <= 0.0 {
        // Spent: the later layers' casts leave it at once.
        state[i] = vec4<f32>(st.x, 0.0, 0.0, 0.0);
        r.tmax = 0.0;
        rays[i] = r;
        return;
    }
    let range = st.x + h.t;
    let m = materials[h.material];
    let rho = albedo(h, r.origin + r.dir * h.t);
    let a = direct_amplitude(m, rho, abs(dot(h.normal, r.dir)), range, st);
    for (var f = 0u; f < min(tp.freq_count, MAX_FREQS); f++) {
        let sc = sin_cos(phase_of(f, range));
        acc[i * ACC_STRIDE + f] += a * sc.yx;
    }
    acc[i * ACC_STRIDE + MAX_FREQS].x += a;
    if m.transmission > 0.0 && tp.layer + 1u < tp.layers {
        r.origin = r.origin + r.dir * (h.t + PASS_THROUGH);
        rays[i] = r;
        state[i] = vec4<f32>(range + PASS_THROUGH, st.y * m.transmission, 0.0, 0.0);
    } else {
        // The path ends here: the surface its multipath samples start from.
        surface[2u * i] = vec4<f32>(r.origin + r.dir * h.t, st.y * rho);
        surface[2u * i + 1u] = vec4<f32>(h.normal, 0.0);
        r.tmax = 0.0;
        rays[i] = r;
        state[i] = vec4<f32>(range, 0.0, 0.0, 0.0);
    }
}

// The sub-ray of `pixel` whose surface multipath sample j starts from: j mod n² in row order
// of the pixel's n × n sub-rays.
fn sample_sub_ray(pixel: u32, j: u32) -> u32 {
    let n = tp.samples;
    let s = j % (n * n);
    let x = pixel % tp.width;
    let y = pixel / tp.width;
    return (y * n + s / n) * (tp.width * n) + x * n + s % n;
}

// Cosine-weighted direction about unit normal `nrm` from uniforms u1, u2 (a uniform point on
// the unit disk lifted to the hemisphere), in the branchless basis of Duff et al. (2017).
fn cosine_direction(nrm: vec3<f32>, u1: f32, u2: f32) -> vec3<f32> {
    let s = select(-1.0, 1.0, nrm.z >= 0.0);
    let a = -1.0 / (s + nrm.z);
    let b = nrm.x * nrm.y * a;
    let t = vec3<f32>(1.0 + s * nrm.x * nrm.x * a, s * b, -s * nrm.x);
    let bt = vec3<f32>(b, s + nrm.y * nrm.y * a, -nrm.y);
    let r = sqrt(u1);
    let phi = TAU * u2;
    return normalize(t * (r * cos(phi)) + bt * (r * sin(phi)) + nrm * sqrt(max(1.0 - u1, 0.0)));
}

@compute @workgroup_size(64)
fn make_bounce_rays(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    let m = tp.multipath_rays;
    if i >= tp.width * tp.height * m {
        return;
    }
    let pixel = i / m;
    let j = i % m;
    let sub = sample_sub_ray(pixel, j);
    let p = surface[2u * sub];
    let nrm = surface[2u * sub + 1u].xyz;
    if p.w <= 0.0 {
        // No surface: a disabled ray (finite origin, empty interval).
        bounces[i] = Ray(tp.origin.xyz, 0.0, tp.axis_z.xyz, 0.0);
        return;
    }
    let key = rng_key(tp.seed, tp.frame, tp.sensor, pixel);
    let u1 = rng_uniform(key, BOUNCE_DRAWS + 2u * j);
    let u2 = rng_uniform(key, BOUNCE_DRAWS + 2u * j + 1u);
    bounces[i] = Ray(p.xyz + nrm * 1e-4, 0.0, cosine_direction(nrm, u1, u2), f32_inf());
}

@compute @workgroup_size(64)
fn make_visibility_rays(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    if i >= tp.width * tp.height * tp.multipath_rays {
        return;
    }
    lights[i] = shadow_ray_to(bounces[i], bounce_hits[i], tp.origin.xyz);
}

// Whether the emitter lights point `q`: it floods the camera's field of view (q projects
// into the image).
fn lit(q: vec3<f32>) -> bool {
    let v = q - tp.origin.xyz;
    let z = dot(v, tp.axis_z.xyz);
    if z <= 0.0 {
        return false;
    }
    let u = tp.intrinsics.x * dot(v, tp.axis_x.xyz) / z + tp.intrinsics.z;
    let w = tp.intrinsics.y * dot(v, tp.axis_y.xyz) / z + tp.intrinsics.w;
    return u >= 0.0 && u <= f32(tp.width) && w >= 0.0 && w <= f32(tp.height);
}

@compute @workgroup_size(64)
fn resolve(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    if i >= tp.width * tp.height {
        return;
    }
    let n = tp.samples;
    let nf = min(tp.freq_count, MAX_FREQS);
    let x = i % tp.width;
    let y = i / tp.width;
    // The pixel's phasor per frequency: its sub-rays' returns...
    var ph: array<vec2<f32>, MAX_FREQS>;
    var offset = 0.0;
    for (var sy = 0u; sy < n; sy++) {
        for (var sx = 0u; sx < n; sx++) {
            let s = ((y * n + sy) * (tp.width * n) + x * n + sx) * ACC_STRIDE;
            for (var f = 0u; f < nf; f++) {
                ph[f] += acc[s + f];
            }
            offset += acc[s + MAX_FREQS].x;
        }
    }
    // ... and the light that reached its surfaces over one diffuse bounce: camera → q → p →
    // camera, q lit by the emitter, radiance ρ_q/π·E_q, the cosine-weighted pdf's π.
    let m = min(tp.multipath_rays, MAX_MULTIPATH);
    for (var j = 0u; j < m; j++) {
        let b = i * tp.multipath_rays + j;
        let h = bounce_hits[b];
        if h.prim == NO_HIT || light_hits[b].prim != NO_HIT {
            continue;
        }
        let ray = bounces[b];
        let q = ray.origin + ray.dir * h.t;
        let to_cam = tp.origin.xyz - q;
        if !lit(q) {
            continue;
        }
        let p = surface[2u * sample_sub_ray(i, j)];
        let dq = length(to_cam);
        let cos_q = abs(dot(h.normal, to_cam)) / dq;
        let path = dq + h.t + length(p.xyz - tp.origin.xyz);
        let a = tp.gain * p.w * albedo(h, q) * cos_q / (dq * dq) / f32(m);
        for (var f = 0u; f < nf; f++) {
            let sc = sin_cos(phase_of(f, 0.5 * path));
            ph[f] += a * sc.yx;
        }
        offset += a;
    }
    // Four taps A_k = B + a·cos(φ + kπ/2) per frequency, B = ambient + the light's offset;
    // shot noise (variance = electrons) and read noise, independent Gaussians drawn as one of
    // their summed variance, both normals of each Box–Muller pair used; saturation at the
    // full well.
    let key = rng_key(tp.seed, tp.frame, tp.sensor, i);
    let base = tp.ambient + offset;
    var saturated = false;
    var dist: array<f32, MAX_FREQS>;
    var amp: array<f32, MAX_FREQS>;
    var amp_min = f32_inf();
    var amp_sum = 0.0;
    var hi = 0u;
    for (var f = 0u; f < nf; f++) {
        var taps = array<f32, 4>(base + ph[f].x, base - ph[f].y, base - ph[f].x, base + ph[f].y);
        let noise = array<vec2<f32>, 2>(rng_normal_pair(key, 2u * f), rng_normal_pair(key, 2u * f + 1u));
        for (var k = 0u; k < 4u; k++) {
            let clean = taps[k];
            let sigma = sqrt(max(clean, 0.0) + tp.read_noise * tp.read_noise);
            let t = clean + sigma * noise[k / 2u][k % 2u];
            if t >= tp.full_well {
                saturated = true;
            }
            taps[k] = clamp(t, 0.0, tp.full_well);
        }
        let c = taps[0] - taps[2];
        let s = taps[3] - taps[1];
        amp[f] = 0.5 * sqrt(c * c + s * s);
        dist[f] = wrap_phase(atan2(s, c)) / TAU * ambiguity(f);
        amp_min = min(amp_min, amp[f]);
        amp_sum += amp[f];
        if tp.frequencies[f] > tp.frequencies[hi] {
            hi = f;
        }
    }
    // Unwrapping: the wrap count of the highest frequency whose distance the others' phases
    // agree with best (least Σ of squared phase residuals), within c/(2·gcd).
    let r_hi = ambiguity(hi);
    var best_cost = f32_inf();
    var best = dist[hi];
    for (var w = 0u; w < min(tp.candidates, MAX_CANDIDATES); w++) {
        let cand = dist[hi] + f32(w) * r_hi;
        var cost = 0.0;
        for (var f = 0u; f < nf; f++) {
            let e = wrap_signed(TAU * (dist[f] - cand) / ambiguity(f));
            cost += e * e;
        }
        if cost < best_cost {
            best_cost = cost;
            best = cand;
        }
    }
    // Each frequency unwrapped next to it; the inverse-variance mean (σ_d ∝ 1/(a·f)).
    var unwrapped: array<f32, MAX_FREQS>;
    var sum_w = 0.0;
    var sum_wd = 0.0;
    for (var f = 0u; f < nf; f++) {
        let ra = ambiguity(f);
        unwrapped[f] = dist[f] + round((best - dist[f]) / ra) * ra;
        let w = amp[f] * tp.frequencies[f] / tp.frequencies[hi];
        sum_w += w * w;
        sum_wd += w * w * unwrapped[f];
    }
    var d = best;
    if sum_w > 0.0 {
        d = sum_wd / sum_w;
    }
    // Confidence: 1 − rms phase residual / (π/2).
    var res = 0.0;
    for (var f = 0u; f < nf; f++) {
        let e = TAU * (unwrapped[f] - d) / ambiguity(f);
        res += e * e;
    }
    let confidence = max(0.0, 1.0 - sqrt(res / f32(nf)) / (0.25 * TAU));
    var status = VALID;
    if saturated {
        status = SATURATED;
    } else if amp_min < tp.min_amplitude {
        status = LOW_AMPLITUDE;
    } else if confidence < tp.min_confidence {
        status = LOW_CONFIDENCE;
    } else if d < tp.min_range || d > tp.max_range {
        status = OUT_OF_RANGE;
    }
    // Depth: the distance along the pixel centre's ray, projected on the optical axis.
    let fi = tp.intrinsics;
    let ox = (f32(x) + 0.5 - fi.z) / fi.x;
    let oy = (f32(y) + 0.5 - fi.w) / fi.y;
    var depth = f32_nan();
    if status == VALID {
        depth = d / sqrt(ox * ox + oy * oy + 1.0);
    }
    pixels[i] = TofPixel(depth, d, amp_sum / f32(nf), confidence, status, 0u, 0u, 0u);
}
