//! The parameter and record structs that `lidar.wgsl` and its twin (`twin.rs`) share, and the
//! shader itself. Sizes and member offsets are checked against naga's reflection below.

use bytemuck::{Pod, Zeroable};

use crate::engine::wgsl::{self, ShaderSource};
use crate::sensor::shared;

/// The shader of the lidar's passes.
pub const SHADER: ShaderSource = ShaderSource {
    name: "lidar.wgsl",
    body: include_str!("lidar.wgsl"),
    includes: &[&wgsl::TYPES, &wgsl::RNG, &shared::physics::WGSL],
};

/// One lidar beam of the scan pattern. WGSL twin: `LidarBeam` in `src/sensor/lidar/lidar.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuLidarBeam {
    /// Azimuth in the sensor frame, rad (counter-clockwise from x).
    pub azimuth: f32,
    /// Elevation, rad (positive up).
    pub elevation: f32,
    /// Firing time after the scan start, s.
    pub time: f32,
    /// Beam index in firing order (RNG key).
    pub index: u32,
    /// Ring (laser by elevation, lowest first): range-image row from the bottom.
    pub ring: u32,
    /// Range-image column.
    pub column: u32,
    /// Padding to 32 bytes.
    pub _pad: [u32; 2],
}

/// A sensor world pose at one time of the scan. WGSL twin: `PoseSample` in `src/sensor/lidar/lidar.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuPoseSample {
    /// Rotation quaternion x, y, z, w (sensor body → world).
    pub rotation: [f32; 4],
    /// Position (m) in xyz; w unused.
    pub position: [f32; 4],
}

/// Lidar pass parameters. WGSL twin: `LidarParams` in `src/sensor/lidar/lidar.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuLidarParams {
    /// Beams in the pattern.
    pub beam_count: u32,
    /// Sub-rays per beam.
    pub subrays: u32,
    /// Layer being accumulated (0 = first surface; later layers continue through glass).
    pub layer: u32,
    /// Layers cast per beam.
    pub layers: u32,
    /// Pose samples in the table.
    pub pose_count: u32,
    /// 0 pulsed time of flight, 1 phase shift (AMCW).
    pub ranging: u32,
    /// 0 first, 1 strongest, 2 last, 3 dual (strongest and last).
    pub returns: u32,
    /// Seed of the run.
    pub seed: u32,
    /// Frame index.
    pub frame: u32,
    /// Sensor index in the rig.
    pub sensor: u32,
    /// Time between pose samples, s.
    pub pose_dt: f32,
    /// Full beam divergence, rad.
    pub divergence: f32,
    /// Minimum range, m (nearer → −inf).
    pub min_range: f32,
    /// Maximum range, m (farther → +inf).
    pub max_range: f32,
    /// Range quantum, m (0 = none).
    pub resolution: f32,
    /// Gaussian range noise σ, m (pulsed).
    pub range_noise: f32,
    /// Echoes closer than this merge into one, m (pulsed).
    pub min_separation: f32,
    /// Least detectable return amplitude.
    pub threshold: f32,
    /// Atmospheric extinction coefficient, 1/m (two-way loss exp(−2αr)).
    pub extinction: f32,
    /// Modulation frequency, Hz (phase).
    pub modulation_hz: f32,
    /// Second modulation frequency for unwrapping, Hz (0 = none).
    pub modulation2_hz: f32,
    /// Phase noise σ at the detection threshold, rad (falls as 1/√amplitude).
    pub phase_noise: f32,
    /// Padding to a multiple of 16 bytes.
    pub _pad: [u32; 2],
}

/// One sub-ray's echo from one surface layer. WGSL twin: `LidarEcho` in
/// `src/sensor/lidar/lidar.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuLidarEcho {
    /// Path length to the surface, m.
    pub range: f32,
    /// Echo amplitude (0 = none).
    pub amplitude: f32,
    /// Triangle hit (`Hit.prim`); [`crate::layout::NO_HIT`] for none.
    pub prim: u32,
    /// Padding to 16 bytes.
    pub _pad: u32,
}

/// One beam's result. WGSL twin: `LidarOut` in `src/sensor/lidar/lidar.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuLidarOut {
    /// Return 0: point in the sensor frame (m) and intensity in w.
    pub p0: [f32; 4],
    /// Return 1 (dual mode).
    pub p1: [f32; 4],
    /// Reported ranges of returns 0 and 1, m (REP 118: NaN none, ±inf out of range).
    pub range: [f32; 2],
    /// Returns reported (0, 1 or 2).
    pub count: u32,
    /// Padding.
    pub _pad: u32,
    /// Triangle of each return's strongest echo (its label), [`crate::layout::NO_HIT`] none.
    pub prim: [u32; 2],
    /// True path length to that echo's surface, m (before noise, quantisation or wrapping).
    pub surface: [f32; 2],
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::wgsl::check_layout;

    #[test]
    fn lidar_structs_match() {
        check_layout!(
            &SHADER,
            "LidarBeam",
            GpuLidarBeam,
            [
                ("azimuth", azimuth),
                ("elevation", elevation),
                ("time", time),
                ("index", index),
                ("ring", ring),
                ("column", column),
            ]
        );
        check_layout!(&SHADER, "PoseSample", GpuPoseSample, [("rotation", rotation), ("position", position)]);
        check_layout!(
            &SHADER,
            "LidarParams",
            GpuLidarParams,
            [
                ("beam_count", beam_count),
                ("subrays", subrays),
                ("layer", layer),
                ("layers", layers),
                ("pose_count", pose_count),
                ("ranging", ranging),
                ("returns", returns),
                ("seed", seed),
                ("frame", frame),
                ("sensor", sensor),
                ("pose_dt", pose_dt),
                ("divergence", divergence),
                ("min_range", min_range),
                ("max_range", max_range),
                ("resolution", resolution),
                ("range_noise", range_noise),
                ("min_separation", min_separation),
                ("threshold", threshold),
                ("extinction", extinction),
                ("modulation_hz", modulation_hz),
                ("modulation2_hz", modulation2_hz),
                ("phase_noise", phase_noise),
            ]
        );
        check_layout!(&SHADER, "LidarEcho", GpuLidarEcho, [("range", range), ("amplitude", amplitude), ("prim", prim)]);
        check_layout!(
            &SHADER,
            "LidarOut",
            GpuLidarOut,
            [("p0", p0), ("p1", p1), ("range", range), ("count", count), ("prim", prim), ("surface", surface)]
        );
    }
}
