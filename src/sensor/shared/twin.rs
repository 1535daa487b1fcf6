//! What every Rust twin of a WGSL pass uses. A twin is a sensor folder's `twin.rs`: one function
//! per entry point of its shader, of the same name ([`crate::engine::CpuShader`]): `n` invocations over the bindings in
//! binding order. Each reads like its shader: the loop body is one invocation, run in parallel
//! over rays, pixels or rows with rayon.

/// Vector lanes of the matching and IR kernels (one AVX-512 register of f32).
pub(crate) const LANES: usize = 16;

/// Runs `$body` compiled for AVX-512 (or AVX2) when the CPU has it, else for the baseline: the
/// kernels are plain loops the compiler vectorises for whichever set it compiles them for. No
/// FMA contraction happens in Rust, so every variant computes the same bits.
macro_rules! with_isa {
    ($name:ident ( $($arg:ident : $ty:ty),* ) $body:block) => {
        fn $name($($arg: $ty),*) {
            #[inline(always)]
            fn body($($arg: $ty),*) $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f,avx512vl,avx512dq,avx512bw,avx2,fma")]
                unsafe fn avx512($($arg: $ty),*) { body($($arg),*) }
                #[target_feature(enable = "avx2,fma")]
                unsafe fn avx2($($arg: $ty),*) { body($($arg),*) }
                if std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("avx512vl")
                    && std::is_x86_feature_detected!("avx512dq") && std::is_x86_feature_detected!("avx512bw")
                {
                    // SAFETY: the CPU has the features the variant is compiled for.
                    return unsafe { avx512($($arg),*) };
                }
                if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
                    // SAFETY: as above.
                    return unsafe { avx2($($arg),*) };
                }
            }
            body($($arg),*)
        }
    };
}

pub(crate) use with_isa;

use glam::Vec3;

use crate::layout::GpuRay;

/// `v.xyz` of a WGSL `vec4<f32>`.
#[inline(always)]
pub fn xyz(v: [f32; 4]) -> Vec3 {
    Vec3::new(v[0], v[1], v[2])
}

/// A WGSL `vec3<f32>` member.
#[inline(always)]
pub fn v3(v: [f32; 3]) -> Vec3 {
    Vec3::from_array(v)
}

/// The ray of pixel `i` of a distortion-free pinhole camera `width` px wide at `origin`, as
/// `pinhole_ray` in `shaders/types.wgsl`: intrinsics `f` = (fx, fy, cx, cy), optical axes
/// `axes` (right, down, forward; world, w unused).
#[inline]
pub fn pinhole_ray(i: u32, width: u32, f: [f32; 4], origin: [f32; 4], axes: [[f32; 4]; 3]) -> GpuRay {
    let x = ((i % width) as f32 + 0.5 - f[2]) / f[0];
    let y = ((i / width) as f32 + 0.5 - f[3]) / f[1];
    let d = normalize(xyz(axes[0]) * x + xyz(axes[1]) * y + xyz(axes[2]));
    GpuRay::new([origin[0], origin[1], origin[2]], d.to_array(), 0.0, f32::INFINITY)
}

/// `x`, or 0 when |x| is below the smallest normal float, as `flush_subnormal` in
/// `shaders/types.wgsl` (a device may flush subnormals; both paths do).
#[inline(always)]
pub fn flush_subnormal(x: f32) -> f32 {
    if x.abs() < f32::MIN_POSITIVE {
        0.0
    } else {
        x
    }
}

/// WGSL's `normalize` (v / |v|).
#[inline(always)]
pub fn normalize(v: Vec3) -> Vec3 {
    v / v.length()
}
