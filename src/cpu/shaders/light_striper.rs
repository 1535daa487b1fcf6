//! Twin of `shaders/light_striper.wgsl`.

use crate::engine::CpuBinding;

/// `make_rays`.
pub fn make_rays(_n: u32, _b: &mut [CpuBinding]) {
    unimplemented!("twin of light_striper.make_rays")
}

/// `make_shadow_rays`.
pub fn make_shadow_rays(_n: u32, _b: &mut [CpuBinding]) {
    unimplemented!("twin of light_striper.make_shadow_rays")
}

/// `shade`.
pub fn shade(_n: u32, _b: &mut [CpuBinding]) {
    unimplemented!("twin of light_striper.shade")
}

/// `extract`.
pub fn extract(_n: u32, _b: &mut [CpuBinding]) {
    unimplemented!("twin of light_striper.extract")
}
