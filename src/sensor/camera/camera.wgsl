// Pinhole camera passes (pipeline labels rangesim.camera.rays, rangesim.camera.image):
// ray generation with Brown–Conrady distortion (each row from its own pose under a rolling
// shutter), and hits → depth, range, intensity, normal,
// labels; intensity = albedo·|cos θ|/r² with albedo ρ·tex (shared/texture.wgsl). Includes
// types.wgsl, rng.wgsl and shared/texture.wgsl. Rust side: src/sensor/camera/mod.rs.

// Rust twin: GpuCameraParams.
struct CameraParams {
    axis_x: vec4<f32>,
    axis_y: vec4<f32>,
    axis_z: vec4<f32>,
    origin: vec4<f32>,
    intrinsics: vec4<f32>,
    distortion: vec4<f32>,
    width: u32,
    height: u32,
    min_range: f32,
    max_range: f32,
    band: vec4<u32>,
}

// One row's camera pose under a rolling shutter. Rust twin: GpuCameraRow.
struct CameraRow {
    axis_x: vec4<f32>,
    axis_y: vec4<f32>,
    axis_z: vec4<f32>,
    origin: vec4<f32>,
}

// Rust twin: GpuCameraPixel.
struct CameraPixel {
    depth: f32,
    range: f32,
    intensity: f32,
    material: u32,
    normal: vec3<f32>,
    object: u32,
}

@group(0) @binding(0) var<uniform> cam: CameraParams;
@group(0) @binding(1) var<storage, read_write> rays: array<Ray>;
@group(0) @binding(2) var<storage, read> hits: array<Hit>;
@group(0) @binding(3) var<storage, read> materials: array<Material>;
@group(0) @binding(4) var<storage, read> prim_object: array<u32>;
@group(0) @binding(5) var<storage, read_write> pixels: array<CameraPixel>;
@group(0) @binding(6) var<storage, read> textures: array<Texture>;
@group(0) @binding(7) var<storage, read> texels: array<f32>;
@group(0) @binding(8) var<storage, read> prim_uv: array<vec2<f32>>;
@group(0) @binding(9) var<storage, read> rows: array<CameraRow>;

// The camera's pose when image row `py` is exposed: its own under a rolling shutter, else the
// frame's.
fn row_pose(py: u32) -> CameraRow {
    if cam.band.z != 0u {
        return rows[py];
    }
    return CameraRow(cam.axis_x, cam.axis_y, cam.axis_z, cam.origin);
}

// Inverts Brown–Conrady (k1, k2, p1, p2; OpenCV convention): distorted normalised
// coordinates → undistorted, by Newton's method with the analytic Jacobian (converges
// wherever the lens model is monotonic, including strong wide-angle barrel distortion), at most
// 12 steps, stopping once a step is below a few ULP.
fn undistort(xd: vec2<f32>, k: vec4<f32>) -> vec2<f32> {
    var p = xd;
    for (var it = 0; it < 12; it++) {
        let x = p.x;
        let y = p.y;
        let r2 = x * x + y * y;
        let rad = 1.0 + k.x * r2 + k.y * r2 * r2;
        let drad = 2.0 * (k.x + 2.0 * k.y * r2);
        let f = vec2<f32>(
            x * rad + 2.0 * k.z * x * y + k.w * (r2 + 2.0 * x * x),
            y * rad + k.z * (r2 + 2.0 * y * y) + 2.0 * k.w * x * y,
        ) - xd;
        let a = rad + x * x * drad + 2.0 * k.z * y + 6.0 * k.w * x;
        let b = x * y * drad + 2.0 * k.z * x + 2.0 * k.w * y;
        let c = x * y * drad + 2.0 * k.z * x + 2.0 * k.w * y;
        let d = rad + y * y * drad + 6.0 * k.z * y + 2.0 * k.w * x;
        let det = a * d - b * c;
        if abs(det) < 1e-12 {
            break;
        }
        let step = vec2<f32>(d * f.x - b * f.y, -c * f.x + a * f.y) / det;
        p -= step;
        // Converged: Newton's step is below a few ULP of the coordinates.
        if max(abs(step.x), abs(step.y)) <= 1e-7 * (1.0 + max(abs(p.x), abs(p.y))) {
            break;
        }
    }
    return p;
}

@compute @workgroup_size(64)
fn make_rays(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    if i >= cam.band.y * cam.width {
        return;
    }
    let px = i % cam.width;
    let py = cam.band.x + i / cam.width;
    let f = cam.intrinsics;
    let xd = vec2<f32>((f32(px) + 0.5 - f.z) / f.x, (f32(py) + 0.5 - f.w) / f.y);
    let xu = undistort(xd, cam.distortion);
    let d_opt = normalize(vec3<f32>(xu, 1.0));
    let at = row_pose(py);
    let d = normalize(at.axis_x.xyz * d_opt.x + at.axis_y.xyz * d_opt.y + at.axis_z.xyz * d_opt.z);
    rays[i] = Ray(at.origin.xyz, 0.0, d, f32_inf());
}

// REP 118 classification of a measured value v: −inf nearer than min, +inf beyond max.
fn classify(v: f32) -> f32 {
    if v < cam.min_range {
        return f32_neg_inf();
    }
    if v > cam.max_range {
        return f32_inf();
    }
    return v;
}

@compute @workgroup_size(64)
fn make_image(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    if i >= cam.band.y * cam.width {
        return;
    }
    let h = hits[i];
    if h.prim == NO_HIT {
        pixels[i] = CameraPixel(f32_nan(), f32_nan(), 0.0, 0u, vec3<f32>(0.0), 0u);
        return;
    }
    let ray = rays[i];
    let d = ray.dir;
    let at = row_pose(cam.band.x + i / cam.width);
    let range = h.t;
    let depth = h.t * dot(d, at.axis_z.xyz);
    let in_range = range >= cam.min_range && range <= cam.max_range;
    let cos_inc = abs(dot(h.normal, d));
    let rho = albedo(h, ray.origin + h.t * d);
    let intensity = select(0.0, rho * cos_inc / (range * range), in_range);
    let n = vec3<f32>(dot(h.normal, at.axis_x.xyz), dot(h.normal, at.axis_y.xyz), dot(h.normal, at.axis_z.xyz));
    pixels[i] = CameraPixel(classify(depth), classify(range), intensity, h.material + 1u, n, prim_object[h.prim] + 1u);
}
