//! The GPU side: adapter and device ([`context`]), shader composition ([`shaders`]), the
//! mirrored structs ([`layout`]) and the one ray-cast core ([`raycast`]).

pub mod context;
pub mod raycast;
pub mod shaders;

pub use context::Gpu;
