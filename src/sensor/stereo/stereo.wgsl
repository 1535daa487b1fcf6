// Stereo pair passes (pipelines rangesim.stereo.*): each camera's rays, its image (ambient
// light × albedo × the transmission of the camera path, plus the dot projector's light when it
// is on, shot and read noise, saturating at 1), and the left-right consistency check of the two
// block matches (rangesim.block_match.*). Includes types.wgsl, rng.wgsl,
// shared/pattern.wgsl and shared/texture.wgsl. Rust side: src/sensor/stereo/mod.rs.

// Rust twin: GpuStereoParams.
struct StereoParams {
    axis_x: vec4<f32>,
    axis_y: vec4<f32>,
    axis_z: vec4<f32>,
    // The camera these passes run for (left or right), world.
    origin: vec4<f32>,
    projector: vec4<f32>,
    intrinsics: vec4<f32>,
    width: u32,
    height: u32,
    // 0 left, 1 right.
    camera: u32,
    // 1 when the dot projector is on.
    projector_on: u32,
    seed: u32,
    frame: u32,
    sensor: u32,
    _pad0: u32,
    ambient: f32,
    gain: f32,
    read_noise: f32,
    shot_k: f32,
    lr_max: f32,
    _pad1: f32,
    _pad2: f32,
    _pad3: f32,
}

@group(0) @binding(0) var<uniform> sp: StereoParams;
@group(0) @binding(1) var<storage, read_write> rays: array<Ray>;
// The first opaque surface of each camera ray (ProjectorCasts), and the transmission of the
// camera path (x) and of the path to the projector (y, 0 in its shadow).
@group(0) @binding(2) var<storage, read> surface: array<Hit>;
@group(0) @binding(3) var<storage, read> materials: array<Material>;
@group(0) @binding(4) var<storage, read> throughput: array<vec2<f32>>;
// The projected pattern, projector pixels (same size and intrinsics as the cameras), row-major.
@group(0) @binding(5) var<storage, read> pattern: array<f32>;
// This camera's image.
@group(0) @binding(6) var<storage, read_write> image: array<f32>;
// The two matches (BlockMatcher outputs: depth, disparity, correlation, valid): left against
// right, right against left.
@group(0) @binding(7) var<storage, read> left_match: array<vec4<f32>>;
@group(0) @binding(8) var<storage, read> right_match: array<vec4<f32>>;
// Per pixel of the left image: depth (m, REP 118), disparity (px), correlation, valid (1/0).
@group(0) @binding(9) var<storage, read_write> result: array<vec4<f32>>;
// The scene's textures (shared/texture.wgsl).
@group(0) @binding(10) var<storage, read> textures: array<Texture>;
@group(0) @binding(11) var<storage, read> texels: array<f32>;
@group(0) @binding(12) var<storage, read> prim_uv: array<vec2<f32>>;

@compute @workgroup_size(64)
fn make_rays(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    if i >= sp.width * sp.height {
        return;
    }
    rays[i] = pinhole_ray(i, sp.width, sp.intrinsics, sp.origin.xyz, sp.axis_x.xyz, sp.axis_y.xyz, sp.axis_z.xyz);
}

// The projector's light at world point p with normal n: gain × pattern × cos / d² (the pattern
// is 0 outside the projector's image).
fn projector_light(p: vec3<f32>, n: vec3<f32>) -> f32 {
    let q = p - sp.projector.xyz;
    let zp = dot(q, sp.axis_z.xyz);
    if zp <= 0.0 {
        return 0.0;
    }
    let f = sp.intrinsics;
    let u = f.x * dot(q, sp.axis_x.xyz) / zp + f.z;
    let v = f.y * dot(q, sp.axis_y.xyz) / zp + f.w;
    let dist2 = dot(q, q);
    let cos_p = abs(dot(n, q)) / sqrt(dist2);
    return sp.gain * sample_pattern(u, v, sp.width, sp.height) * cos_p / dist2;
}

@compute @workgroup_size(64)
fn shade(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    let n = sp.width * sp.height;
    if i >= n {
        return;
    }
    let s = surface[i];
    let tr = throughput[i];
    var clean = 0.0;
    if s.prim != NO_HIT {
        let p = rays[i].origin + rays[i].dir * s.t;
        var light = sp.ambient;
        if sp.projector_on != 0u && tr.y > 0.0 {
            light += projector_light(p, s.normal) * tr.y;
        }
        clean = light * albedo(s, p) * tr.x;
    }
    let key = rng_key(sp.seed, sp.frame, sp.sensor, sp.camera * n + i);
    let noise = sqrt(sp.shot_k * clean) * rng_normal(key, 0u) + sp.read_noise * rng_normal(key, 1u);
    image[i] = clamp(clean + noise, 0.0, 1.0);
}

// The left-right check: a left match stands when the right image's own match at the pixel it
// points to points back within lr_max pixels; otherwise it is occluded or ambiguous.
@compute @workgroup_size(64)
fn lr_check(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    if i >= sp.width * sp.height {
        return;
    }
    var m = left_match[i];
    if m.w > 0.5 {
        let x = i32(i % sp.width);
        let xr = i32(round(f32(x) - m.y));
        var ok = false;
        if xr >= 0 && xr < i32(sp.width) {
            let r = right_match[i - u32(x) + u32(xr)];
            ok = r.w > 0.5 && abs(m.y + r.y) <= sp.lr_max;
        }
        if !ok {
            m = vec4<f32>(f32_nan(), f32_nan(), m.z, 0.0);
        }
    }
    result[i] = m;
}
