// Structured-light depth camera passes (pipelines rangesim.structured_light.*): camera rays
// (cast through glass by src/sensor/shared/projector/projector.wgsl), the IR image (pattern × reflectivity × cos /
// d² × the transmission of both paths + ambient + shot and read noise) and the reference image
// (the pattern on a plane at ref_z). Matching the two is src/sensor/shared/block_match/block_match.wgsl's.
// Includes types.wgsl and rng.wgsl. Rust side: src/sensor/structured_light/mod.rs.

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
    seed: u32,
    frame: u32,
    sensor: u32,
    fb: f32,
    ref_z: f32,
    gain: f32,
    ambient: f32,
    read_noise: f32,
    shot_k: f32,
    _pad: u32,
}

@group(0) @binding(0) var<uniform> sl: SlParams;
@group(0) @binding(1) var<storage, read_write> rays: array<Ray>;
// The casts' products (src/sensor/shared/projector/mod.rs): the surface each camera path ends on (through
// glass), and the transmission along the camera path (x) and toward the projector (y).
@group(0) @binding(2) var<storage, read> surface: array<Hit>;
@group(0) @binding(3) var<storage, read> materials: array<Material>;
@group(0) @binding(4) var<storage, read> throughput: array<vec2<f32>>;
// The projected pattern, projector pixels (same size as the image), row-major.
@group(0) @binding(5) var<storage, read> pattern: array<f32>;
// The IR image.
@group(0) @binding(6) var<storage, read_write> ir: array<f32>;
// The reference image: the pattern seen on the plane at ref_z.
@group(0) @binding(7) var<storage, read_write> reference: array<f32>;
// The scene's textures (shared/texture.wgsl): the IR image sees the albedo ρ·tex.
@group(0) @binding(8) var<storage, read> textures: array<Texture>;
@group(0) @binding(9) var<storage, read> texels: array<f32>;
@group(0) @binding(10) var<storage, read> prim_uv: array<vec2<f32>>;

@compute @workgroup_size(64)
fn make_rays(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    if i >= sl.width * sl.height {
        return;
    }
    rays[i] = pinhole_ray(i, sl.width, sl.intrinsics, sl.origin.xyz, sl.axis_x.xyz, sl.axis_y.xyz, sl.axis_z.xyz);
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
            signal = sl.gain * sample_pattern(u, v, sl.width, sl.height) * albedo(h, p) * cos_p / dist2 * (tp.x * tp.y);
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
    reference[i] = sample_pattern(u - sl.fb / sl.ref_z, v, sl.width, sl.height);
}
