//! Surface textures as the camera sees them: a glTF base-colour image decoded once to linear
//! luminance and normalised to a mean of 1, or a procedural value noise of the world-space hit
//! point. A material's `reflectivity` stays the mean ρ, so sensors that ignore textures see the
//! same surface as before; the camera shades with ρ·tex (`src/sensor/shared/texture.wgsl`, twin
//! `sensor::shared::texture`).

use std::sync::Arc;

/// Most texels of all the scene's image textures together: what one storage binding of f32
/// holds under WebGPU's default limit (128 MiB), on every device and on the host alike.
pub const MAX_TEXELS: usize = 1 << 25;

/// How texture coordinates outside 0..1 are wrapped (glTF sampler `wrapS`/`wrapT`). The
/// discriminant is the WGSL constant (`WRAP_*` in `src/sensor/shared/texture.wgsl`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Wrap {
    /// The texture tiles (glTF REPEAT, the default).
    Repeat = 0,
    /// Coordinates are clamped to the edge texels (CLAMP_TO_EDGE).
    Clamp = 1,
    /// The texture tiles, every other copy mirrored (MIRRORED_REPEAT).
    Mirror = 2,
}

impl From<gltf::texture::WrappingMode> for Wrap {
    fn from(m: gltf::texture::WrappingMode) -> Wrap {
        match m {
            gltf::texture::WrappingMode::Repeat => Wrap::Repeat,
            gltf::texture::WrappingMode::ClampToEdge => Wrap::Clamp,
            gltf::texture::WrappingMode::MirroredRepeat => Wrap::Mirror,
        }
    }
}

/// A luminance texture, row 0 at the top (glTF's UV origin), normalised to a mean of 1.
#[derive(Clone, PartialEq)]
pub struct LumaTexture {
    /// Width, texels.
    pub width: u32,
    /// Height, texels.
    pub height: u32,
    /// Texels row by row, linear luminance ÷ the image's mean.
    pub texels: Vec<f32>,
    /// Wrap along u (glTF `wrapS`).
    pub wrap_s: Wrap,
    /// Wrap along v (glTF `wrapT`).
    pub wrap_t: Wrap,
}

impl std::fmt::Debug for LumaTexture {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "LumaTexture({}×{}, {:?}/{:?})", self.width, self.height, self.wrap_s, self.wrap_t)
    }
}

/// The texture of a material, as the camera shades it.
#[derive(Debug, Clone, Default, PartialEq)]
pub enum SurfaceTexture {
    /// Uniform: the camera sees ρ everywhere.
    #[default]
    None,
    /// The base-colour image, sampled bilinearly at the hit's UV.
    Image(Arc<LumaTexture>),
    /// 3-D value noise of the world-space hit point: tex = 1 + contrast·(2n − 1), n ∈ [0, 1].
    Noise {
        /// Lattice cell size, m (> 0).
        scale_m: f32,
        /// Contrast, 0..1.
        contrast: f32,
    },
}

/// Linear value of an sRGB-encoded component in 0..1.
fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Decodes an encoded image to linear Rec. 709 luminance: (width, height, texels, mean).
pub fn decode_luminance(encoded: &[u8]) -> std::result::Result<(u32, u32, Vec<f32>, f32), String> {
    let img = image::load_from_memory(encoded).map_err(|e| e.to_string())?.to_rgb32f();
    let (w, h) = img.dimensions();
    if w == 0 || h == 0 {
        return Err("the image is empty".into());
    }
    let texels: Vec<f32> = img
        .pixels()
        .map(|p| 0.2126 * srgb_to_linear(p[0]) + 0.7152 * srgb_to_linear(p[1]) + 0.0722 * srgb_to_linear(p[2]))
        .collect();
    let m = mean(&texels);
    Ok((w, h, texels, m))
}

fn mean(v: &[f32]) -> f32 {
    (v.iter().map(|&x| f64::from(x)).sum::<f64>() / v.len().max(1) as f64) as f32
}

impl LumaTexture {
    /// A texture from linear luminance texels, normalised to a mean of 1; `None` when the mean
    /// is not positive (a black image has no texture to show).
    pub fn normalised(width: u32, height: u32, mut texels: Vec<f32>, wrap_s: Wrap, wrap_t: Wrap) -> Option<Self> {
        let m = mean(&texels);
        if !(m > 0.0 && m.is_finite()) {
            return None;
        }
        texels.iter_mut().for_each(|t| *t /= m);
        Some(LumaTexture { width, height, texels, wrap_s, wrap_t })
    }

    /// Half the size (rounded up) by averaging 2 × 2 blocks (edge texels repeated), mean 1 again.
    pub fn downsampled(&self) -> LumaTexture {
        let (w, h) = (self.width as usize, self.height as usize);
        let (nw, nh) = (w.div_ceil(2), h.div_ceil(2));
        let at = |x: usize, y: usize| self.texels[y.min(h - 1) * w + x.min(w - 1)];
        let texels = (0..nh)
            .flat_map(|y| (0..nw).map(move |x| (x, y)))
            .map(|(x, y)| {
                0.25 * (at(2 * x, 2 * y) + at(2 * x + 1, 2 * y) + at(2 * x, 2 * y + 1) + at(2 * x + 1, 2 * y + 1))
            })
            .collect();
        let out = LumaTexture::normalised(nw as u32, nh as u32, texels, self.wrap_s, self.wrap_t);
        out.unwrap_or_else(|| self.clone())
    }
}

/// Halves the largest image textures of `textures` until all of them together hold at most
/// `max_texels`; one warning per texture that was reduced.
pub fn fit_textures(textures: &mut [&mut SurfaceTexture], max_texels: usize) -> Vec<String> {
    let mut images: Vec<Arc<LumaTexture>> = Vec::new();
    for t in textures.iter() {
        if let SurfaceTexture::Image(a) = &**t {
            if !images.iter().any(|b| Arc::ptr_eq(a, b)) {
                images.push(a.clone());
            }
        }
    }
    let original: Vec<(u32, u32)> = images.iter().map(|t| (t.width, t.height)).collect();
    let total = |images: &[Arc<LumaTexture>]| images.iter().map(|t| t.texels.len()).sum::<usize>();
    let mut fitted = images.clone();
    while total(&fitted) > max_texels {
        let Some(big) =
            (0..fitted.len()).filter(|&i| fitted[i].texels.len() > 1).max_by_key(|&i| fitted[i].texels.len())
        else {
            break;
        };
        fitted[big] = Arc::new(fitted[big].downsampled());
    }
    let mut warnings = Vec::new();
    for (i, (old, new)) in images.iter().zip(&fitted).enumerate() {
        if Arc::ptr_eq(old, new) {
            continue;
        }
        let (w, h) = original[i];
        warnings.push(format!(
            "a {w}×{h} base colour texture was reduced to {}×{} so that all textures fit {max_texels} texels",
            new.width, new.height
        ));
        for t in textures.iter_mut() {
            if matches!(&**t, SurfaceTexture::Image(a) if Arc::ptr_eq(a, old)) {
                **t = SurfaceTexture::Image(new.clone());
            }
        }
    }
    warnings
}
