//! The parameter and record structs that `structured_light.wgsl` and its twin (`twin.rs`) share, and the
//! shader itself. Sizes and member offsets are checked against naga's reflection below.

use bytemuck::{Pod, Zeroable};

use crate::engine::wgsl::{self, ShaderSource};
use crate::sensor::shared;

/// The shader of the structured light's passes.
pub const SHADER: ShaderSource = ShaderSource {
    name: "structured_light.wgsl",
    body: include_str!("structured_light.wgsl"),
    includes: &[&wgsl::TYPES, &wgsl::RNG, &shared::projector::PATTERN, &shared::texture::WGSL],
};

/// Structured-light camera parameters. WGSL twin: `SlParams` in `src/sensor/structured_light/structured_light.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuSlParams {
    /// World-from-optical rotation, column 0 (image right); w unused.
    pub axis_x: [f32; 4],
    /// Column 1 (image down); w unused.
    pub axis_y: [f32; 4],
    /// Column 2 (forward); w unused.
    pub axis_z: [f32; 4],
    /// Camera centre (world, m); w unused.
    pub origin: [f32; 4],
    /// Projector centre (world, m): the camera centre + baseline along image right; w unused.
    pub projector: [f32; 4],
    /// Camera fx, fy, cx, cy (px); the projector shares them.
    pub intrinsics: [f32; 4],
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Seed of the run.
    pub seed: u32,
    /// Frame index.
    pub frame: u32,
    /// Sensor index in the rig.
    pub sensor: u32,
    /// f·b, px·m.
    pub fb: f32,
    /// Distance of the reference plane, m.
    pub ref_z: f32,
    /// Projector power (IR of a white wall facing it at 1 m where a dot is 1).
    pub gain: f32,
    /// Ambient IR.
    pub ambient: f32,
    /// Read noise σ.
    pub read_noise: f32,
    /// Shot noise: σ² = shot_k · signal.
    pub shot_k: f32,
    /// Padding to a multiple of 16 bytes.
    pub _pad: u32,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::wgsl::check_layout;

    #[test]
    fn structured_light_structs_match() {
        check_layout!(
            &SHADER,
            "SlParams",
            GpuSlParams,
            [
                ("axis_x", axis_x),
                ("axis_y", axis_y),
                ("axis_z", axis_z),
                ("origin", origin),
                ("projector", projector),
                ("intrinsics", intrinsics),
                ("width", width),
                ("height", height),
                ("seed", seed),
                ("frame", frame),
                ("sensor", sensor),
                ("fb", fb),
                ("ref_z", ref_z),
                ("gain", gain),
                ("ambient", ambient),
                ("read_noise", read_noise),
                ("shot_k", shot_k),
            ]
        );
    }
}
