//! The parameter and record structs that `stereo.wgsl` and its twin (`twin.rs`) share, and the
//! shader itself. Sizes and member offsets are checked against naga's reflection below.

use bytemuck::{Pod, Zeroable};

use crate::engine::wgsl::{self, ShaderSource};
use crate::sensor::shared;

/// The shader of the stereo's passes.
pub const SHADER: ShaderSource = ShaderSource {
    name: "stereo.wgsl",
    body: include_str!("stereo.wgsl"),
    includes: &[&wgsl::TYPES, &wgsl::RNG, &shared::projector::PATTERN, &shared::texture::WGSL],
};

/// Stereo pair parameters of one camera's passes. WGSL twin: `StereoParams` in
/// `src/sensor/stereo/stereo.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuStereoParams {
    /// World-from-optical rotation, column 0 (image right); both cameras share it.
    pub axis_x: [f32; 4],
    /// Column 1 (image down).
    pub axis_y: [f32; 4],
    /// Column 2 (forward).
    pub axis_z: [f32; 4],
    /// Centre of the camera the passes run for (world, m); w unused.
    pub origin: [f32; 4],
    /// Projector centre (world, m); w unused.
    pub projector: [f32; 4],
    /// fx, fy, cx, cy (px) of both cameras and the projector.
    pub intrinsics: [f32; 4],
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// 0 left, 1 right.
    pub camera: u32,
    /// 1 when the dot projector is on.
    pub projector_on: u32,
    /// Seed of the run.
    pub seed: u32,
    /// Frame index.
    pub frame: u32,
    /// Sensor index in the rig.
    pub sensor: u32,
    /// Padding.
    pub _pad0: u32,
    /// Image value of a white Lambertian surface in the ambient light.
    pub ambient: f32,
    /// Image value of a white wall facing the projector at 1 m under a full dot.
    pub gain: f32,
    /// Read noise σ.
    pub read_noise: f32,
    /// Shot noise: σ² = shot_k · signal.
    pub shot_k: f32,
    /// Largest left-right disagreement, px.
    pub lr_max: f32,
    /// Padding to 16 bytes.
    pub _pad: [f32; 3],
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::wgsl::check_layout;

    #[test]
    fn stereo_structs_match() {
        check_layout!(
            &SHADER,
            "StereoParams",
            GpuStereoParams,
            [
                ("axis_x", axis_x),
                ("axis_y", axis_y),
                ("axis_z", axis_z),
                ("origin", origin),
                ("projector", projector),
                ("intrinsics", intrinsics),
                ("width", width),
                ("height", height),
                ("camera", camera),
                ("projector_on", projector_on),
                ("seed", seed),
                ("frame", frame),
                ("sensor", sensor),
                ("ambient", ambient),
                ("gain", gain),
                ("read_noise", read_noise),
                ("shot_k", shot_k),
                ("lr_max", lr_max),
            ]
        );
    }
}
