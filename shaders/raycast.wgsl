// The ray-cast core's dispatch: rays in, hits out (pipeline labels rangesim.raycast.*).
// Includes shared/types.wgsl and shared/traverse.wgsl. Rust side: src/gpu/raycast.rs.

// One batch. Rust twin: GpuCastParams.
struct CastParams {
    count: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

// Pipeline constant: 1 = any-hit (visibility) query, 0 = closest hit.
override ANY_HIT: bool = false;

@group(0) @binding(0) var<storage, read> bvh_nodes: array<CwNode>;
@group(0) @binding(1) var<storage, read> bvh_triangles: array<Triangle>;
@group(0) @binding(2) var<storage, read> rays: array<Ray>;
@group(0) @binding(3) var<storage, read_write> hits: array<Hit>;
@group(0) @binding(4) var<uniform> params: CastParams;

@compute @workgroup_size(64)
fn cast_rays(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = linear_index(gid, groups);
    if i >= params.count {
        return;
    }
    hits[i] = trace_ray(rays[i], ANY_HIT);
}
