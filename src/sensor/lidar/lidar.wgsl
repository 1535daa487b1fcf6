// Lidar passes (pipelines rangesim.lidar.rays, rangesim.lidar.accumulate, rangesim.lidar.returns):
// beams → sub-rays over the beam footprint at each beam's firing pose; hits → echoes (with
// continuation through transmissive surfaces); echoes → returns (pulsed: sorted, merged,
// selected; phase shift: phasor sum, wrap, optional two-frequency unwrapping).
// Includes types.wgsl and rng.wgsl. Rust side: src/sensor/lidar/mod.rs.

// Rust twin: GpuLidarBeam.
struct LidarBeam {
    azimuth: f32,
    elevation: f32,
    time: f32,
    index: u32,
    ring: u32,
    column: u32,
    _pad0: u32,
    _pad1: u32,
}

// Rust twin: GpuPoseSample.
struct PoseSample {
    rotation: vec4<f32>,
    position: vec4<f32>,
}

// Rust twin: GpuLidarParams.
struct LidarParams {
    beam_count: u32,
    subrays: u32,
    layer: u32,
    layers: u32,
    pose_count: u32,
    ranging: u32,
    returns: u32,
    seed: u32,
    frame: u32,
    sensor: u32,
    pose_dt: f32,
    divergence: f32,
    min_range: f32,
    max_range: f32,
    resolution: f32,
    range_noise: f32,
    min_separation: f32,
    threshold: f32,
    extinction: f32,
    modulation_hz: f32,
    modulation2_hz: f32,
    phase_noise: f32,
    _pad0: u32,
    _pad1: u32,
}

// Rust twin: GpuLidarEcho.
struct LidarEcho {
    range: f32,
    amplitude: f32,
    prim: u32,
    _pad: u32,
}

// Rust twin: GpuLidarOut.
struct LidarOut {
    p0: vec4<f32>,
    p1: vec4<f32>,
    range: vec2<f32>,
    count: u32,
    _pad: u32,
    prim: vec2<u32>,
    surface: vec2<f32>,
}

@group(0) @binding(0) var<uniform> lp: LidarParams;
@group(0) @binding(1) var<storage, read> beams: array<LidarBeam>;
@group(0) @binding(2) var<storage, read> poses: array<PoseSample>;
@group(0) @binding(3) var<storage, read_write> rays: array<Ray>;
@group(0) @binding(4) var<storage, read> hits: array<Hit>;
@group(0) @binding(5) var<storage, read> materials: array<Material>;
// Per sub-ray: path length so far (m), one-way throughput, footprint weight, unused.
@group(0) @binding(6) var<storage, read_write> state: array<vec4<f32>>;
// Per layer and sub-ray: echo range (m), amplitude (0 = none) and the triangle it came from.
@group(0) @binding(7) var<storage, read_write> echoes: array<LidarEcho>;
@group(0) @binding(8) var<storage, read_write> outs: array<LidarOut>;

const TAU: f32 = 6.2831853;
const GOLDEN_ANGLE: f32 = 2.3999632;
// Sub-rays × layers a beam can hold (32 × 3).
const MAX_ECHOES: u32 = 96u;
// Step past a transmissive surface before continuing, m.
const PASS_THROUGH: f32 = 1e-4;

fn quat_rotate(q: vec4<f32>, v: vec3<f32>) -> vec3<f32> {
    let t = 2.0 * cross(q.xyz, v);
    return v + q.w * t + cross(q.xyz, t);
}

// Sensor world pose at `t` s after the scan start: linear position, normalised-lerp rotation
// between the two nearest samples of the table.
fn pose_at(t: f32) -> PoseSample {
    let f = clamp(t / lp.pose_dt, 0.0, f32(lp.pose_count - 1u));
    let i = min(u32(floor(f)), lp.pose_count - 2u);
    let s = f - f32(i);
    let a = poses[i];
    let b = poses[i + 1u];
    var qb = b.rotation;
    if dot(a.rotation, qb) < 0.0 {
        qb = -qb;
    }
    return PoseSample(normalize(mix(a.rotation, qb, s)), mix(a.position, b.position, s));
}

