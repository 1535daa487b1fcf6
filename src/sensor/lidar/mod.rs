//! Lidar: pulsed time-of-flight and phase-shift (AMCW) scanners, planar and multi-beam, with
//! radiometry, beam divergence (mixed measurements), multiple returns, glass and motion
//! distortion. Rays are made, echoes accumulated and returns formed by three passes
//! (`shaders/lidar.wgsl` and its twin `cpu::shaders::lidar`: pipelines `rangesim.lidar.rays`,
//! `rangesim.lidar.accumulate`, `rangesim.lidar.returns`); the traversal is the shared cast stage.
//!
//! | key | unit | default | allowed |
//! |---|---|---|---|
//! | `preset` | – | none | `sick_lms200` (cm mode), `sick_lms200_mm`, `hokuyo_utm30lx`, `vlp16`, `hdl64e` |
//! | `pattern` | – | `rotating` (or the preset's) | `planar`, `rotating`, or a CSV file of `azimuth_deg, elevation_deg, time_s` |
//! | `fov_deg` | ° | 180 | planar: 0 < fov ≤ 360 |
//! | `step_deg` | ° | 0.5 (planar), 0.2 (rotating) | > 0 |
//! | `rate_hz` | Hz | 10 | > 0 (turns per second) |
//! | `elevations_deg` | ° | `[0]` | rotating: 1..256 lasers within ±90, in firing order |
//! | `firing_offsets_s` | s | 0 each | rotating: one per laser, time within a column |
//! | `min_range_m`, `max_range_m` | m | 0.1, 100 | 0 ≤ min < max |
//! | `range_resolution_m` | m | 0.001 | ≥ 0 (0 = no quantisation) |
//! | `range_noise_m` | m | 0.01 | ≥ 0 (Gaussian σ, pulsed) |
//! | `ranging` | – | `pulsed` | `pulsed`, `phase` |
//! | `returns` | – | `strongest` | `first`, `strongest`, `last`, `dual` (strongest and last; pulsed only) |
//! | `min_separation_m` | m | 0.75 | ≥ 0: echoes closer than this merge (pulsed) |
//! | `modulation_hz` | Hz | 10 MHz | > 0 (phase): ambiguity range c/(2f) |
//! | `modulation2_hz` | Hz | none | > 0 (phase): second frequency for unwrapping |
//! | `phase_noise_rad` | rad | 0.01 | ≥ 0: σ at the detection threshold, ∝ 1/√amplitude |
//! | `divergence_mrad` | mrad | 3 | 0..100 (full angle of the footprint) |
//! | `subrays` | – | 1 | 1..32 per beam |
//! | `layers` | – | 2 | 1..3 surfaces per sub-ray (continuation through glass) |
//! | `detection_threshold` | – | 0.1/(0.4·max_range)² | > 0 (return amplitude) |
//! | `extinction_per_m` | 1/m | 0 | ≥ 0 (two-way loss exp(−2αr)) |
//!
//! Amplitude of a return: ρ·((1 − s)·cos θ + s·max(cos 2θ, 0)^n)/r² × exp(−2αr) × T² for each
//! transmissive surface passed (ρ reflectivity, s specularity, n specular exponent, T
//! transmission). The default threshold makes a 10 % target visible to 40 % of the maximum
//! range, as datasheets quote (HDL-64E: 120 m at 80 %, 50 m at 10 %).
//!
//! Rotating heads turn counter-clockwise seen from above (azimuth grows from x toward y);
//! each beam points where the head is at its own firing time, from the rig pose at that time.
//! Rings are numbered by elevation, lowest first; range images put the highest ring on top.
//! Files per frame: `range.exr` and `intensity.exr` (rings × columns; `range2`/`intensity2`
//! with dual returns), `range.png` (preview), `intensity.png` (16-bit, scaled to the frame's
//! brightest return), and the points in the sensor frame at firing time as `.ply`, `.pcd`
//! (fields x y z intensity ring time return) and KITTI `.bin` (x y z intensity).

mod config;
pub mod layout;
mod pattern;
mod sensor;
pub mod twin;

pub use config::{LidarConfig, PatternSpec, Ranging, Returns};
pub use pattern::Pattern;
pub use sensor::{Lidar, Scan};

/// The scene file's `kind = "lidar"`.
pub const KIND: crate::sensor::plugin::Kind = crate::sensor::plugin::Kind {
    name: "lidar",
    parse: |table, ctx| Ok(Box::new(LidarConfig::parse(table, ctx)?)),
    keys: &crate::keys::table::KeyTable { name: "TODO", keys: &[], groups: &[] },
    shaders: &[&layout::SHADER],
};
