//! The parameter structs that `block_match.wgsl` and its twin (`twin.rs`) share, and the shader itself.
//! Sizes and member offsets are checked against naga's reflection below.

use bytemuck::{Pod, Zeroable};

use crate::engine::wgsl::{self, ShaderSource};

/// The shader of the block match's passes.
pub const SHADER: ShaderSource =
    ShaderSource { name: "block_match.wgsl", body: include_str!("block_match.wgsl"), includes: &[&wgsl::TYPES] };

/// Block-matching parameters. WGSL twin: `MatchParams` in `src/sensor/shared/block_match/block_match.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuMatchParams {
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Half the matching window (4 for 9 × 9).
    pub half_window: u32,
    /// First image row of the chunk being dispatched.
    pub row0: u32,
    /// Rows in that chunk.
    pub rows: u32,
    /// Smallest disparity searched, px (image x matches reference column x − d).
    pub disp_min: i32,
    /// Largest disparity searched, px.
    pub disp_max: i32,
    /// Sub-pixel steps per pixel (8 for 1/8 px).
    pub subpixel: f32,
    /// f·b, px·m (signed: 1/z = d/fb + inv_ref_z).
    pub fb: f32,
    /// 1 / the reference distance, 1/m (0: the reference is at infinity, as a stereo pair's).
    pub inv_ref_z: f32,
    /// Least normalised cross-correlation of a valid match.
    pub ncc_min: f32,
    /// Least margin between the best and the second-best (non-adjacent) correlation.
    pub ncc_margin: f32,
    /// Nearest reported depth, m.
    pub min_depth: f32,
    /// Farthest reported depth, m.
    pub max_depth: f32,
    /// Least standard deviation of the image's window (0: no check).
    pub texture_min: f32,
    /// Padding to a multiple of 16 bytes.
    pub _pad: u32,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::wgsl::check_layout;

    #[test]
    fn block_match_structs_match() {
        check_layout!(
            &SHADER,
            "MatchParams",
            GpuMatchParams,
            [
                ("width", width),
                ("height", height),
                ("half_window", half_window),
                ("row0", row0),
                ("rows", rows),
                ("disp_min", disp_min),
                ("disp_max", disp_max),
                ("subpixel", subpixel),
                ("fb", fb),
                ("inv_ref_z", inv_ref_z),
                ("ncc_min", ncc_min),
                ("ncc_margin", ncc_margin),
                ("min_depth", min_depth),
                ("max_depth", max_depth),
                ("texture_min", texture_min),
            ]
        );
    }
}