fn beam_direction(b: LidarBeam) -> vec3<f32> {
    let ce = cos(b.elevation);
    return vec3<f32>(ce * cos(b.azimuth), ce * sin(b.azimuth), sin(b.elevation));
}

// Normalised radius² of sub-ray `s` of `n` on the sunflower disk (0 for a single ray).
fn sub_radius2(s: u32, n: u32) -> f32 {
    if n <= 1u {
        return 0.0;
    }
    return (f32(s) + 0.5) / f32(n);
}

// Gaussian footprint weight, 1/e² at the divergence edge, normalised over the n sub-rays.
fn sub_weight(s: u32, n: u32) -> f32 {
    var total = 0.0;
    for (var k = 0u; k < n; k++) {
        total += exp(-2.0 * sub_radius2(k, n));
    }
    return exp(-2.0 * sub_radius2(s, n)) / total;
}

@compute @workgroup_size(64)
fn make_rays(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    let n = lp.subrays;
    if i >= lp.beam_count * n {
        return;
    }
    let b = beams[i / n];
    let s = i % n;
    let c = beam_direction(b);
    var axis = vec3<f32>(0.0, 0.0, 1.0);
    if abs(c.z) > 0.9 {
        axis = vec3<f32>(1.0, 0.0, 0.0);
    }
    let u = normalize(cross(c, axis));
    let v = cross(c, u);
    let spin = TAU * rng_uniform(rng_key(lp.seed, lp.frame, lp.sensor, b.index), 7u);
    let alpha = sqrt(sub_radius2(s, n)) * 0.5 * lp.divergence;
    let beta = f32(s) * GOLDEN_ANGLE + spin;
    let d_sensor = normalize(c * cos(alpha) + (u * cos(beta) + v * sin(beta)) * sin(alpha));
    let pose = pose_at(b.time);
    rays[i] = Ray(pose.position.xyz, 0.0, normalize(quat_rotate(pose.rotation, d_sensor)), f32_inf());
    state[i] = vec4<f32>(0.0, 1.0, sub_weight(s, n), 0.0);
}

// Amplitude of an echo: reflectivity × (Lambertian + specular lobe toward the sensor) / r²,
// two-way atmospheric loss, two-way throughput of the surfaces passed, footprint weight; 0
// below the smallest normal float.
fn echo_amplitude(m: Material, cos_inc: f32, range: f32, st: vec4<f32>) -> f32 {
    let cos2 = 2.0 * cos_inc * cos_inc - 1.0;
    let lobe = pow(max(cos2, 0.0), m.specular_exponent);
    let angular = (1.0 - m.specularity) * cos_inc + m.specularity * lobe;
    let loss = exp(-2.0 * lp.extinction * range);
    let a = st.z * st.y * st.y * m.reflectivity * angular * loss / (range * range);
    return flush_subnormal(a);
}

@compute @workgroup_size(64)
fn accumulate(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    let count = lp.beam_count * lp.subrays;
    if i >= count {
        return;
    }
    let e = lp.layer * count + i;
    let h = hits[i];
    let st = state[i];
    var r = rays[i];
    if h.prim == NO_HIT || st.y <= 0.0 {
        // Spent: the later layers' casts leave it at once (the host casts only live rays).
        echoes[e] = LidarEcho(0.0, 0.0, NO_HIT, 0u);
        state[i] = vec4<f32>(st.x, 0.0, st.z, 0.0);
        r.tmax = 0.0;
        rays[i] = r;
        return;
    }
    let range = st.x + h.t;
    let m = materials[h.material];
    echoes[e] = LidarEcho(range, echo_amplitude(m, abs(dot(h.normal, r.dir)), range, st), h.prim, 0u);
    if m.transmission > 0.0 && lp.layer + 1u < lp.layers {
        r.origin = r.origin + r.dir * (h.t + PASS_THROUGH);
        rays[i] = r;
        state[i] = vec4<f32>(range + PASS_THROUGH, st.y * m.transmission, st.z, 0.0);
    } else {
        r.tmax = 0.0;
        rays[i] = r;
        state[i] = vec4<f32>(range, 0.0, st.z, 0.0);
    }
}

