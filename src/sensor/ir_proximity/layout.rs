//! The parameter and record structs that `ir_proximity.wgsl` and its twin (`twin.rs`) share, and the
//! shader itself. Sizes and member offsets are checked against naga's reflection below.

use bytemuck::{Pod, Zeroable};

use crate::engine::wgsl::{self, ShaderSource};
use crate::sensor::shared;

/// The shader of the ir proximity's passes.
pub const SHADER: ShaderSource = ShaderSource {
    name: "ir_proximity.wgsl",
    body: include_str!("ir_proximity.wgsl"),
    includes: &[&wgsl::TYPES, &wgsl::RNG, &shared::projector::SHADOW],
};

/// IR proximity pass parameters. WGSL twin: `IrParams` in `src/sensor/ir_proximity/ir_proximity.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuIrParams {
    /// Transducers of the sensor.
    pub transducers: u32,
    /// Rays per transducer's emitter cone.
    pub rays: u32,
    /// Seed of the run.
    pub seed: u32,
    /// Frame index.
    pub frame: u32,
    /// Sensor index in the rig.
    pub sensor: u32,
    /// Points of the voltage curve (the curve binding).
    pub curve_len: u32,
    /// tan of the emitter cone's half-angle.
    pub tan_half: f32,
    /// 1 / rays: each ray's share of the emitted power.
    pub inv_rays: f32,
    /// Received power of the reference card (90 % white facing the sensor at its maximum
    /// range), 1/m²: signals are relative to it.
    pub p_ref: f32,
    /// Least relative signal of a reading.
    pub min_signal: f32,
    /// Gaussian output noise σ, V.
    pub noise_v: f32,
    /// Output without a reading, V; also the far asymptote of the curve.
    pub no_return_v: f32,
}

/// One IR proximity transducer at the pose of its measurement. WGSL twin: `IrTransducer` in
/// `src/sensor/ir_proximity/ir_proximity.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuIrTransducer {
    /// Emitter lens centre (world, m); w unused.
    pub emitter: [f32; 4],
    /// Receiver (PSD) lens centre (world, m); w unused.
    pub receiver: [f32; 4],
    /// Unit beam axis, transducer x (world); w unused.
    pub axis: [f32; 4],
    /// Unit transducer y, emitter → receiver (world); w unused.
    pub side: [f32; 4],
    /// Unit transducer z (world); w unused.
    pub up: [f32; 4],
}

/// One IR proximity transducer's measurement. WGSL twin: `IrReading` in
/// `src/sensor/ir_proximity/ir_proximity.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuIrReading {
    /// Output voltage, V (noise included).
    pub voltage: f32,
    /// Depth the PSD triangulates (power-weighted, 1/z), m; NaN without a reading.
    pub depth: f32,
    /// Received power relative to the reference card.
    pub signal: f32,
    /// True depth along the beam axis from the emitter, m; +inf when the axis meets nothing.
    pub true_depth: f32,
    /// The triangle the axis meets (its label); `NO_HIT` when none.
    pub prim: u32,
    /// Padding to 32 bytes.
    pub _pad: [u32; 3],
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::wgsl::check_layout;

    #[test]
    fn ir_proximity_structs_match() {
        check_layout!(
            &SHADER,
            "IrParams",
            GpuIrParams,
            [
                ("transducers", transducers),
                ("rays", rays),
                ("seed", seed),
                ("frame", frame),
                ("sensor", sensor),
                ("curve_len", curve_len),
                ("tan_half", tan_half),
                ("inv_rays", inv_rays),
                ("p_ref", p_ref),
                ("min_signal", min_signal),
                ("noise_v", noise_v),
                ("no_return_v", no_return_v),
            ]
        );
        check_layout!(
            &SHADER,
            "IrTransducer",
            GpuIrTransducer,
            [("emitter", emitter), ("receiver", receiver), ("axis", axis), ("side", side), ("up", up)]
        );
        check_layout!(
            &SHADER,
            "IrReading",
            GpuIrReading,
            [("voltage", voltage), ("depth", depth), ("signal", signal), ("true_depth", true_depth), ("prim", prim)]
        );
    }
}
