//! Rust mirrors of the WGSL structs (twins in `shaders/types.wgsl` and the sensor
//! shaders). Sizes and member offsets are checked against naga's reflection in
//! `gpu::raycast`'s tests.

use bytemuck::{Pod, Zeroable};

/// Miss marker for [`GpuHit::prim`] and [`GpuHit::material`].
pub const NO_HIT: u32 = u32::MAX;

/// A ray. WGSL twin: `Ray` in `shaders/types.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuRay {
    /// Origin, metres (world frame).
    pub origin: [f32; 3],
    /// Hits nearer than this are ignored, metres.
    pub tmin: f32,
    /// Unit direction.
    pub dir: [f32; 3],
    /// Hits at or beyond this are ignored, metres (may be +inf).
    pub tmax: f32,
}

impl GpuRay {
    /// A ray from `origin` along unit `dir`, hits accepted in (tmin, tmax).
    pub fn new(origin: [f32; 3], dir: [f32; 3], tmin: f32, tmax: f32) -> Self {
        GpuRay { origin, tmin, dir, tmax }
    }
}

/// A hit. WGSL twin: `Hit` in `shaders/types.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuHit {
    /// Distance along the ray, metres; +inf on a miss.
    pub t: f32,
    /// Triangle index in scene order; [`NO_HIT`] on a miss.
    pub prim: u32,
    /// Barycentric coordinate of v1.
    pub u: f32,
    /// Barycentric coordinate of v2.
    pub v: f32,
    /// Unit geometric normal, turned to face the ray origin (zero on a miss).
    pub normal: [f32; 3],
    /// Material index; [`NO_HIT`] on a miss.
    pub material: u32,
}

impl GpuHit {
    /// The miss record.
    pub const MISS: GpuHit =
        GpuHit { t: f32::INFINITY, prim: NO_HIT, u: 0.0, v: 0.0, normal: [0.0; 3], material: NO_HIT };

    /// True when the ray hit something.
    pub fn is_hit(&self) -> bool {
        self.prim != NO_HIT
    }
}

/// A compressed wide BVH node, obvhs's 80-byte layout. WGSL twin: `CwNode` in
/// `shaders/types.wgsl`, which reads the child bytes packed four to a `u32`.
pub type GpuCwNode = obvhs::cwbvh::node::CwBvhNode;

/// A triangle in BVH leaf order, full f32. WGSL twin: `Triangle` in
/// `shaders/types.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuTriangle {
    /// Vertex 0, metres.
    pub v0: [f32; 3],
    /// Material index.
    pub material: u32,
    /// Vertex 1, metres.
    pub v1: [f32; 3],
    /// Object index (scene `[[mesh]]` entry).
    pub object: u32,
    /// Vertex 2, metres.
    pub v2: [f32; 3],
    /// Triangle index in scene order (reported as `Hit.prim`).
    pub prim: u32,
}

/// A sensor material. WGSL twin: `Material` in `shaders/types.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuMaterial {
    /// Diffuse IR reflectivity, 0..1.
    pub reflectivity: f32,
    /// Specular fraction, 0..1.
    pub specularity: f32,
    /// Specular (Phong) exponent.
    pub specular_exponent: f32,
    /// Transmission, 0..1.
    pub transmission: f32,
    /// Acoustic reflectivity, 0..1.
    pub acoustic_reflectivity: f32,
    /// Acoustic roughness, 0..1.
    pub acoustic_roughness: f32,
    /// Index into the scene's `textures`, or [`NO_TEXTURE`] (uniform ρ).
    pub texture: u32,
    /// Visible albedo, linear, 8 bits a channel: red in bits 0–7, green 8–15, blue 16–23
    /// ([`pack_color`]).
    pub color: u32,
}

/// A linear colour (each channel clamped to 0..1) in 8 bits a channel, as `GpuMaterial::color`
/// holds it: channel c is `round(255 v)` in bits 8c..8c+7.
pub fn pack_color(c: [f32; 3]) -> u32 {
    c.iter().enumerate().map(|(i, v)| ((v.clamp(0.0, 1.0) * 255.0).round() as u32) << (8 * i)).sum()
}

