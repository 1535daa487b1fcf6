//! Twin of `shaders/sonar.wgsl`.

use crate::engine::CpuBinding;

/// `make_rays`.
pub fn make_rays(_n: u32, _b: &mut [CpuBinding]) {
    unimplemented!("twin of sonar.make_rays")
}

/// `scatter`.
pub fn scatter(_n: u32, _b: &mut [CpuBinding]) {
    unimplemented!("twin of sonar.scatter")
}

/// `bin_echoes`.
pub fn bin_echoes(_n: u32, _b: &mut [CpuBinding]) {
    unimplemented!("twin of sonar.bin_echoes")
}

/// `reflect_paths`.
pub fn reflect_paths(_n: u32, _b: &mut [CpuBinding]) {
    unimplemented!("twin of sonar.reflect_paths")
}
