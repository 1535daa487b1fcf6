//! Sensor materials: what each sensor needs to know about a surface, and how glTF/MTL map to it.

use crate::keys::table::{above, at_least, key_table, num, numbers, Allowed, KeyValue};
use crate::scene::texture::SurfaceTexture;

/// A surface as the sensors see it. All values are dimensionless.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Material {
    /// Name from the mesh file (glTF material name or MTL `newmtl`); overrides match on it.
    pub name: String,
    /// Diffuse reflectivity in the near infrared, 0..1 (lidar, depth cameras).
    pub reflectivity: f32,
    /// Fraction of reflected light in a specular lobe, 0..1 (from metallic/roughness).
    pub specularity: f32,
    /// Phong exponent of the specular lobe, ≥ 1.
    pub specular_exponent: f32,
    /// Fraction of light transmitted through the surface, 0..1 (glass).
    pub transmission: f32,
    /// Acoustic reflectivity (fraction of sound energy reflected), 0..1.
    pub acoustic_reflectivity: f32,
    /// Acoustic roughness, 0 (mirror) .. 1 (fully diffuse): width of the back-scatter lobe.
    pub acoustic_roughness: f32,
    /// Visible albedo, linear red, green and blue, 0..1 each (the colour cameras'; the light
    /// striper's RGB camera sees it under white ambient light and under its laser's colour).
    pub color: [f32; 3],
    /// What the camera sees across the surface (mean 1, so `reflectivity` stays the mean).
    #[serde(skip)]
    pub texture: SurfaceTexture,
}

impl Default for Material {
    fn default() -> Self {
        Material {
            name: "default".into(),
            reflectivity: 0.5,
            specularity: 0.0,
            specular_exponent: 20.0,
            transmission: 0.0,
            acoustic_reflectivity: 0.9,
            acoustic_roughness: 0.1,
            color: [0.5; 3],
            texture: SurfaceTexture::None,
        }
    }
}

impl Material {
    /// Maps glTF PBR parameters to a sensor material.
    ///
    /// - reflectivity = luminance of the base colour (Rec. 709 weights) × base texture mean
    ///   luminance (1 when untextured);
    /// - specularity = max(metallic, (1 − roughness)²);
    /// - specular exponent = 2/α² − 2 with α = roughness² (Blinn-Phong equivalent of GGX),
    ///   clamped to 1..10 000;
    /// - transmission = `KHR_materials_transmission` factor, or 1 − alpha for alpha BLEND;
    /// - colour = the base colour's red, green and blue × the base texture's mean luminance
    ///   (the texture itself modulates every channel alike: its texels are luminance).
    pub fn from_pbr(
        name: &str,
        base_color: [f32; 4],
        texture_luminance: f32,
        metallic: f32,
        roughness: f32,
        transmission: f32,
    ) -> Material {
        let lum = 0.2126 * base_color[0] + 0.7152 * base_color[1] + 0.0722 * base_color[2];
        let roughness = roughness.clamp(0.0, 1.0);
        let alpha = (roughness * roughness).max(1e-4);
        Material {
            name: name.to_string(),
            reflectivity: (lum * texture_luminance).clamp(0.0, 1.0),
            specularity: metallic.max((1.0 - roughness).powi(2)).clamp(0.0, 1.0),
            specular_exponent: (2.0 / (alpha * alpha) - 2.0).clamp(1.0, 10_000.0),
            transmission: transmission.clamp(0.0, 1.0),
            acoustic_reflectivity: 0.9,
            acoustic_roughness: (0.05 + 0.5 * roughness).clamp(0.0, 1.0),
            color: [0, 1, 2].map(|c| (base_color[c] * texture_luminance).clamp(0.0, 1.0)),
            texture: SurfaceTexture::None,
        }
    }
}

