// The casts of a camera whose surfaces are lit by a projector (pipelines rangesim.projector.*),
// for the structured-light camera and the light striper: the camera path continues through
// transmissive surfaces (glass) for up to `layers` surfaces, then the path from the surface it
// ends on toward the projector does the same. Per pixel the first opaque surface and the
// transmission along both paths. Includes types.wgsl and shared/projector.wgsl.
// Rust side: src/sensor/shared/projector/mod.rs; twin: src/sensor/shared/projector/twin.rs.

// Rust twin: GpuProjectorParams.
struct ProjectorParams {
    // Projector centre (world, m); w unused.
    projector: vec4<f32>,
    // Camera rays (pixels).
    pixels: u32,
    // The layer just cast (0 for the first surface).
    layer: u32,
    // Surfaces a path meets at most (1: it stops at the first).
    layers: u32,
    _pad: u32,
}

@group(0) @binding(0) var<uniform> pp: ProjectorParams;
@group(0) @binding(1) var<storage, read_write> rays: array<Ray>;
@group(0) @binding(2) var<storage, read> hits: array<Hit>;
@group(0) @binding(3) var<storage, read> materials: array<Material>;
// The surface each camera path ends on (t from the ray's origin), or a miss.
@group(0) @binding(4) var<storage, read_write> surface: array<Hit>;
// x: the product of the transmissions along the camera path; y: along the path from the
// surface to the projector (0 when something opaque is in the way or there is no surface).
@group(0) @binding(5) var<storage, read_write> throughput: array<vec2<f32>>;
@group(0) @binding(6) var<storage, read_write> shadows: array<Ray>;
@group(0) @binding(7) var<storage, read> shadow_hits: array<Hit>;

// Step past a transmissive surface before continuing, m.
const PASS_THROUGH: f32 = 1e-4;

// After the camera cast of layer `pp.layer`: a transmissive hit with layers to go multiplies
// the camera path's throughput by its transmission and moves the ray's tmin past it (the
// origin stays, so origin + dir·t is still the hit point); any other hit, or a miss, is the
// path's surface and spends the ray (tmax = 0), so later casts leave it at once.
@compute @workgroup_size(64)
fn camera_layer(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    if i >= pp.pixels {
        return;
    }
    var r = rays[i];
    if r.tmax <= r.tmin {
        if pp.layer == 0u {
            surface[i] = miss_hit();
            throughput[i] = vec2<f32>(1.0, 0.0);
        }
        return;
    }
    let h = hits[i];
    var t = 1.0;
    if pp.layer > 0u {
        t = throughput[i].x;
    }
    if h.prim != NO_HIT {
        let m = materials[h.material];
        if m.transmission > 0.0 && pp.layer + 1u < pp.layers {
            throughput[i] = vec2<f32>(t * m.transmission, 0.0);
            r.tmin = h.t + PASS_THROUGH;
            rays[i] = r;
            return;
        }
        surface[i] = h;
        throughput[i] = vec2<f32>(t, 1.0);
    } else {
        surface[i] = h;
        throughput[i] = vec2<f32>(t, 0.0);
    }
    r.tmax = 0.0;
    rays[i] = r;
}

// The ray from each pixel's surface toward the projector (a spent ray where there is none).
@compute @workgroup_size(64)
fn shadow_rays(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    if i >= pp.pixels {
        return;
    }
    shadows[i] = shadow_ray_to(rays[i], surface[i], pp.projector.xyz);
}

// After the projector-path cast of layer `pp.layer`: a miss leaves the surface lit; a
// transmissive hit with layers to go multiplies the projector path's throughput by its
// transmission and continues past it; any other hit shadows the surface (throughput 0).
@compute @workgroup_size(64)
fn shadow_layer(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    if i >= pp.pixels {
        return;
    }
    var s = shadows[i];
    if s.tmax <= s.tmin {
        return;
    }
    let h = shadow_hits[i];
    if h.prim != NO_HIT {
        var tp = throughput[i];
        // The last layer may be cast as an any-hit query: only whether it hit counts.
        if pp.layer + 1u < pp.layers {
            let m = materials[h.material];
            if m.transmission > 0.0 {
                tp.y = tp.y * m.transmission;
                throughput[i] = tp;
                s.tmin = h.t + PASS_THROUGH;
                shadows[i] = s;
                return;
            }
        }
        tp.y = 0.0;
        throughput[i] = tp;
    }
    s.tmax = 0.0;
    shadows[i] = s;
}
