// Sonar passes (pipelines rangesim.sonar.*): every emitter's ping sampled by rays over its beam
// pattern (weighted by D²), traced through specular bounces; at each hit the energy scattered
// back toward every receiver (a lobe around the mirror direction whose width is the material's
// acoustic roughness) is sent along a visibility ray and, if it arrives inside the receiver's
// listening window, binned by arrival time into that receiver's echo envelope. Only the live
// (path, receiver) echoes get a visibility ray: count_echoes counts them per path (marks them,
// one bit per receiver of the chunk: chunks have at most 32 receivers, and keeps their energy),
// scan_blocks and
// scan_totals turn the counts into offsets (an exclusive prefix sum, in blocks of SCAN_BLOCK
// paths), and scatter writes each path's marked echoes at its offset, in path then receiver
// order. bin_echoes also keeps, per envelope bin, the strongest echo's label (its energy on a
// log scale above the label's id, by atomicMax), so a reading names the surface it came from.
// Includes types.wgsl, rng.wgsl and the shared math.wgsl. Rust side: mod.rs, config.rs
// and ping.rs beside it; Rust twins: twin.rs.

// Rust twin: GpuTransducer.
struct Transducer {
    position: vec4<f32>,
    axis: vec4<f32>,
    side: vec4<f32>,
}

// Rust twin: GpuSonarParams.
struct SonarParams {
    transducers: u32,
    rays: u32,
    rx_first: u32,
    rx_count: u32,
    bins: u32,
    beam: u32,
    seed: u32,
    frame: u32,
    sensor: u32,
    ka: f32,
    half_angle: f32,
    max_angle: f32,
    speed: f32,
    bin_m: f32,
    max_range: f32,
    threshold: f32,
    absorption_db_per_m: f32,
    bounce: u32,
    energy_norm: f32,
    cos_max_angle: f32,
}

@group(0) @binding(0) var<uniform> sp: SonarParams;
@group(0) @binding(1) var<storage, read> transducers: array<Transducer>;
@group(0) @binding(2) var<storage, read_write> rays: array<Ray>;
@group(0) @binding(3) var<storage, read> hits: array<Hit>;
@group(0) @binding(4) var<storage, read> materials: array<Material>;
// Per path: length so far (m), energy, emitter index (as f32 bits), unused.
@group(0) @binding(5) var<storage, read_write> paths: array<vec4<f32>>;
// Per (path, receiver of the chunk): visibility ray toward the receiver.
// Compacted, in path then receiver order: visibility ray of each live echo.
@group(0) @binding(6) var<storage, read_write> shadows: array<Ray>;
// Compacted as `shadows`: energy of each live echo, its envelope word (receiver × bins + bin)
// and its surface's label id (both as f32 bits).
@group(0) @binding(7) var<storage, read_write> contribs: array<vec4<f32>>;
// Visibility results of the shadow rays.
@group(0) @binding(8) var<storage, read> shadow_hits: array<Hit>;
// Echo envelopes: receivers × bins, energy in units of threshold/1024; then, per word, the
// strongest echo's key (label_key).
@group(0) @binding(9) var<storage, read_write> envelope: array<atomic<u32>>;
// The compaction's prefix sum: per path its live echoes, then its offset in its block; per
// block (at paths + block) its total, then its offset; at paths + blocks the live echoes of
// the chunk; then per path (at paths + blocks + 1 + path) the bit mask of its live echoes.
@group(0) @binding(10) var<storage, read_write> scan: array<u32>;
// Per (path, receiver of the chunk): energy, envelope word and label id (as f32 bits) of a
// live echo, written where count_echoes marks one (the other slots are stale).
@group(0) @binding(11) var<storage, read_write> echoes: array<vec4<f32>>;
// The label id of each triangle (into the scene's table of distinct labels).
@group(0) @binding(12) var<storage, read> prim_label: array<u32>;

const TAU: f32 = 6.2831853;
const GOLDEN_ANGLE: f32 = 2.3999632;
const SURFACE_OFFSET: f32 = 1e-4;
// Fixed-point scale of the envelope: units per threshold.
const ENVELOPE_SCALE: f32 = 1024.0;
// Paths per block of the prefix sum.
const SCAN_BLOCK: u32 = 256u;

// v / |v| (`normalize` is v·inversesqrt(v·v) on some drivers).
fn unit(v: vec3<f32>) -> vec3<f32> {
    return v / length(v);
}

// Pressure directivity D(θ): circular piston 2·J1(ka·sin θ)/(ka·sin θ), or a cos² main lobe
// reaching zero at the half-angle. Rust twin: sonar::directivity.
fn directivity(theta: f32) -> f32 {
    if theta > sp.max_angle {
        return 0.0;
    }
    if sp.beam == 1u {
        if theta >= sp.half_angle {
            return 0.0;
        }
        let c = sin_cos(0.5 * 3.14159265 * theta / sp.half_angle).y;
        return c * c;
    }
    let x = sp.ka * sin_cos(theta).x;
    if abs(x) < 1e-4 {
        return 1.0;
    }
    return 2.0 * bessel_j1(x) / x;
}

