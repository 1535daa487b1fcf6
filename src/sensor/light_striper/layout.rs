//! The parameter and record structs that `light_striper.wgsl` and its twin (`twin.rs`) share, and the
//! shader itself. Sizes and member offsets are checked against naga's reflection below.

use bytemuck::{Pod, Zeroable};

use crate::engine::wgsl::{self, ShaderSource};
use crate::sensor::shared;

/// The shader of the light striper's passes.
pub const SHADER: ShaderSource = ShaderSource {
    name: "light_striper.wgsl",
    body: include_str!("light_striper.wgsl"),
    includes: &[&wgsl::TYPES, &wgsl::RNG, &shared::texture::WGSL],
};

/// Light-striper parameters. WGSL twin: `StriperParams` in `src/sensor/light_striper/light_striper.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuStriperParams {
    /// World-from-optical rotation, column 0 (image right); w unused.
    pub axis_x: [f32; 4],
    /// Column 1 (image down); w unused.
    pub axis_y: [f32; 4],
    /// Column 2 (forward); w unused.
    pub axis_z: [f32; 4],
    /// Camera centre (world, m); w unused.
    pub origin: [f32; 4],
    /// Stripe projector centre (world, m); w unused.
    pub projector: [f32; 4],
    /// Sensor body frame x (forward), y (left), z (up) in the world, for the profile points.
    pub body_x: [f32; 4],
    /// Body y axis (world).
    pub body_y: [f32; 4],
    /// Body z axis (world).
    pub body_z: [f32; 4],
    /// fx, fy, cx, cy (px).
    pub intrinsics: [f32; 4],
    /// The laser's colour as the camera's red, green and blue see it; w unused.
    pub laser: [f32; 4],
    /// Colour score weights (x, y, z) and the brightness added below the score's ratio (w).
    pub weights: [f32; 4],
    /// Working depth along the optical axis, near (x) and far (y), m; z: the least sine of the
    /// angle between a camera ray and a sheet it is triangulated with; w unused.
    pub depth: [f32; 4],
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Seed of the run.
    pub seed: u32,
    /// Frame index.
    pub frame: u32,
    /// Angular half-width (σ) of the light sheet, rad.
    pub sheet_sigma: f32,
    /// Stripe power (a white surface facing it at 1 m on the sheet's centre).
    pub gain: f32,
    /// Ambient light.
    pub ambient: f32,
    /// Read noise σ.
    pub read_noise: f32,
    /// Least contrast of a detected stripe over its background.
    pub threshold: f32,
    /// Sensor index in the rig.
    pub sensor: u32,
    /// Parallel sheets (stripes).
    pub stripes: u32,
    /// Crossing sheets (a grid's columns; 0 otherwise).
    pub columns: u32,
    /// 1: an RGB camera finding the stripe by colour; 0: a monochrome one, by brightness.
    pub rgb: u32,
    /// Padding to a multiple of 16 bytes.
    pub _pad: [u32; 3],
}

/// One stripe's peak on one image line. WGSL twin: `StripePoint` in
/// `src/sensor/light_striper/light_striper.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuStripePoint {
    /// Triangulated point in the sensor body frame (m); w = range from the camera (m). NaN
    /// where the line has no stripe, or where the camera ray meets the sheet too obliquely.
    pub point: [f32; 4],
    /// Sub-pixel image position u, v (NaN where not found), the peak's contrast over its
    /// background and the background (NaN where the sheet's band misses the line).
    pub pixel: [f32; 4],
    /// 1 where the peak stood the threshold above its background.
    pub found: u32,
    /// Padding to 48 bytes.
    pub _pad: [u32; 3],
}

impl GpuStripePoint {
    /// Nothing found (the passes' initial value).
    pub const NONE: GpuStripePoint =
        GpuStripePoint { point: [f32::NAN; 4], pixel: [f32::NAN; 4], found: 0, _pad: [0; 3] };

    /// Whether this line saw the stripe and it was triangulated.
    pub fn seen(&self) -> bool {
        self.found == 1 && self.point[3].is_finite()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::wgsl::check_layout;

    #[test]
    fn light_striper_structs_match() {
        check_layout!(
            &SHADER,
            "StriperParams",
            GpuStriperParams,
            [
                ("axis_x", axis_x),
                ("axis_y", axis_y),
                ("axis_z", axis_z),
                ("origin", origin),
                ("projector", projector),
                ("body_x", body_x),
                ("body_y", body_y),
                ("body_z", body_z),
                ("intrinsics", intrinsics),
                ("laser", laser),
                ("weights", weights),
                ("depth", depth),
                ("width", width),
                ("height", height),
                ("seed", seed),
                ("frame", frame),
                ("sheet_sigma", sheet_sigma),
                ("gain", gain),
                ("ambient", ambient),
                ("read_noise", read_noise),
                ("threshold", threshold),
                ("sensor", sensor),
                ("stripes", stripes),
                ("columns", columns),
                ("rgb", rgb),
            ]
        );
        check_layout!(&SHADER, "StripePoint", GpuStripePoint, [("point", point), ("pixel", pixel), ("found", found)]);
    }
}
