//! The parameter and record structs that `tof.wgsl` and its twin (`twin.rs`) share, and the
//! shader itself. Sizes and member offsets are checked against naga's reflection below.

use bytemuck::{Pod, Zeroable};

use crate::engine::wgsl::{self, ShaderSource};
use crate::sensor::shared;

/// The shader of the tof's passes.
pub const SHADER: ShaderSource = ShaderSource {
    name: "tof.wgsl",
    body: include_str!("tof.wgsl"),
    includes: &[
        &wgsl::TYPES,
        &wgsl::RNG,
        &shared::math::WGSL,
        &shared::projector::SHADOW,
        &shared::texture::WGSL,
        &shared::physics::WGSL,
    ],
};

/// Time-of-flight camera parameters. WGSL twin: `TofParams` in `src/sensor/tof/tof.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuTofParams {
    /// World-from-optical rotation, column 0 (image right); w unused.
    pub axis_x: [f32; 4],
    /// Column 1 (image down); w unused.
    pub axis_y: [f32; 4],
    /// Column 2 (forward); w unused.
    pub axis_z: [f32; 4],
    /// Camera centre, where the emitter sits too (world, m); w unused.
    pub origin: [f32; 4],
    /// fx, fy, cx, cy (px).
    pub intrinsics: [f32; 4],
    /// Modulation frequencies, Hz (the first `freq_count`; the rest 0).
    pub frequencies: [f32; 4],
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Sub-rays per pixel along each axis (n × n per pixel).
    pub samples: u32,
    /// Modulation frequencies in use, 1..4.
    pub freq_count: u32,
    /// Surface layer being accumulated (0 = the first surface along the camera ray).
    pub layer: u32,
    /// Surfaces a sub-ray may meet (continuation through transmissive ones).
    pub layers: u32,
    /// Multipath (one-bounce) samples per pixel; 0 = none.
    pub multipath_rays: u32,
    /// Wrap counts of the highest frequency searched: c/(2·gcd) ÷ c/(2·f_max).
    pub candidates: u32,
    /// Seed of the run.
    pub seed: u32,
    /// Frame index.
    pub frame: u32,
    /// Sensor index in the rig.
    pub sensor: u32,
    /// Padding.
    pub _pad0: u32,
    /// Signal electrons per tap of a white Lambertian wall facing the camera at 1 m (the
    /// integration time included).
    pub gain: f32,
    /// Ambient electrons per tap (integration time included).
    pub ambient: f32,
    /// Read noise σ per tap, electrons.
    pub read_noise: f32,
    /// Full-well capacity, electrons: a tap that reaches it saturates the pixel.
    pub full_well: f32,
    /// Least amplitude (electrons) at every frequency of a valid pixel.
    pub min_amplitude: f32,
    /// Least confidence (agreement of the frequencies, 0..1) of a valid pixel.
    pub min_confidence: f32,
    /// Nearest reported distance, m.
    pub min_range: f32,
    /// Farthest reported distance, m.
    pub max_range: f32,
}

/// One time-of-flight pixel. WGSL twin: `TofPixel` in `src/sensor/tof/tof.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuTofPixel {
    /// Depth along the optical axis, m; NaN unless `status` is 0.
    pub depth: f32,
    /// Measured (unwrapped) distance along the pixel's ray, m, whatever the status.
    pub distance: f32,
    /// Measured amplitude, electrons (mean over the frequencies).
    pub amplitude: f32,
    /// Agreement of the frequencies, 0..1 (1 with a single frequency).
    pub confidence: f32,
    /// 0 valid, 1 amplitude below the threshold, 2 saturated, 3 confidence below the
    /// threshold, 4 distance outside the reported range.
    pub status: u32,
    /// Padding to 32 bytes.
    pub _pad: [u32; 3],
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::wgsl::check_layout;

    #[test]
    fn tof_structs_match() {
        check_layout!(
            &SHADER,
            "TofParams",
            GpuTofParams,
            [
                ("axis_x", axis_x),
                ("axis_y", axis_y),
                ("axis_z", axis_z),
                ("origin", origin),
                ("intrinsics", intrinsics),
                ("frequencies", frequencies),
                ("width", width),
                ("height", height),
                ("samples", samples),
                ("freq_count", freq_count),
                ("layer", layer),
                ("layers", layers),
                ("multipath_rays", multipath_rays),
                ("candidates", candidates),
                ("seed", seed),
                ("frame", frame),
                ("sensor", sensor),
                ("gain", gain),
                ("ambient", ambient),
                ("read_noise", read_noise),
                ("full_well", full_well),
                ("min_amplitude", min_amplitude),
                ("min_confidence", min_confidence),
                ("min_range", min_range),
                ("max_range", max_range),
            ]
        );
        check_layout!(
            &SHADER,
            "TofPixel",
            GpuTofPixel,
            [
                ("depth", depth),
                ("distance", distance),
                ("amplitude", amplitude),
                ("confidence", confidence),
                ("status", status)
            ]
        );
    }
}
