// Surface albedo for the camera: ρ times the material's texture at a hit (a luminance image
// sampled bilinearly at the hit's UV, or 3-D value noise of the world-space hit point). Needs
// types.wgsl and rng.wgsl (pcg_hash). Rust twin: src/sensor/shared/texture.rs.
//
// Contract: a shader that includes this file declares, at module scope and with these names
// (any group and binding numbers), the scene's texture buffers (engine::SceneBuffers):
//   var<storage, read> materials: array<Material>;   // Material.texture indexes `textures`
//   var<storage, read> textures: array<Texture>;     // one per textured material
//   var<storage, read> texels: array<f32>;           // every image, row by row, mean 1
//   var<storage, read> prim_uv: array<vec2<f32>>;    // 3 per triangle (Hit.prim), corner order
// `prim_uv` is only read for a material with an image texture.

// A material's texture. Rust twin: GpuTexture.
struct Texture {
    kind: u32,
    width: u32,
    height: u32,
    offset: u32,
    wrap_s: u32,
    wrap_t: u32,
    scale: f32,
    contrast: f32,
}

const TEXTURE_IMAGE: u32 = 1u;
const TEXTURE_NOISE: u32 = 2u;
const WRAP_REPEAT: u32 = 0u;
const WRAP_CLAMP: u32 = 1u;
const WRAP_MIRROR: u32 = 2u;

// A texture coordinate reduced to one period: [0, 1) repeat, [0, 2) mirrored, [0, 1] clamp.
fn texture_wrap_coord(c: f32, mode: u32) -> f32 {
    if mode == WRAP_CLAMP {
        return clamp(c, 0.0, 1.0);
    }
    if mode == WRAP_MIRROR {
        return c - 2.0 * floor(c * 0.5);
    }
    return c - floor(c);
}

// Texel index i (possibly −1 or n and beyond, within two periods) wrapped into 0..n.
fn texture_wrap_texel(i: i32, n: i32, mode: u32) -> i32 {
    if mode == WRAP_CLAMP {
        return clamp(i, 0, n - 1);
    }
    if mode == WRAP_MIRROR {
        var m = i % (2 * n);
        if m < 0 {
            m += 2 * n;
        }
        return select(m, 2 * n - 1 - m, m >= n);
    }
    var m = i % n;
    if m < 0 {
        m += n;
    }
    return m;
}

fn texture_texel(t: Texture, x: i32, y: i32) -> f32 {
    let k = t.offset + u32(y) * t.width + u32(x);
    return texels[min(k, arrayLength(&texels) - 1u)];
}

// Bilinear sample at uv (origin at the image's top left; texel centres at +0.5).
fn texture_sample_image(t: Texture, uv: vec2<f32>) -> f32 {
    let x = texture_wrap_coord(uv.x, t.wrap_s) * f32(t.width) - 0.5;
    let y = texture_wrap_coord(uv.y, t.wrap_t) * f32(t.height) - 0.5;
    let x0 = floor(x);
    let y0 = floor(y);
    let fx = x - x0;
    let fy = y - y0;
    let w = i32(t.width);
    let h = i32(t.height);
    let xa = texture_wrap_texel(i32(x0), w, t.wrap_s);
    let xb = texture_wrap_texel(i32(x0) + 1, w, t.wrap_s);
    let ya = texture_wrap_texel(i32(y0), h, t.wrap_t);
    let yb = texture_wrap_texel(i32(y0) + 1, h, t.wrap_t);
    let top = texture_texel(t, xa, ya) * (1.0 - fx) + texture_texel(t, xb, ya) * fx;
    let bottom = texture_texel(t, xa, yb) * (1.0 - fx) + texture_texel(t, xb, yb) * fx;
    return top * (1.0 - fy) + bottom * fy;
}

// Uniform value in [0, 1) of lattice point c.
fn texture_lattice(c: vec3<i32>) -> f32 {
    let h = pcg_hash(bitcast<u32>(c.x) ^ pcg_hash(bitcast<u32>(c.y) ^ pcg_hash(bitcast<u32>(c.z))));
    return f32(h >> 8u) * (1.0 / 16777216.0);
}

// Value noise in [0, 1] at q (lattice units): smoothstep-weighted trilinear interpolation of
// the eight corners' lattice values.
fn texture_value_noise(q: vec3<f32>) -> f32 {
    let c = clamp(floor(q), vec3<f32>(-1073741824.0), vec3<f32>(1073741824.0));
    let f = q - c;
    let s = f * f * (3.0 - 2.0 * f);
    let i = vec3<i32>(c);
    let x00 = texture_lattice(i) * (1.0 - s.x) + texture_lattice(i + vec3<i32>(1, 0, 0)) * s.x;
    let x10 = texture_lattice(i + vec3<i32>(0, 1, 0)) * (1.0 - s.x) + texture_lattice(i + vec3<i32>(1, 1, 0)) * s.x;
    let x01 = texture_lattice(i + vec3<i32>(0, 0, 1)) * (1.0 - s.x) + texture_lattice(i + vec3<i32>(1, 0, 1)) * s.x;
    let x11 = texture_lattice(i + vec3<i32>(0, 1, 1)) * (1.0 - s.x) + texture_lattice(i + vec3<i32>(1, 1, 1)) * s.x;
    let y0 = x00 * (1.0 - s.y) + x10 * s.y;
    let y1 = x01 * (1.0 - s.y) + x11 * s.y;
    return y0 * (1.0 - s.z) + y1 * s.z;
}

// The material's texture at hit h, whose world-space point is p; 1 untextured. Mean 1.
fn texture_factor(h: Hit, p: vec3<f32>) -> f32 {
    let m = materials[h.material];
    if m.texture == NO_TEXTURE {
        return 1.0;
    }
    let t = textures[m.texture];
    if t.kind == TEXTURE_NOISE {
        let n = texture_value_noise(p / t.scale);
        return 1.0 + t.contrast * (2.0 * n - 1.0);
    }
    let k = 3u * h.prim;
    let uv = prim_uv[k] * (1.0 - h.u - h.v) + prim_uv[k + 1u] * h.u + prim_uv[k + 2u] * h.v;
    return texture_sample_image(t, uv);
}

// ρ·tex at hit h, whose world-space point is p.
fn albedo(h: Hit, p: vec3<f32>) -> f32 {
    return materials[h.material].reflectivity * texture_factor(h, p);
}

// The visible albedo (the material's colour × tex) at hit h, point p.
fn albedo_rgb(h: Hit, p: vec3<f32>) -> vec3<f32> {
    return material_color(materials[h.material]) * texture_factor(h, p);
}
