// Light-striper passes (pipelines rangesim.light_striper.*): camera rays (cast through glass
// by src/sensor/shared/projector/projector.wgsl), the camera image of the light sheet (Gaussian across the sheet, its
// width the laser's divergence combined with the pixel footprint), and per column the stripe's
// sub-pixel row and its triangulation with the light plane. Includes types.wgsl and
// rng.wgsl. Rust side: src/sensor/light_striper/mod.rs.

// Rust twin: GpuStriperParams.
struct StriperParams {
    axis_x: vec4<f32>,
    axis_y: vec4<f32>,
    axis_z: vec4<f32>,
    origin: vec4<f32>,
    projector: vec4<f32>,
    plane: vec4<f32>,
    body_x: vec4<f32>,
    body_y: vec4<f32>,
    body_z: vec4<f32>,
    intrinsics: vec4<f32>,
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
    _pad0: u32,
    _pad1: u32,
}

// Rust twin: GpuStripePoint.
struct StripePoint {
    point: vec4<f32>,
    row: vec4<f32>,
}

@group(0) @binding(0) var<uniform> lsp: StriperParams;
@group(0) @binding(1) var<storage, read_write> rays: array<Ray>;
// The casts' products (src/sensor/shared/projector/mod.rs): the surface each camera path ends on (through
// glass), and the transmission along the camera path (x) and toward the projector (y).
@group(0) @binding(2) var<storage, read> surface: array<Hit>;
@group(0) @binding(3) var<storage, read> materials: array<Material>;
@group(0) @binding(4) var<storage, read> throughput: array<vec2<f32>>;
@group(0) @binding(5) var<storage, read_write> image: array<f32>;
@group(0) @binding(6) var<storage, read_write> profile: array<StripePoint>;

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

@compute @workgroup_size(64)
fn shade(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    if i >= lsp.width * lsp.height {
        return;
    }
    let h = surface[i];
    let tp = throughput[i];
    var signal = 0.0;
    if h.prim != NO_HIT && tp.y > 0.0 {
        let p = rays[i].origin + rays[i].dir * h.t;
        let q = p - lsp.projector.xyz;
        let dist = length(q);
        // Offset from the light plane, and the sheet's width there: the laser's divergence
        // combined with the surface patch one pixel covers (measured along the plane normal).
        let off = dot(p, lsp.plane.xyz) - lsp.plane.w;
        let cos_cam = max(abs(dot(h.normal, rays[i].dir)), 0.05);
        let footprint = h.t / lsp.intrinsics.y * abs(dot(lsp.plane.xyz, normalize(rays[i].dir - h.normal * dot(rays[i].dir, h.normal)))) / cos_cam;
        let sigma = sqrt((lsp.sheet_sigma * dist) * (lsp.sheet_sigma * dist) + 0.25 * footprint * footprint);
        let cos_p = abs(dot(h.normal, q)) / dist;
        signal = lsp.gain * materials[h.material].reflectivity * cos_p / (dist * dist) * exp(-0.5 * (off / sigma) * (off / sigma)) * (tp.x * tp.y);
    }
    let key = rng_key(lsp.seed, lsp.frame, lsp.sensor, i);
    image[i] = max(signal + lsp.ambient + lsp.read_noise * rng_normal(key, 0u), 0.0);
}

// Per column: the brightest row above the threshold, refined by the intensity centroid of the
// rows around it, then the camera ray through it intersected with the light plane.
@compute @workgroup_size(64)
fn extract(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let c = linear_index(gid, groups);
    if c >= lsp.width {
        return;
    }
    var best = 0.0;
    var best_row = 0u;
    for (var r = 0u; r < lsp.height; r++) {
        let v = image[r * lsp.width + c];
        if v > best {
            best = v;
            best_row = r;
        }
    }
    var out = StripePoint(vec4<f32>(f32_nan()), vec4<f32>(f32_nan(), best, 0.0, 0.0));
    if best < lsp.threshold {
        profile[c] = out;
        return;
    }
    var sw = 0.0;
    var swr = 0.0;
    let lo = max(i32(best_row) - 2, 0);
    let hi = min(i32(best_row) + 2, i32(lsp.height) - 1);
    for (var r = lo; r <= hi; r++) {
        let v = max(image[u32(r) * lsp.width + c] - lsp.ambient, 0.0);
        sw += v;
        swr += v * (f32(r) + 0.5);
    }
    let row = swr / max(sw, 1e-20);
    let d = camera_dir(f32(c) + 0.5, row);
    let denom = dot(d, lsp.plane.xyz);
    if abs(denom) < 1e-9 {
        profile[c] = out;
        return;
    }
    let t = (lsp.plane.w - dot(lsp.origin.xyz, lsp.plane.xyz)) / denom;
    let p = lsp.origin.xyz + d * t - lsp.origin.xyz;
    out.point = vec4<f32>(dot(p, lsp.body_x.xyz), dot(p, lsp.body_y.xyz), dot(p, lsp.body_z.xyz), t);
    out.row.x = row;
    profile[c] = out;
}
