//! Acceleration structures: the obvhs BVH build and its packed GPU byte layout.

pub mod bvh;
pub mod pack;
pub mod sah;

pub use bvh::{Accel, BuildStats};
