//! Twin of `shaders/lidar.wgsl`.

use crate::engine::CpuBinding;

/// `make_rays`.
pub fn make_rays(_n: u32, _b: &mut [CpuBinding]) {
    unimplemented!("twin of lidar.make_rays")
}

/// `accumulate`.
pub fn accumulate(_n: u32, _b: &mut [CpuBinding]) {
    unimplemented!("twin of lidar.accumulate")
}

/// `form_returns`.
pub fn form_returns(_n: u32, _b: &mut [CpuBinding]) {
    unimplemented!("twin of lidar.form_returns")
}
