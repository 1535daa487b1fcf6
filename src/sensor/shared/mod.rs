//! What several sensors use, and no sensor-specific code: pinhole intrinsics, the projector's
//! casts and pattern, block matching, the transducer ring, the surface texture, physical
//! constants, the ground truth of a reading (labels, velocities), and the helpers every twin
//! uses.

pub mod block_match;
pub mod math;
pub mod physics;
pub mod pinhole;
pub mod projector;
pub mod texture;
pub mod transducers;
pub mod truth;
pub mod twin;
