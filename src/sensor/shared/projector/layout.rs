//! The parameter structs that `projector.wgsl` and its twin (`twin.rs`) share, and the shader itself.
//! Sizes and member offsets are checked against naga's reflection below.

use bytemuck::{Pod, Zeroable};

use crate::engine::wgsl::{self, Include, ShaderSource};

/// Visibility toward a projector (`shadow_ray_to`), twin `twin::shadow_ray_to`.
pub const SHADOW: Include = Include { name: "shadow.wgsl", text: include_str!("shadow.wgsl") };
/// A projected dot pattern (`sample_pattern`), twin `twin::sample_pattern`.
pub const PATTERN: Include = Include { name: "pattern.wgsl", text: include_str!("pattern.wgsl") };

/// The shader of the projector's passes.
pub const SHADER: ShaderSource =
    ShaderSource { name: "projector.wgsl", body: include_str!("projector.wgsl"), includes: &[&wgsl::TYPES, &SHADOW] };

/// Parameters of the projector casts. WGSL twin: `ProjectorParams` in `src/sensor/shared/projector/projector.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuProjectorParams {
    /// Projector centre (world, m); w unused.
    pub projector: [f32; 4],
    /// Camera rays (pixels).
    pub pixels: u32,
    /// The layer just cast (0 for the first surface).
    pub layer: u32,
    /// Surfaces a path meets at most (1: it stops at the first).
    pub layers: u32,
    /// Padding to a multiple of 16 bytes.
    pub _pad: u32,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::wgsl::check_layout;

    #[test]
    fn projector_structs_match() {
        check_layout!(
            &SHADER,
            "ProjectorParams",
            GpuProjectorParams,
            [("projector", projector), ("pixels", pixels), ("layer", layer), ("layers", layers)]
        );
    }
}