@compute @workgroup_size(64)
fn make_rays(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    if i >= sp.transducers * sp.rays {
        return;
    }
    let e = i / sp.rays;
    let k = i % sp.rays;
    let t = transducers[e];
    // Fibonacci points on the cap θ ≤ max_angle (equal solid angle each), rotated per ping.
    let key = rng_key(sp.seed, sp.frame, sp.sensor, e);
    let cos_t = 1.0 - (f32(k) + rng_uniform(key, k)) / f32(sp.rays) * (1.0 - sp.cos_max_angle);
    let theta = acos_p(clamp(cos_t, -1.0, 1.0));
    let phi = f32(k) * GOLDEN_ANGLE + TAU * rng_uniform(key, 0xffffu);
    let up = cross(t.axis.xyz, t.side.xyz);
    let sc = sin_cos(phi);
    let d = unit(t.axis.xyz * cos_t + (t.side.xyz * sc.y + up * sc.x) * sin_cos(theta).x);
    let dtx = directivity(theta);
    // Energy share of this ray: D² over Σ D² of the emitter's equal-solid-angle cells.
    rays[i] = Ray(t.position.xyz, 0.0, d, f32_inf());
    paths[i] = vec4<f32>(0.0, dtx * dtx * sp.energy_norm, bitcast<f32>(e), 0.0);
}

// Energy scattered from a hit toward a receiver: acoustic reflectivity × lobe around the
// mirror direction (width from roughness) × receive directivity² × spherical spreading over
// the whole path × air absorption.
fn back_scatter(m: Material, mirror: vec3<f32>, to_rx: vec3<f32>, cos_rx: f32, path: f32, energy: f32) -> f32 {
    let psi = acos_p(clamp(dot(mirror, to_rx), -1.0, 1.0));
    let sigma = max(m.acoustic_roughness, 0.01) * 1.5707963;
    let lobe = exp_p(-0.5 * (psi / sigma) * (psi / sigma));
    let drx = directivity(acos_p(clamp(cos_rx, -1.0, 1.0)));
    // 10^(−α·L/10).
    let absorb = exp_p(-0.23025851 * sp.absorption_db_per_m * path);
    return energy * m.acoustic_reflectivity * lobe * drx * drx * absorb / (path * path);
}

// A path at its hit, as the echoes toward the receivers see it; energy 0 for a path that
// ended (a miss, or nothing left to carry).
struct Bounce {
    point: vec3<f32>,
    t_emit: f32,
    normal: vec3<f32>,
    length: f32,
    mirror: vec3<f32>,
    energy: f32,
    material: Material,
}

fn bounce_of(i: u32) -> Bounce {
    let h = hits[i];
    let r = rays[i];
    let p = paths[i];
    let alive = h.prim != NO_HIT && p.y > 0.0;
    var m = materials[0];
    if alive {
        m = materials[h.material];
    }
    let point = r.origin + r.dir * select(0.0, h.t, alive);
    let mirror = r.dir - 2.0 * dot(r.dir, h.normal) * h.normal;
    let t_emit = transducers[bitcast<u32>(p.z)].position.w;
    return Bounce(point, t_emit, h.normal, p.x + h.t, mirror, select(0.0, p.y, alive), m);
}

// One echo: its energy (0: none) and envelope word.
struct Echo {
    energy: f32,
    word: u32,
}

// The visibility ray from bounce `b` to receiver rx_first + c.
fn shadow_to(b: Bounce, c: u32) -> Ray {
    let v = transducers[sp.rx_first + c].position.xyz - b.point;
    let dist = length(v);
    return Ray(b.point + b.normal * SURFACE_OFFSET, 0.0, v / max(dist, 1e-6), dist - 2.0 * SURFACE_OFFSET);
}

// The echo of bounce `b` at receiver rx_first + c: there is one when the hit lies inside the
// receiver's cone, faces it, the sound arrives inside its listening window and below max
// range, and the energy is not negligible.
fn echo_at(b: Bounce, c: u32) -> Echo {
    var echo = Echo(0.0, 0u);
    let rx = transducers[sp.rx_first + c];
    let v = rx.position.xyz - b.point;
    // Inside the receiver's cone (cos θ > cos_max_angle ≥ 0), tested without a root or a
    // division: most receivers of a ring are not.
    let along = -dot(rx.axis.xyz, v);
    if along <= 0.0 || along * along <= sp.cos_max_angle * sp.cos_max_angle * dot(v, v) {
        return echo;
    }
    let dist = length(v);
    let u = v / max(dist, 1e-6);
    let cos_rx = dot(rx.axis.xyz, -u);
    let path = b.length + dist;
    let arrival = b.t_emit + path / sp.speed - rx.position.w;
    let range = 0.5 * arrival * sp.speed;
    if dot(u, b.normal) > 0.0 && arrival >= 0.0 && range < sp.max_range {
        let energy = back_scatter(b.material, b.mirror, u, cos_rx, path, b.energy);
        let bin = u32(range / sp.bin_m);
        if energy > 1e-4 * sp.threshold && bin < sp.bins {
            echo.energy = energy;
            echo.word = (sp.rx_first + c) * sp.bins + bin;
        }
    }
    return echo;
}

