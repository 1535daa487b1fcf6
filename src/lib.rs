//! rangesim: a GPU-accelerated range-sensor simulator.
//!
//! Scenes (glTF/OBJ) become one world-space triangle soup ([`scene`]), an obvhs BVH packed for
//! the GPU ([`accel`]), and one ray-cast core ([`gpu::raycast`], with a native CPU backend
//! behind the same seam in [`cast`]). Sensors ([`sensor`]) make rays, cast them through the
//! core and turn hits into measurements; [`output`] writes what they produce.

pub mod accel;
pub mod bag;
pub mod bench;
pub mod cast;
pub mod config;
pub mod cpu;
pub mod engine;
pub mod error;
pub mod fit;
pub mod gpu;
pub mod heap;
pub mod keys;
pub mod layout;
pub mod matching;
pub mod merge;
pub mod objects;
pub mod output;
pub mod pose;
pub mod product;
pub mod profile;
pub mod rays;
pub mod render;
pub mod rig;
pub mod scene;
pub mod schema;
pub mod sensor;
pub mod serve;
pub mod shard;

pub use error::{Error, Result};