// REP 118 classification, after quantisation to the range resolution.
fn report(range: f32) -> f32 {
    var r = range;
    if lp.resolution > 0.0 {
        r = round(r / lp.resolution) * lp.resolution;
    }
    if r < lp.min_range {
        return f32_neg_inf();
    }
    if r > lp.max_range {
        return f32_inf();
    }
    return r;
}

fn wrap_phase(p: f32) -> f32 {
    return p - TAU * floor(p / TAU);
}

// Phasor sum of the echoes at modulation frequency f: (amplitude, phase in [0, 2π)).
fn phasor(f: f32, er: ptr<function, array<f32, MAX_ECHOES>>, ea: ptr<function, array<f32, MAX_ECHOES>>, n: u32) -> vec2<f32> {
    var s = vec2<f32>(0.0);
    let k = 2.0 * TAU * f / SPEED_OF_LIGHT;
    for (var j = 0u; j < n; j++) {
        let phi = wrap_phase(k * (*er)[j]);
        s += (*ea)[j] * vec2<f32>(cos(phi), sin(phi));
    }
    return vec2<f32>(length(s), wrap_phase(atan2(s.y, s.x)));
}

// Phase-shift ranging: d = φc/(4πf), wrapping at R_a = c/(2f); with a second frequency the
// integer number of wraps is the one whose predicted second phase fits best.
fn phase_range(key: u32, er: ptr<function, array<f32, MAX_ECHOES>>, ea: ptr<function, array<f32, MAX_ECHOES>>, n: u32) -> vec2<f32> {
    let p1 = phasor(lp.modulation_hz, er, ea, n);
    if n == 0u || p1.x < lp.threshold {
        return vec2<f32>(f32_nan(), 0.0);
    }
    let sigma = lp.phase_noise * sqrt(lp.threshold / p1.x);
    let phi1 = wrap_phase(p1.y + sigma * rng_normal(key, 0u));
    let ra1 = SPEED_OF_LIGHT / (2.0 * lp.modulation_hz);
    var d = phi1 / TAU * ra1;
    if lp.modulation2_hz > 0.0 {
        let p2 = phasor(lp.modulation2_hz, er, ea, n);
        let phi2 = wrap_phase(p2.y + lp.phase_noise * sqrt(lp.threshold / max(p2.x, 1e-30)) * rng_normal(key, 1u));
        let wraps = u32(ceil(lp.max_range / ra1)) + 1u;
        var best = 1e9;
        var best_d = d;
        for (var w = 0u; w < min(wraps, 4096u); w++) {
            let cand = d + f32(w) * ra1;
            let pred = wrap_phase(2.0 * TAU * lp.modulation2_hz * cand / SPEED_OF_LIGHT);
            let diff = abs(wrap_phase(pred - phi2 + 0.5 * TAU) - 0.5 * TAU);
            if diff < best {
                best = diff;
                best_d = cand;
            }
        }
        d = best_d;
    }
    return vec2<f32>(report(d), p1.x);
}