fn scan_blocks_of(paths: u32) -> u32 {
    return (paths + SCAN_BLOCK - 1u) / SCAN_BLOCK;
}

// Live echoes of each path at the receivers of the chunk.
@compute @workgroup_size(64)
fn count_echoes(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    if i >= sp.transducers * sp.rays {
        return;
    }
    let b = bounce_of(i);
    var mask = 0u;
    if b.energy > 0.0 {
        let label = prim_label[hits[i].prim];
        for (var c = 0u; c < sp.rx_count; c++) {
            let echo = echo_at(b, c);
            if echo.energy > 0.0 {
                mask |= 1u << c;
                echoes[i * sp.rx_count + c] = vec4<f32>(echo.energy, bitcast<f32>(echo.word), bitcast<f32>(label), 0.0);
            }
        }
    }
    scan[i] = countOneBits(mask);
    scan[i + sp.transducers * sp.rays + scan_blocks_of(sp.transducers * sp.rays) + 1u] = mask;
}

// Per block of SCAN_BLOCK paths: each path's count becomes its offset in the block (exclusive
// prefix sum), and the block's total is stored at paths + block.
@compute @workgroup_size(64)
fn scan_blocks(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let k = linear_index(gid, groups);
    let paths = sp.transducers * sp.rays;
    if k >= scan_blocks_of(paths) {
        return;
    }
    let end = min(paths, (k + 1u) * SCAN_BLOCK);
    var sum = 0u;
    for (var i = k * SCAN_BLOCK; i < end; i++) {
        let live = scan[i];
        scan[i] = sum;
        sum += live;
    }
    scan[paths + k] = sum;
}

// One invocation: the block totals become block offsets, and their sum (the chunk's live
// echoes, read back to size the visibility cast) is stored after them.
@compute @workgroup_size(64)
fn scan_totals(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    if linear_index(gid, groups) > 0u {
        return;
    }
    let paths = sp.transducers * sp.rays;
    let blocks = scan_blocks_of(paths);
    var sum = 0u;
    for (var k = 0u; k < blocks; k++) {
        let live = scan[paths + k];
        scan[paths + k] = sum;
        sum += live;
    }
    scan[paths + blocks] = sum;
}

// Each path's marked echoes, at its offset: energy and envelope word, and visibility ray.
@compute @workgroup_size(64)
fn scatter(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    let paths = sp.transducers * sp.rays;
    if i >= paths {
        return;
    }
    var mask = scan[paths + scan_blocks_of(paths) + 1u + i];
    if mask == 0u {
        return;
    }
    let b = bounce_of(i);
    var slot = scan[paths + i / SCAN_BLOCK] + scan[i];
    while mask != 0u {
        let c = firstTrailingBit(mask);
        contribs[slot] = echoes[i * sp.rx_count + c];
        shadows[slot] = shadow_to(b, c);
        slot += 1u;
        mask &= mask - 1u;
    }
}

// Every live echo whose visibility ray reached its receiver, into the envelope.
@compute @workgroup_size(64)
fn bin_echoes(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    let paths = sp.transducers * sp.rays;
    if i >= scan[paths + scan_blocks_of(paths)] || shadow_hits[i].prim != NO_HIT {
        return;
    }
    let c = contribs[i];
    let units = u32(min(c.x / sp.threshold * ENVELOPE_SCALE, 262144.0));
    if units > 0u {
        let word = bitcast<u32>(c.y);
        atomicAdd(&envelope[word], units);
        atomicMax(&envelope[sp.transducers * sp.bins + word], label_key(units, bitcast<u32>(c.z)));
    }
}

// The key of an echo of `units` from a surface of label id `label` (< 2^24): 8 log₂(units)
// in eighths of an octave (integer: the highest set bit and the three below it) above the id,
// so the strongest echo of a bin wins, ties by the larger id.
fn label_key(units: u32, label: u32) -> u32 {
    let top = firstLeadingBit(units);
    let eighths = select((units << (31u - top)) >> 28u, 0u, top == 0u) & 7u;
    return ((top * 8u + eighths) << 24u) | label;
}

// After a bounce's echoes are binned: continue every live path along the mirror direction,
// its energy scaled by the acoustic reflectivity.
@compute @workgroup_size(64)
fn reflect_paths(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    if i >= sp.transducers * sp.rays {
        return;
    }
    let h = hits[i];
    let r = rays[i];
    let p = paths[i];
    if h.prim == NO_HIT || p.y <= 0.0 {
        rays[i] = Ray(r.origin, 0.0, r.dir, 0.0);
        paths[i] = vec4<f32>(p.x, 0.0, p.z, 0.0);
        return;
    }
    let m = materials[h.material];
    let hit_point = r.origin + r.dir * h.t;
    let mirror = unit(r.dir - 2.0 * dot(r.dir, h.normal) * h.normal);
    rays[i] = Ray(hit_point + h.normal * SURFACE_OFFSET, 0.0, mirror, f32_inf());
    paths[i] = vec4<f32>(p.x + h.t, p.y * m.acoustic_reflectivity, p.z, 0.0);
}
