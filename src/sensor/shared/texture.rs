//! Twin of `src/sensor/shared/texture.wgsl`: the camera's albedo ρ·tex at a hit, from the scene's
//! texture buffers ([`TextureData`], the same bytes as `engine::SceneBuffers` binds).

use glam::{IVec3, Vec2, Vec3};

use crate::cpu::rng::pcg_hash;
use crate::engine::wgsl::Include;
use crate::engine::CpuBinding;
use crate::layout::{unpack_color, GpuHit, GpuMaterial, GpuTexture, NO_TEXTURE, TEXTURE_NOISE};

const WRAP_CLAMP: u32 = 1;
const WRAP_MIRROR: u32 = 2;

/// The scene's texture buffers as a twin reads them (`textures`, `texels`, `prim_uv`).
#[derive(Clone, Copy)]
pub struct TextureData<'a> {
    /// `array<Texture>`, indexed by `Material.texture`.
    pub textures: &'a [GpuTexture],
    /// `array<f32>`: every image, row by row.
    pub texels: &'a [f32],
    /// `array<vec2<f32>>`: three texture coordinates per triangle.
    pub prim_uv: &'a [[f32; 2]],
}

impl<'a> TextureData<'a> {
    /// The texture buffers from a twin's bindings of `textures`, `texels` and `prim_uv`.
    pub fn from_bindings(textures: &'a CpuBinding, texels: &'a CpuBinding, prim_uv: &'a CpuBinding) -> Self {
        TextureData { textures: textures.slice(), texels: texels.slice(), prim_uv: prim_uv.slice() }
    }
}

/// `texture_wrap_coord`: a coordinate reduced to one period.
#[inline(always)]
fn wrap_coord(c: f32, mode: u32) -> f32 {
    if mode == WRAP_CLAMP {
        return c.clamp(0.0, 1.0);
    }
    if mode == WRAP_MIRROR {
        return c - 2.0 * (c * 0.5).floor();
    }
    c - c.floor()
}

/// `texture_wrap_texel`: texel index `i` wrapped into 0..n.
#[inline(always)]
fn wrap_texel(i: i32, n: i32, mode: u32) -> i32 {
    if mode == WRAP_CLAMP {
        return i.clamp(0, n - 1);
    }
    if mode == WRAP_MIRROR {
        let mut m = i % (2 * n);
        if m < 0 {
            m += 2 * n;
        }
        return if m >= n { 2 * n - 1 - m } else { m };
    }
    let mut m = i % n;
    if m < 0 {
        m += n;
    }
    m
}

#[inline(always)]
fn texel(d: &TextureData, t: &GpuTexture, x: i32, y: i32) -> f32 {
    let k = t.offset as usize + y as usize * t.width as usize + x as usize;
    d.texels[k.min(d.texels.len() - 1)]
}

/// `texture_sample_image`: bilinear sample at `uv` (origin top left, texel centres at +0.5).
pub fn sample_image(d: &TextureData, t: &GpuTexture, uv: Vec2) -> f32 {
    let x = wrap_coord(uv.x, t.wrap_s) * t.width as f32 - 0.5;
    let y = wrap_coord(uv.y, t.wrap_t) * t.height as f32 - 0.5;
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let (w, h) = (t.width as i32, t.height as i32);
    let xa = wrap_texel(x0 as i32, w, t.wrap_s);
    let xb = wrap_texel(x0 as i32 + 1, w, t.wrap_s);
    let ya = wrap_texel(y0 as i32, h, t.wrap_t);
    let yb = wrap_texel(y0 as i32 + 1, h, t.wrap_t);
    let top = texel(d, t, xa, ya) * (1.0 - fx) + texel(d, t, xb, ya) * fx;
    let bottom = texel(d, t, xa, yb) * (1.0 - fx) + texel(d, t, xb, yb) * fx;
    top * (1.0 - fy) + bottom * fy
}

/// `texture_lattice`: uniform value in [0, 1) of lattice point `c`.
#[inline(always)]
pub fn lattice(c: IVec3) -> f32 {
    let h = pcg_hash(c.x as u32 ^ pcg_hash(c.y as u32 ^ pcg_hash(c.z as u32)));
    (h >> 8) as f32 * (1.0 / 16777216.0)
}

