//! Twin of `shaders/structured_light.wgsl`.

use crate::engine::CpuBinding;

/// `make_rays`.
pub fn make_rays(_n: u32, _b: &mut [CpuBinding]) {
    unimplemented!("twin of structured_light.make_rays")
}

/// `make_shadow_rays`.
pub fn make_shadow_rays(_n: u32, _b: &mut [CpuBinding]) {
    unimplemented!("twin of structured_light.make_shadow_rays")
}

/// `shade`.
pub fn shade(_n: u32, _b: &mut [CpuBinding]) {
    unimplemented!("twin of structured_light.shade")
}

/// `make_reference`.
pub fn make_reference(_n: u32, _b: &mut [CpuBinding]) {
    unimplemented!("twin of structured_light.make_reference")
}

/// `reference_norms`.
pub fn reference_norms(_n: u32, _b: &mut [CpuBinding]) {
    unimplemented!("twin of structured_light.reference_norms")
}

/// `correlate`.
pub fn correlate(_n: u32, _b: &mut [CpuBinding]) {
    unimplemented!("twin of structured_light.correlate")
}

/// `match_blocks`.
pub fn match_blocks(_n: u32, _b: &mut [CpuBinding]) {
    unimplemented!("twin of structured_light.match_blocks")
}
