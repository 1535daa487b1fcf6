// IR proximity passes (pipelines rangesim.ir_proximity.*): each transducer's emitter cone as
// rays on a Vogel spiral, visibility rays from their hits toward the transducer's receiver
// lens, and per transducer the power-weighted triangulation depth the PSD reads, the received
// signal, and the output voltage from the sensor's curve. Includes types.wgsl,
// rng.wgsl and shared/projector.wgsl. Rust side: src/sensor/ir_proximity/mod.rs; twins:
// src/sensor/ir_proximity/twin.rs.

// Rust twin: GpuIrParams.
struct IrParams {
    transducers: u32,
    rays: u32,
    seed: u32,
    frame: u32,
    sensor: u32,
    curve_len: u32,
    tan_half: f32,
    inv_rays: f32,
    p_ref: f32,
    min_signal: f32,
    noise_v: f32,
    no_return_v: f32,
}

// Rust twin: GpuIrTransducer.
struct IrTransducer {
    emitter: vec4<f32>,
    receiver: vec4<f32>,
    axis: vec4<f32>,
    side: vec4<f32>,
    up: vec4<f32>,
}

// Rust twin: GpuIrReading.
struct IrReading {
    voltage: f32,
    depth: f32,
    signal: f32,
    true_depth: f32,
    prim: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

// The golden angle, rad: successive rays of the spiral turn by it.
const GOLDEN_ANGLE: f32 = 2.39996323;
// Bounds of the loops (the host validates rays and curve points within them).
const MAX_RAYS: u32 = 4096u;
const MAX_CURVE: u32 = 256u;

@group(0) @binding(0) var<uniform> ip: IrParams;
@group(0) @binding(1) var<storage, read_write> rays: array<Ray>;
@group(0) @binding(2) var<storage, read> hits: array<Hit>;
@group(0) @binding(3) var<storage, read> materials: array<Material>;
@group(0) @binding(4) var<storage, read_write> shadows: array<Ray>;
@group(0) @binding(5) var<storage, read> shadow_hits: array<Hit>;
@group(0) @binding(6) var<storage, read> transducers: array<IrTransducer>;
@group(0) @binding(7) var<storage, read> curve: array<vec2<f32>>;
@group(0) @binding(8) var<storage, read_write> readings: array<IrReading>;

// Ray i: transducer i / rays, spiral point k = i % rays at radius tan(half)·sqrt(k / (rays − 1))
// on the cone's unit-distance disk, azimuth k·golden angle; ray 0 on the axis.
@compute @workgroup_size(64)
fn make_rays(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    if i >= ip.transducers * ip.rays {
        return;
    }
    let t = transducers[i / ip.rays];
    let k = i % ip.rays;
    var r = 0.0;
    if ip.rays > 1u {
        r = ip.tan_half * sqrt(f32(k) / f32(ip.rays - 1u));
    }
    let phi = f32(k) * GOLDEN_ANGLE;
    let d = normalize(t.axis.xyz + (t.side.xyz * cos(phi) + t.up.xyz * sin(phi)) * r);
    rays[i] = Ray(t.emitter.xyz, 0.0, d, f32_inf());
}

@compute @workgroup_size(64)
fn make_shadow_rays(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    if i >= ip.transducers * ip.rays {
        return;
    }
    shadows[i] = shadow_ray_to(rays[i], hits[i], transducers[i / ip.rays].receiver.xyz);
}

// The output voltage at triangulated depth z: linear between the curve's points, beyond the
// last V_far + (V_last − V_far)·d_last / z (V_far = no_return_v).
fn curve_voltage(z: f32) -> f32 {
    let n = min(ip.curve_len, MAX_CURVE);
    var prev = curve[0];
    for (var i = 1u; i < n; i++) {
        let c = curve[i];
        if z <= c.x {
            return prev.y + (c.y - prev.y) * ((z - prev.x) / (c.x - prev.x));
        }
        prev = c;
    }
    return ip.no_return_v + (prev.y - ip.no_return_v) * (prev.x / z);
}

// Per transducer: the power each visible spot sends the receiver, diffuse (Lambert toward the
// receiver) and specular (the Phong lobe around the mirror direction), each at the depth the
// PSD triangulates it at (the spot; the emitter's mirror image for the specular part); the
// reading is the power-weighted 1/z centroid, the signal the power relative to the reference.
@compute @workgroup_size(64)
fn measure(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let j = linear_index(gid, groups);
    if j >= ip.transducers {
        return;
    }
    let t = transducers[j];
    var power = 0.0;
    var inv_depth = 0.0;
    for (var k = 0u; k < min(ip.rays, MAX_RAYS); k++) {
        let i = j * ip.rays + k;
        let h = hits[i];
        if h.prim == NO_HIT || shadow_hits[i].prim != NO_HIT {
            continue;
        }
        let ray = rays[i];
        let p = ray.origin + ray.dir * h.t;
        let q = t.receiver.xyz - p;
        let dist = length(q);
        let w = q / dist;
        let m = materials[h.material];
        let cos_r = abs(dot(h.normal, w));
        let mirrored = dot(ray.dir - h.normal * (2.0 * dot(ray.dir, h.normal)), w);
        var lobe = 0.0;
        if mirrored > 0.0 {
            lobe = pow(mirrored, m.specular_exponent);
        }
        let scale = ip.inv_rays * m.reflectivity / (dist * dist);
        let diffuse = scale * (1.0 - m.specularity) * cos_r;
        let specular = scale * m.specularity * lobe;
        let z = max(dot(p - t.emitter.xyz, t.axis.xyz), 1e-6);
        let z_mirror = max(z + dot(p - t.receiver.xyz, t.axis.xyz), 1e-6);
        power += diffuse + specular;
        inv_depth += diffuse / z + specular / z_mirror;
    }
    let signal = power / ip.p_ref;
    let axis = hits[j * ip.rays];
    var out = IrReading(ip.no_return_v, f32_nan(), signal, axis.t, axis.prim, 0u, 0u, 0u);
    if power > 0.0 && signal >= ip.min_signal {
        out.depth = power / inv_depth;
        out.voltage = curve_voltage(out.depth);
    }
    let key = rng_key(ip.seed, ip.frame, ip.sensor, j);
    out.voltage = max(out.voltage + ip.noise_v * rng_normal(key, 0u), 0.0);
    readings[j] = out;
}
