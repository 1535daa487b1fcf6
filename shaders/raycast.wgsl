// The ray-cast core's dispatch: rays in, hits out (pipeline labels rangesim.raycast.*).
// Includes types.wgsl and traverse.wgsl. Rust side: src/gpu/raycast.rs.

// One batch. Rust twin: GpuCastParams.
struct CastParams {
    count: u32,
    // Rays per image row when each workgroup takes a tile of the image; 0: rays in order.
    width: u32,
    // Tile width in rays; the height is 64 / tile_width.
    tile_width: u32,
    // Moving instances of a two-level scene (0: one tree).
    instances: u32,
    // 1 when the static world has a tree (root node 0).
    world: u32,
    // 1 when each ray has a time in `ray_times` (s after the cast's base time).
    timed: u32,
    // The base time as a fraction of the frame the instances sweep, and the fraction per s.
    s0: f32,
    scale: f32,
    // The top-level tree's root node in `bvh_nodes` (after every mesh's tree), when there are
    // instances.
    tlas_root: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

// Pipeline constant: 1 = any-hit (visibility) query, 0 = closest hit.
override ANY_HIT: bool = false;
// Pipeline constant: 1 for a two-level scene; 0 compiles the instance walk away, so a scene of
// one tree casts as fast as before instances existed.
override INSTANCED: bool = false;

@group(0) @binding(0) var<storage, read> bvh_nodes: array<CwNode>;
@group(0) @binding(1) var<storage, read> bvh_triangles: array<Triangle>;
@group(0) @binding(2) var<storage, read> rays: array<Ray>;
@group(0) @binding(3) var<storage, read_write> hits: array<Hit>;
@group(0) @binding(4) var<uniform> params: CastParams;
@group(0) @binding(5) var<storage, read> instances: array<Instance>;
@group(0) @binding(6) var<storage, read> ray_times: array<f32>;

// The ray invocation `i` casts: in order, or with an image layout the workgroup's tile, so that
// neighbouring invocations (one SIMD group) trace neighbouring rays. NO_HIT past the image.
fn ray_index(i: u32) -> u32 {
    if params.width == 0u {
        return i;
    }
    let tw = params.tile_width;
    let tiles_per_row = (params.width + tw - 1u) / tw;
    let tile = i / 64u;
    let lane = i % 64u;
    // A width that does not divide 64 leaves the last lanes of each workgroup idle.
    if lane >= tw * (64u / tw) {
        return NO_HIT;
    }
    let x = (tile % tiles_per_row) * tw + lane % tw;
    let y = (tile / tiles_per_row) * (64u / tw) + lane / tw;
    if x >= params.width {
        return NO_HIT;
    }
    return y * params.width + x;
}

@compute @workgroup_size(64)
fn cast_rays(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = ray_index(linear_index(gid, groups));
    if i >= params.count {
        return;
    }
    var s = params.s0;
    if params.timed != 0u {
        s += ray_times[i] * params.scale;
    }
    let tlas_root = select(NO_HIT, params.tlas_root, INSTANCED && params.instances > 0u);
    hits[i] = trace_ray(rays[i], ANY_HIT, params.world != 0u, tlas_root, clamp(s, 0.0, 1.0));
}
