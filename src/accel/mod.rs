//! Acceleration structures: the obvhs BVH build, its packed GPU byte layout, and the
//! two-level form of scenes with moving objects.

pub mod bvh;
pub mod instances;
pub mod pack;
pub mod sah;

pub use bvh::{Accel, BuildStats};
