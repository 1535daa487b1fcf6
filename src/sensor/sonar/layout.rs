//! The parameter and record structs that `sonar.wgsl` and its twin (`twin.rs`) share, and the
//! shader itself. Sizes and member offsets are checked against naga's reflection below.

use bytemuck::{Pod, Zeroable};

use crate::engine::wgsl::{self, ShaderSource};
use crate::sensor::shared;

/// The shader of the sonar's passes.
pub const SHADER: ShaderSource = ShaderSource {
    name: "sonar.wgsl",
    body: include_str!("sonar.wgsl"),
    includes: &[&wgsl::TYPES, &wgsl::RNG, &shared::math::WGSL],
};

/// One sonar transducer of a ring, in the world frame for the current ping. WGSL twin:
/// `Transducer` in `src/sensor/sonar/sonar.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuTransducer {
    /// Face centre, m (world); w = firing time after the ping start, s.
    pub position: [f32; 4],
    /// Unit acoustic axis (world); w unused.
    pub axis: [f32; 4],
    /// A unit vector perpendicular to the axis (world), to build the sampling frame; w unused.
    pub side: [f32; 4],
}

/// Sonar pass parameters. WGSL twin: `SonarParams` in `src/sensor/sonar/sonar.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuSonarParams {
    /// Transducers in the ring.
    pub transducers: u32,
    /// Rays per emitter.
    pub rays: u32,
    /// First receiver of the current chunk.
    pub rx_first: u32,
    /// Receivers in the current chunk.
    pub rx_count: u32,
    /// Time bins per receiver.
    pub bins: u32,
    /// 0 piston (2·J1(x)/x), 1 lobe (cos² main lobe to `half_angle`).
    pub beam: u32,
    /// Seed of the run.
    pub seed: u32,
    /// Frame index.
    pub frame: u32,
    /// Sensor index in the rig.
    pub sensor: u32,
    /// ka of the piston (wavenumber × radius).
    pub ka: f32,
    /// Lobe half-angle (first null), rad.
    pub half_angle: f32,
    /// Largest angle sampled off the axis (transmit and receive), rad.
    pub max_angle: f32,
    /// Speed of sound, m/s.
    pub speed: f32,
    /// Range bin width, m.
    pub bin_m: f32,
    /// Maximum range, m.
    pub max_range: f32,
    /// Echo energy that triggers a reading.
    pub threshold: f32,
    /// Air absorption, dB/m.
    pub absorption_db_per_m: f32,
    /// Bounce being traced (0 = first hit).
    pub bounce: u32,
    /// 1 / Σ D² over one emitter's rays: each ray's share of the radiated energy.
    pub energy_norm: f32,
    /// cos(max_angle): the edge of the sampled cone, as a cosine.
    pub cos_max_angle: f32,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::wgsl::check_layout;

    #[test]
    fn sonar_structs_match() {
        check_layout!(&SHADER, "Transducer", GpuTransducer, [("position", position), ("axis", axis), ("side", side)]);
        check_layout!(
            &SHADER,
            "SonarParams",
            GpuSonarParams,
            [
                ("transducers", transducers),
                ("rays", rays),
                ("rx_first", rx_first),
                ("rx_count", rx_count),
                ("bins", bins),
                ("beam", beam),
                ("seed", seed),
                ("frame", frame),
                ("sensor", sensor),
                ("ka", ka),
                ("half_angle", half_angle),
                ("max_angle", max_angle),
                ("speed", speed),
                ("bin_m", bin_m),
                ("max_range", max_range),
                ("threshold", threshold),
                ("absorption_db_per_m", absorption_db_per_m),
                ("bounce", bounce),
                ("energy_norm", energy_norm),
                ("cos_max_angle", cos_max_angle),
            ]
        );
    }
}
