// Shared structs of the ray-cast core. Rust twins: src/gpu/layout.rs (checked by tests/layout.rs).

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

// Two children's boxes per node; count == 0: inner node `index`, else leaf triangles
// [index, index + count). Rust twin: GpuBvhNode.
struct BvhNode {
    left_min: vec3<f32>,
    left_index: u32,
    left_max: vec3<f32>,
    left_count: u32,
    right_min: vec3<f32>,
    right_index: u32,
    right_max: vec3<f32>,
    right_count: u32,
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

// A sensor material. Rust twin: GpuMaterial.
struct Material {
    reflectivity: f32,
    specularity: f32,
    specular_exponent: f32,
    transmission: f32,
    acoustic_reflectivity: f32,
    acoustic_roughness: f32,
    _pad: vec2<f32>,
}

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

// Index of an invocation of a 2-D dispatch of 64-wide groups (x first): see Gpu::groups.
fn linear_index(gid: vec3<u32>, groups: vec3<u32>) -> u32 {
    return gid.x + gid.y * groups.x * 64u;
}

fn miss_hit() -> Hit {
    return Hit(f32_inf(), NO_HIT, 0.0, 0.0, vec3<f32>(0.0), NO_HIT);
}