/// `GpuMaterial::color` unpacked: each channel its byte ÷ 255 (WGSL: `material_color`).
pub fn unpack_color(c: u32) -> [f32; 3] {
    [0, 1, 2].map(|i| ((c >> (8 * i)) & 255) as f32 / 255.0)
}

/// `GpuMaterial::texture` of an untextured material.
pub const NO_TEXTURE: u32 = u32::MAX;
/// `GpuTexture::kind` of a luminance image sampled at the hit's UV.
pub const TEXTURE_IMAGE: u32 = 1;
/// `GpuTexture::kind` of value noise of the world-space hit point.
pub const TEXTURE_NOISE: u32 = 2;

/// A material's texture. WGSL twin: `Texture` in `src/sensor/shared/texture.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuTexture {
    /// [`TEXTURE_IMAGE`] or [`TEXTURE_NOISE`].
    pub kind: u32,
    /// Image width, texels (0 for noise).
    pub width: u32,
    /// Image height, texels (0 for noise).
    pub height: u32,
    /// Index of the image's first texel in `texels` (row 0 at the top).
    pub offset: u32,
    /// Wrap along u: 0 repeat, 1 clamp to edge, 2 mirrored repeat ([`crate::scene::Wrap`]).
    pub wrap_s: u32,
    /// Wrap along v, as `wrap_s`.
    pub wrap_t: u32,
    /// Noise lattice cell size, m.
    pub scale: f32,
    /// Noise contrast, 0..1.
    pub contrast: f32,
}

impl From<&crate::scene::Material> for GpuMaterial {
    fn from(m: &crate::scene::Material) -> Self {
        GpuMaterial {
            reflectivity: m.reflectivity,
            specularity: m.specularity,
            specular_exponent: m.specular_exponent,
            transmission: m.transmission,
            acoustic_reflectivity: m.acoustic_reflectivity,
            acoustic_roughness: m.acoustic_roughness,
            texture: NO_TEXTURE,
            color: pack_color(m.color),
        }
    }
}

/// Parameters of one cast dispatch. WGSL twin: `CastParams` in `shaders/raycast.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuCastParams {
    /// Rays in this batch.
    pub count: u32,
    /// Rays per image row when the invocations walk the rays in tiles; 0: in order.
    pub width: u32,
    /// Tile width in rays (its height is 64 / width), when `width` > 0.
    pub tile_width: u32,
    /// Moving instances of a two-level scene (0: one tree).
    pub instances: u32,
    /// 1 when the static world has a tree (root node 0), 0 when everything moves.
    pub world: u32,
    /// 1 when each ray has a time in the ray-time binding, 0 when all are at `s0`.
    pub timed: u32,
    /// The cast's base time as a fraction of the frame the instances sweep.
    pub s0: f32,
    /// Fraction of the frame per second of a ray's time.
    pub scale: f32,
    /// The top-level tree's root node (after every mesh's tree), when `instances` > 0.
    pub tlas_root: u32,
    /// Padding.
    pub _pad: [u32; 3],
}

/// One instance of a two-level scene, in top-level leaf order. WGSL twin: `Instance` in
/// `shaders/types.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuInstance {
    /// Rows of the world-to-instance transform at the frame's start: rotation in xyz,
    /// translation in w.
    pub to_local: [[f32; 4]; 3],
    /// Root node of the instance's mesh tree in the node buffer.
    pub root: u32,
    /// Scene index of the instance's first triangle (added to a hit's `prim`).
    pub prim_base: u32,
    /// 1 when the instance moves within the frame: a ray sees it at the ray's time.
    pub moves: u32,
    /// Padding.
    pub _pad: u32,
    /// Rotation (x, y, z, w) at the frame's start and end (in the start's hemisphere).
    pub q0: [f32; 4],
    /// See `q0`.
    pub q1: [f32; 4],
    /// Translation at the frame's start (xyz; w unused) and end.
    pub p0: [f32; 4],
    /// See `p0`.
    pub p1: [f32; 4],
    /// Scale along the instance's axes at the frame's start (xyz; w unused) and end.
    pub k0: [f32; 4],
    /// See `k0`.
    pub k1: [f32; 4],
}