@compute @workgroup_size(64)
fn form_returns(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let bi = linear_index(gid, groups);
    if bi >= lp.beam_count {
        return;
    }
    let b = beams[bi];
    let count = lp.beam_count * lp.subrays;
    // Range and amplitude of each echo, and of each the triangle, range and amplitude of its
    // strongest part (merging sums echoes; the label is the strongest part's).
    var er: array<f32, MAX_ECHOES>;
    var ea: array<f32, MAX_ECHOES>;
    var ep: array<u32, MAX_ECHOES>;
    var es: array<f32, MAX_ECHOES>;
    var em: array<f32, MAX_ECHOES>;
    var n = 0u;
    for (var l = 0u; l < lp.layers; l++) {
        for (var s = 0u; s < lp.subrays; s++) {
            let e = echoes[l * count + bi * lp.subrays + s];
            if e.amplitude > 0.0 && n < MAX_ECHOES {
                // Insertion by range keeps the list sorted.
                var j = n;
                while j > 0u && er[j - 1u] > e.range {
                    er[j] = er[j - 1u];
                    ea[j] = ea[j - 1u];
                    ep[j] = ep[j - 1u];
                    j--;
                }
                er[j] = e.range;
                ea[j] = e.amplitude;
                ep[j] = e.prim;
                n++;
            }
        }
    }
    for (var j = 0u; j < n; j++) {
        es[j] = er[j];
        em[j] = ea[j];
    }
    let key = rng_key(lp.seed, lp.frame, lp.sensor, b.index);
    let dir = beam_direction(b);
    var out = LidarOut(vec4<f32>(f32_nan()), vec4<f32>(f32_nan()), vec2<f32>(f32_nan()), 0u, 0u, vec2<u32>(NO_HIT), vec2<f32>(f32_nan()));
    if lp.ranging == 1u {
        let pr = phase_range(key, &er, &ea, n);
        out.range.x = pr.x;
        out.p0 = vec4<f32>(dir * pr.x, pr.y);
        out.count = select(0u, 1u, pr.y > 0.0);
        if out.count > 0u {
            // A phasor sum of every echo: the surface is the strongest echo's.
            var k = 0u;
            for (var j = 1u; j < n; j++) {
                if ea[j] > ea[k] {
                    k = j;
                }
            }
            out.prim.x = ep[k];
            out.surface.x = er[k];
        }
        outs[bi] = out;
        return;
    }
    // Pulsed: merge echoes the pulse cannot separate (amplitude-weighted range), drop the
    // ones below the detection threshold, then pick the reported returns.
    var nc = 0u;
    var last = -1e30;
    for (var j = 0u; j < n; j++) {
        if nc > 0u && er[j] - last < lp.min_separation {
            let a = ea[nc - 1u] + ea[j];
            er[nc - 1u] = (er[nc - 1u] * ea[nc - 1u] + er[j] * ea[j]) / a;
            ea[nc - 1u] = a;
            if em[j] > em[nc - 1u] {
                ep[nc - 1u] = ep[j];
                es[nc - 1u] = es[j];
                em[nc - 1u] = em[j];
            }
        } else {
            er[nc] = er[j];
            ea[nc] = ea[j];
            ep[nc] = ep[j];
            es[nc] = es[j];
            em[nc] = em[j];
            nc++;
        }
        last = er[j];
    }
    var kept = 0u;
    for (var j = 0u; j < nc; j++) {
        if ea[j] >= lp.threshold {
            er[kept] = er[j];
            ea[kept] = ea[j];
            ep[kept] = ep[j];
            es[kept] = es[j];
            kept++;
        }
    }
    if kept == 0u {
        outs[bi] = out;
        return;
    }
    var strongest = 0u;
    for (var j = 1u; j < kept; j++) {
        if ea[j] > ea[strongest] {
            strongest = j;
        }
    }
    var first = strongest;
    var second = NO_HIT;
    if lp.returns == 0u {
        first = 0u;
    } else if lp.returns == 2u {
        first = kept - 1u;
    } else if lp.returns == 3u && kept > 1u {
        second = kept - 1u;
        if second == strongest {
            second = select(1u, 0u, strongest != 0u);
            for (var j = 0u; j < kept; j++) {
                if j != strongest && ea[j] > ea[second] {
                    second = j;
                }
            }
        }
    }
    let r0 = report(er[first] + lp.range_noise * rng_normal(key, 0u));
    out.range.x = r0;
    out.p0 = vec4<f32>(dir * r0, ea[first]);
    out.count = 1u;
    out.prim.x = ep[first];
    out.surface.x = es[first];
    if second != NO_HIT {
        let r1 = report(er[second] + lp.range_noise * rng_normal(key, 1u));
        out.range.y = r1;
        out.p1 = vec4<f32>(dir * r1, ea[second]);
        out.count = 2u;
        out.prim.y = ep[second];
        out.surface.y = es[second];
    }
    outs[bi] = out;
}
