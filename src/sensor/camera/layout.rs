//! The parameter and record structs that `camera.wgsl` and its twin (`twin.rs`) share, and the
//! shader itself. Sizes and member offsets are checked against naga's reflection below.

use bytemuck::{Pod, Zeroable};

use crate::engine::wgsl::{self, ShaderSource};
use crate::sensor::shared;

/// The shader of the camera's passes.
pub const SHADER: ShaderSource = ShaderSource {
    name: "camera.wgsl",
    body: include_str!("camera.wgsl"),
    includes: &[&wgsl::TYPES, &wgsl::RNG, &shared::texture::WGSL],
};

/// Pinhole camera. WGSL twin: `CameraParams` in `src/sensor/camera/camera.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuCameraParams {
    /// World-from-optical rotation, column 0 (optical x = image right), w unused.
    pub axis_x: [f32; 4],
    /// Column 1 (optical y = image down), w unused.
    pub axis_y: [f32; 4],
    /// Column 2 (optical z = forward), w unused.
    pub axis_z: [f32; 4],
    /// Camera centre in the world, metres; w unused.
    pub origin: [f32; 4],
    /// fx, fy, cx, cy in pixels.
    pub intrinsics: [f32; 4],
    /// Brown–Conrady k1, k2, p1, p2.
    pub distortion: [f32; 4],
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Nearer returns are reported as −inf, metres.
    pub min_range: f32,
    /// Farther returns are reported as +inf, metres.
    pub max_range: f32,
    /// First image row of this band, rows in the band, 1 when each row has its own pose
    /// (`rows`: a rolling shutter), unused.
    pub band: [u32; 4],
}

/// One image row's camera pose, for a rolling shutter (each row exposed at its own time).
/// WGSL twin: `CameraRow` in `src/sensor/camera/camera.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuCameraRow {
    /// World-from-optical rotation, columns (as `GpuCameraParams`), w unused.
    pub axis_x: [f32; 4],
    /// See `axis_x`.
    pub axis_y: [f32; 4],
    /// See `axis_x`.
    pub axis_z: [f32; 4],
    /// Camera centre, metres; w unused.
    pub origin: [f32; 4],
}

/// One camera pixel's measurements. WGSL twin: `CameraPixel` in `src/sensor/camera/camera.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuCameraPixel {
    /// z along the optical axis, metres (REP 118 NaN/±inf).
    pub depth: f32,
    /// Euclidean range, metres (REP 118 NaN/±inf).
    pub range: f32,
    /// ρ·cos θ·(1 m / r)², 0 for no return.
    pub intensity: f32,
    /// Material index + 1 (0 = no hit).
    pub material: u32,
    /// Unit normal in the optical frame (zero for no hit).
    pub normal: [f32; 3],
    /// Object index + 1 (0 = no hit).
    pub object: u32,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::wgsl::check_layout;

    #[test]
    fn camera_structs_match() {
        check_layout!(
            &SHADER,
            "CameraParams",
            GpuCameraParams,
            [
                ("axis_x", axis_x),
                ("axis_y", axis_y),
                ("axis_z", axis_z),
                ("origin", origin),
                ("intrinsics", intrinsics),
                ("distortion", distortion),
                ("width", width),
                ("height", height),
                ("min_range", min_range),
                ("max_range", max_range),
                ("band", band),
            ]
        );
        check_layout!(
            &SHADER,
            "CameraPixel",
            GpuCameraPixel,
            [
                ("depth", depth),
                ("range", range),
                ("intensity", intensity),
                ("material", material),
                ("normal", normal),
                ("object", object),
            ]
        );
        check_layout!(
            &SHADER,
            "CameraRow",
            GpuCameraRow,
            [("axis_x", axis_x), ("axis_y", axis_y), ("axis_z", axis_z), ("origin", origin)]
        );
    }
}
