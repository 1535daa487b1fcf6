//! Lidar point clouds: binary PLY, binary PCD (v0.7), KITTI velodyne `.bin` and SemanticKITTI
//! `.label`, with decoders.
//!
//! PLY and PCD share one packed little-endian record of 43 bytes, laid out as follows:
//!
//! | field             | type | bytes | unit                                                    |
//! |-------------------|------|-------|---------------------------------------------------------|
//! | `x` `y` `z`       | f32  | 3 × 4 | m, sensor frame (x forward, y left, z up)               |
//! | `intensity`       | f32  | 4     | dimensionless                                           |
//! | `ring`            | u16  | 2     | laser index by elevation, lowest first                  |
//! | `time`            | f32  | 4     | s, firing offset within the scan                        |
//! | `return`          | u8   | 1     | return index, 0 = first                                 |
//! | `label`           | u16  | 2     | semantic class id (the manifest's `classes`), 0 none    |
//! | `instance`        | u16  | 2     | instance id (1 + the scene entry's index), 0 none       |
//! | `vx` `vy` `vz`    | f32  | 3 × 4 | m/s, the surface point's velocity relative to the sensor, sensor frame |
//! | `radial_velocity` | f32  | 4     | m/s, that velocity along the beam, positive receding    |
//!
//! KITTI files hold `x y z intensity` as four f32 (16 bytes a point) and nothing else; the
//! SemanticKITTI `.label` beside each holds one little-endian u32 per point in the same order,
//! the class in the low 16 bits and the instance in the high 16 (as `semantic-kitti-api` reads
//! it: `label & 0xFFFF`, `label >> 16`).
//!
//! Encoders write values as given (NaN and ±Inf included; the caller filters) and an empty cloud
//! is a valid file with zero points. Decoders follow the file's header (property or field order
//! and types), so they read clouds from other tools too: fields other than the thirteen above are
//! skipped, `x`, `y`, `z` are required, the other fields default to 0 when missing. `path` only
//! names the file in errors.
//!
//! [`write`] holds the encoders, [`read`] the decoders, [`point`] what they share.

pub mod point;
pub mod read;
pub mod write;

pub use point::{numpy_dtype, Point, KITTI_BYTES, RECORD_BYTES};
pub use read::{decode_kitti, decode_labels, decode_pcd, decode_ply};
pub use write::{encode, encode_kitti, encode_labels, encode_pcd, encode_ply, records};
