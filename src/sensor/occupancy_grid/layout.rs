//! The parameter and record structs that `occupancy_grid.wgsl` and its twin (`twin.rs`) share,
//! and the shader itself. Sizes and member offsets are checked against naga's reflection below.
//!
//! Geometry is integer: positions are in sub-cells ([`SUB`] to a cell) from the grid's corner,
//! directions are quantised to [`AXIS`], and every test a cell goes through is an exact integer
//! comparison, so the device and the twin put every cell in the same region and the grid,
//! fixed-point log-odds ([`FRAC_BITS`]) summed with integer atomics, agrees bit for bit in any
//! order of updates.

use bytemuck::{Pod, Zeroable};

use crate::engine::wgsl::ShaderSource;

/// The shader of the grid's passes.
pub const SHADER: ShaderSource =
    ShaderSource { name: "occupancy_grid.wgsl", body: include_str!("occupancy_grid.wgsl"), includes: &[] };

/// Sub-cells to a cell side (`SUB`).
pub const SUB: i32 = 8;
/// Length of a quantised unit direction (`AXIS`).
pub const AXIS: f64 = 256.0;
/// Most cells a beam reaches from its origin: its reach in sub-cells stays below 2^15, so a
/// squared distance fits 32 bits.
pub const MAX_REACH_CELLS: f64 = 4000.0;
/// Fractional bits of the fixed-point log-odds.
pub const FRAC_BITS: u32 = 16;

/// Cell marks of a frame (`marks`): a ray or cone passed it (free), ended in it (occupied), a
/// Murphy cone touched it; and, kept across frames, whether any reading ever did.
pub const MARK_FREE: u32 = 1;
/// See [`MARK_FREE`].
pub const MARK_OCCUPIED: u32 = 2;
/// See [`MARK_FREE`].
pub const MARK_TOUCHED: u32 = 4;
/// See [`MARK_FREE`].
pub const MARK_SEEN: u32 = 8;

/// The log-odds `l` as fixed point.
pub fn fixed(l: f64) -> i32 {
    (l * (1u32 << FRAC_BITS) as f64).round().clamp(i32::MIN as f64, i32::MAX as f64) as i32
}

/// Fixed-point log-odds as P(occupied).
pub fn probability(q: i32) -> f64 {
    1.0 / (1.0 + (-(q as f64) / (1u32 << FRAC_BITS) as f64).exp())
}

/// Grid pass parameters. WGSL twin: `GridParams` in `src/sensor/occupancy_grid/occupancy_grid.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuGridParams {
    /// Cells along x.
    pub width: u32,
    /// Cells along y.
    pub height: u32,
    /// Rays of the frame (the `rays` binding).
    pub rays: u32,
    /// Cones of the frame (the `cones` binding).
    pub cones: u32,
    /// Cells of every cone's box together (the `cone_cells` invocations).
    pub cone_cells: u32,
    /// Least log-odds a cell keeps (fixed point).
    pub l_min: i32,
    /// Greatest.
    pub l_max: i32,
    /// Log-odds added to a cell a beam ends in (occupied), less the prior's (fixed point).
    pub l_hit: i32,
    /// Log-odds added to a cell a beam passes (free), less the prior's (fixed point).
    pub l_miss: i32,
    /// Padding.
    pub _pad: [u32; 3],
}

/// A ray of a frame: from `o` to `e`, sub-cells from the grid's corner. WGSL twin: `GridRay`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuGridRay {
    /// Where it leaves, sub-cells.
    pub o: [i32; 2],
    /// Where it ends, sub-cells.
    pub e: [i32; 2],
    /// 1 when it ends on a surface (its last cell occupied); 0 when it ends in free space.
    pub hit: u32,
    /// Padding.
    pub _pad: [u32; 3],
}

/// A cone of a frame (a sonar's or an IR sensor's reading). WGSL twin: `GridCone`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuGridCone {
    /// Apex, sub-cells from the grid's corner.
    pub o: [i32; 2],
    /// Axis in the plane, a unit vector times [`AXIS`] (rounded).
    pub axis: [i32; 2],
    /// The cells it may touch: first cell (i, j), then the box's width and height in cells.
    pub cells: [i32; 4],
    /// Its first invocation of `cone_cells` (the boxes of the cones before it).
    pub first: u32,
    /// Region I (the reading ± tolerance) holds squared distances from `s_lo2` to `s_hi2`,
    /// sub-cells²; region II (before it) those below `s_lo2`.
    pub s_lo2: u32,
    /// See `s_lo2`.
    pub s_hi2: u32,
    /// Cells farther than this squared distance are untouched, sub-cells².
    pub reach2: u32,
    /// Greatest tan α of a cell in the cone (the half-angle β), times 256, rounded down.
    pub tan_max: u32,
    /// 1: Murphy's model (Bayes' increments from `lut`); 0: log-odds (marks).
    pub murphy: u32,
    /// Start of its source's increments in `lut`: region I, then region II, each
    /// `lut_r` rows (whole cells of distance) of `tan_max + 1` (tan α · 256).
    pub lut: u32,
    /// Rows of each region's table.
    pub lut_r: u32,
    /// Padding.
    pub _pad: [u32; 4],
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::wgsl::check_layout;

    #[test]
    fn occupancy_grid_structs_match() {
        check_layout!(
            &SHADER,
            "GridParams",
            GpuGridParams,
            [
                ("width", width),
                ("height", height),
                ("rays", rays),
                ("cones", cones),
                ("cone_cells", cone_cells),
                ("l_min", l_min),
                ("l_max", l_max),
                ("l_hit", l_hit),
                ("l_miss", l_miss),
            ]
        );
        check_layout!(&SHADER, "GridRay", GpuGridRay, [("o", o), ("e", e), ("hit", hit)]);
        check_layout!(
            &SHADER,
            "GridCone",
            GpuGridCone,
            [
                ("o", o),
                ("axis", axis),
                ("cells", cells),
                ("first", first),
                ("s_lo2", s_lo2),
                ("s_hi2", s_hi2),
                ("reach2", reach2),
                ("tan_max", tan_max),
                ("murphy", murphy),
                ("lut", lut),
                ("lut_r", lut_r),
            ]
        );
    }
}
