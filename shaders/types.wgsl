// Shared structs of the ray-cast core. Rust twins: src/layout.rs (checked by the layout tests).

// A ray: hits accepted for tmin < t < tmax. Rust twin: GpuRay.
struct Ray {
    origin: vec3<f32>,
    tmin: f32,
    dir: vec3<f32>,
    tmax: f32,
}

// A hit; prim == NO_HIT on a miss. Rust twin: GpuHit.
struct Hit {
    t: f32,
    prim: u32,
    u: f32,
    v: f32,
    normal: vec3<f32>,
    material: u32,
}

// A compressed wide BVH node (obvhs CwBvhNode, 80 bytes; Ylitie, Karras, Laine 2017): up to
// eight children whose boxes are quantised to 8 bits on a grid at `p` with per-axis power-of-two
// cell sizes. Child bytes are packed four to a u32 (child 0 in the low byte). Rust twin:
// GpuCwNode (obvhs's struct).
struct CwNode {
    // Grid origin (the node box's minimum), metres.
    p: vec3<f32>,
    // Bytes 0..2: the cell size exponents 2^(e - 127) per axis; byte 3: bit per child slot
    // that is an inner node.
    e_imask: u32,
    // Index of the first inner child; the others follow in slot order.
    child_base: u32,
    // Index of the first triangle of this node's leaves.
    prim_base: u32,
    // Per slot: 0 empty; inner: 0b001 << 5 | (24 + slot); leaf: unary triangle count << 5 |
    // offset from prim_base.
    child_meta: vec2<u32>,
    // Per axis: child minima (children 0-3, 4-7), then maxima, in grid cells.
    x: vec4<u32>,
    y: vec4<u32>,
    z: vec4<u32>,
}

// A triangle in leaf order. Rust twin: GpuTriangle.
struct Triangle {
    v0: vec3<f32>,
    material: u32,
    v1: vec3<f32>,
    object: u32,
    v2: vec3<f32>,
    prim: u32,
}

// One instance of a two-level scene (src/accel/instances.rs), in top-level leaf order. Rust
// twin: GpuInstance.
struct Instance {
    // Rows of the world-to-instance transform at the frame's start: its 3 × 3 part in xyz,
    // translation in w.
    to_local: array<vec4<f32>, 3>,
    // Root node of the instance's mesh tree in `bvh_nodes`.
    root: u32,
    // Scene index of the instance's first triangle (added to a hit's prim).
    prim_base: u32,
    // 1 when it moves within the frame: a ray sees it where it is at the ray's time.
    moves: u32,
    _pad: u32,
    // Rotation (x, y, z, w) at the frame's start and end, translation and scale (along its
    // axes) at the start and end.
    q0: vec4<f32>,
    q1: vec4<f32>,
    p0: vec4<f32>,
    p1: vec4<f32>,
    k0: vec4<f32>,
    k1: vec4<f32>,
}

// A sensor material. Rust twin: GpuMaterial.
struct Material {
    reflectivity: f32,
    specularity: f32,
    specular_exponent: f32,
    transmission: f32,
    acoustic_reflectivity: f32,
    acoustic_roughness: f32,
    // Index into `textures` (shared/texture.wgsl), or NO_TEXTURE.
    texture: u32,
    // Visible albedo, linear, 8 bits a channel (red in the low byte): material_color.
    color: u32,
}

// A material's visible albedo (Rust: layout::unpack_color): each channel its byte / 255.
fn material_color(m: Material) -> vec3<f32> {
    return vec3<f32>(f32(m.color & 255u), f32((m.color >> 8u) & 255u), f32((m.color >> 16u) & 255u)) / 255.0;
}

const NO_TEXTURE: u32 = 0xffffffffu;

const NO_HIT: u32 = 0xffffffffu;

fn f32_inf() -> f32 {
    return bitcast<f32>(0x7f800000u);
}

fn f32_neg_inf() -> f32 {
    return bitcast<f32>(0xff800000u);
}

fn f32_nan() -> f32 {
    return bitcast<f32>(0x7fc00000u);
}

// x, or 0 when |x| is below the smallest normal float. WGSL lets a device flush subnormals to
// zero, so a pass whose products can get that small flushes them on both paths and they agree.
// Rust twin: sensor::shared::twin::flush_subnormal.
fn flush_subnormal(x: f32) -> f32 {
    return select(x, 0.0, abs(x) < 1.17549435e-38);
}

// The ray of pixel i of a distortion-free pinhole camera `width` px wide at `origin`:
// intrinsics f = (fx, fy, cx, cy), pixel centres at +0.5, optical axes ax (right), ay (down),
// az (forward) in the world. Rust twin: sensor::shared::twin::pinhole_ray.
fn pinhole_ray(i: u32, width: u32, f: vec4<f32>, origin: vec3<f32>, ax: vec3<f32>, ay: vec3<f32>, az: vec3<f32>) -> Ray {
    let x = (f32(i % width) + 0.5 - f.z) / f.x;
    let y = (f32(i / width) + 0.5 - f.w) / f.y;
    return Ray(origin, 0.0, normalize(ax * x + ay * y + az), f32_inf());
}

// Index of an invocation of a 2-D dispatch of 64-wide groups (x first): see Gpu::groups.
fn linear_index(gid: vec3<u32>, groups: vec3<u32>) -> u32 {
    return gid.x + gid.y * groups.x * 64u;
}

fn miss_hit() -> Hit {
    return Hit(f32_inf(), NO_HIT, 0.0, 0.0, vec3<f32>(0.0), NO_HIT);
}