key_table! {
    /// Per-material overrides from the scene file's `[material."Name"]` tables.
    pub struct MaterialOverride("material") {
        reflectivity: f32, "–", "from the mesh file", num(0.0, 1.0), "diffuse reflectivity ρ of the optical sensors";
        specularity: f32, "–", "from the mesh file", num(0.0, 1.0), "specular fraction s of the lidar's return";
        specular_exponent: f32, "–", "from the mesh file", at_least(1.0), "specular lobe exponent n";
        transmission: f32, "–", "from the mesh file", num(0.0, 1.0), "transmission T of glass";
        acoustic_reflectivity: f32, "–", "0.9", num(0.0, 1.0), "share of sound energy reflected";
        acoustic_roughness: f32, "–", "from the mesh file", num(0.0, 1.0), "width of the sonar's reflection lobe (0: a mirror)";
        color: [f64; 3], "–", "the mesh's base colour (glTF) or `Kd` (MTL)", numbers(0.0, 1.0, 3, 3), "visible albedo `[r, g, b]`, linear, of the colour cameras";
        texture: TextureChoice, "–", "`image` with a glTF base-colour texture, else `none`", Allowed::Choice(&["image", "noise", "none"]), "the camera's texture: the mesh's image, value noise, or uniform ρ";
        texture_scale_m: f32, "m", "0.01", above(0.0, 1e3), "noise cell size; only with `texture = \"noise\"`";
        texture_contrast: f32, "–", "0.5", num(0.0, 1.0), "noise contrast c: tex = 1 + c·(2n − 1); only with `texture = \"noise\"`";
        class: String, "–", "the mesh's", Allowed::Text("a SemanticKITTI class (`car`, `person`, `road`, `sidewalk`, `building`, `vegetation`, `pole`…: its id) or a name of letters, digits, `-`, `_` (ids from 1000)"), "what the material's surfaces are, in the semantic labels";
    }
}

impl KeyValue for TextureChoice {}

/// The `texture` key of a material override.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum TextureChoice {
    /// Keep the mesh file's base-colour texture.
    Image,
    /// Procedural value noise of the world-space hit point.
    Noise,
    /// No texture: the camera sees the mean ρ everywhere.
    None,
}

/// Default noise cell size, m.
pub const DEFAULT_TEXTURE_SCALE_M: f32 = 0.01;
/// Default noise contrast.
pub const DEFAULT_TEXTURE_CONTRAST: f32 = 0.5;

impl MaterialOverride {
    /// Writes every set field into `m`.
    pub fn apply(&self, m: &mut Material) {
        let set = |dst: &mut f32, src: Option<f32>| {
            if let Some(v) = src {
                *dst = v;
            }
        };
        set(&mut m.reflectivity, self.reflectivity);
        set(&mut m.specularity, self.specularity);
        set(&mut m.specular_exponent, self.specular_exponent);
        set(&mut m.transmission, self.transmission);
        set(&mut m.acoustic_reflectivity, self.acoustic_reflectivity);
        set(&mut m.acoustic_roughness, self.acoustic_roughness);
        if let Some(c) = self.color {
            m.color = c.map(|v| v as f32);
        }
        match self.texture {
            Some(TextureChoice::None) => m.texture = SurfaceTexture::None,
            Some(TextureChoice::Noise) => {
                m.texture = SurfaceTexture::Noise {
                    scale_m: self.texture_scale_m.unwrap_or(DEFAULT_TEXTURE_SCALE_M),
                    contrast: self.texture_contrast.unwrap_or(DEFAULT_TEXTURE_CONTRAST),
                }
            }
            Some(TextureChoice::Image) | None => {}
        }
    }

    /// Checks the rules between keys (the table checks each key's range); returns (field,
    /// what is allowed) of the first broken one.
    pub fn invalid_field(&self) -> Option<(&'static str, &'static str)> {
        let noise = self.texture == Some(TextureChoice::Noise);
        if self.texture_scale_m.is_some() && !noise {
            return Some(("texture_scale_m", "only with texture = \"noise\""));
        }
        if self.texture_contrast.is_some() && !noise {
            return Some(("texture_contrast", "only with texture = \"noise\""));
        }
        None
    }
}
