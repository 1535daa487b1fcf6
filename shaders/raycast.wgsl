// The ray-cast core's dispatch: rays in, hits out (pipeline labels rangesim.raycast.*).
// Includes types.wgsl and traverse.wgsl. Rust side: src/gpu/raycast.rs.

// One batch. Rust twin: GpuCastParams.
struct CastParams {
    count: u32,
    // Rays per image row when each workgroup takes a tile of the image; 0: rays in order.
    width: u32,
    // Tile width in rays; the height is 64 / tile_width.
    tile_width: u32,
    _pad: u32,
}

// Pipeline constant: 1 = any-hit (visibility) query, 0 = closest hit.
override ANY_HIT: bool = false;

@group(0) @binding(0) var<storage, read> bvh_nodes: array<CwNode>;
@group(0) @binding(1) var<storage, read> bvh_triangles: array<Triangle>;
@group(0) @binding(2) var<storage, read> rays: array<Ray>;
@group(0) @binding(3) var<storage, read_write> hits: array<Hit>;
@group(0) @binding(4) var<uniform> params: CastParams;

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
    hits[i] = trace_ray(rays[i], ANY_HIT);
}