/// `texture_value_noise`: smoothstep-trilinear value noise in [0, 1] at `q` (lattice units).
pub fn value_noise(q: Vec3) -> f32 {
    let c = q.floor().clamp(Vec3::splat(-1073741824.0), Vec3::splat(1073741824.0));
    let f = q - c;
    let s = f * f * (3.0 - 2.0 * f);
    let i = c.as_ivec3();
    let l = |dx, dy, dz| lattice(i + IVec3::new(dx, dy, dz));
    let x00 = l(0, 0, 0) * (1.0 - s.x) + l(1, 0, 0) * s.x;
    let x10 = l(0, 1, 0) * (1.0 - s.x) + l(1, 1, 0) * s.x;
    let x01 = l(0, 0, 1) * (1.0 - s.x) + l(1, 0, 1) * s.x;
    let x11 = l(0, 1, 1) * (1.0 - s.x) + l(1, 1, 1) * s.x;
    let y0 = x00 * (1.0 - s.y) + x10 * s.y;
    let y1 = x01 * (1.0 - s.y) + x11 * s.y;
    y0 * (1.0 - s.z) + y1 * s.z
}

/// `texture_factor`: the material's texture at hit `h` (a hit, not a miss), whose world-space
/// point is `p`; 1 for an untextured material. Mean 1 over a surface.
#[inline]
pub fn texture_factor(d: &TextureData, materials: &[GpuMaterial], h: &GpuHit, p: Vec3) -> f32 {
    let m = &materials[h.material as usize];
    if m.texture == NO_TEXTURE {
        return 1.0;
    }
    let t = &d.textures[m.texture as usize];
    if t.kind == TEXTURE_NOISE {
        let n = value_noise(p / t.scale);
        return 1.0 + t.contrast * (2.0 * n - 1.0);
    }
    let k = 3 * h.prim as usize;
    let uv = Vec2::from(d.prim_uv[k]) * (1.0 - h.u - h.v)
        + Vec2::from(d.prim_uv[k + 1]) * h.u
        + Vec2::from(d.prim_uv[k + 2]) * h.v;
    sample_image(d, t, uv)
}

/// `albedo`: ρ·tex at hit `h` (a hit, not a miss), whose world-space point is `p`.
#[inline]
pub fn albedo(d: &TextureData, materials: &[GpuMaterial], h: &GpuHit, p: Vec3) -> f32 {
    materials[h.material as usize].reflectivity * texture_factor(d, materials, h, p)
}

/// `albedo_rgb`: the visible albedo (the material's colour × tex) at hit `h`, point `p`.
#[inline]
pub fn albedo_rgb(d: &TextureData, materials: &[GpuMaterial], h: &GpuHit, p: Vec3) -> Vec3 {
    Vec3::from(unpack_color(materials[h.material as usize].color)) * texture_factor(d, materials, h, p)
}

/// The WGSL side (`albedo`, the image and noise textures).
pub const WGSL: Include = Include { name: "texture.wgsl", text: include_str!("texture.wgsl") };

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::wgsl::{check_layout, ShaderSource, RNG, TYPES};
    use crate::layout::GpuTexture;

    /// `texture.wgsl` with the bindings its contract asks for.
    const SHADER: ShaderSource = ShaderSource {
        name: "texture.wgsl",
        body: "@group(0) @binding(0) var<storage, read> materials: array<Material>;
               @group(0) @binding(1) var<storage, read> textures: array<Texture>;
               @group(0) @binding(2) var<storage, read> texels: array<f32>;
               @group(0) @binding(3) var<storage, read> prim_uv: array<vec2<f32>>;",
        includes: &[&TYPES, &RNG, &WGSL],
    };

    #[test]
    fn texture_struct_matches() {
        check_layout!(
            &SHADER,
            "Texture",
            GpuTexture,
            [
                ("kind", kind),
                ("width", width),
                ("height", height),
                ("offset", offset),
                ("wrap_s", wrap_s),
                ("wrap_t", wrap_t),
                ("scale", scale),
                ("contrast", contrast),
            ]
        );
    }
}
