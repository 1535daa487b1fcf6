//! Lidar: pulsed time-of-flight and phase-shift (AMCW) scanners, planar and multi-beam, with
//! radiometry, beam divergence (mixed measurements), multiple returns, glass and motion
//! distortion. Rays are made, echoes accumulated and returns formed by three passes
//! (`src/sensor/lidar/lidar.wgsl` and its twin `sensor::lidar::twin`: pipelines `rangesim.lidar.rays`,
//! `rangesim.lidar.accumulate`, `rangesim.lidar.returns`); the traversal is the shared cast stage.
//!
//! | key | unit | default | allowed | meaning |
//! |---|---|---|---|---|
//! | `preset` | – | none | `sick_lms200` (cm mode), `sick_lms200_mm`, `hokuyo_utm30lx`, `vlp16`, `hdl64e` | a scanner whose values are the defaults of the keys below |
//! | `pattern` | – | `rotating`; `planar` (sick_lms200, sick_lms200_mm, hokuyo_utm30lx) | `planar`, `rotating`, or a CSV file of `azimuth_deg, elevation_deg, time_s` | where the beams go (a file's path relative to the scene file) |
//! | `fov_deg` | ° | 180; 270 (hokuyo_utm30lx) | > 0 and ≤ 360 | planar only: the field of view swept |
//! | `step_deg` | ° | 0.5 (planar), 0.2 (rotating); 0.25 (hokuyo_utm30lx), 0.17578125 (hdl64e) | > 0 | azimuth step (not with a CSV pattern); at most 1 000 000 steps over `fov_deg` (planar) or 360° (rotating), at most 16 777 216 beams per scan |
//! | `rate_hz` | Hz | 10; 75 (sick_lms200, sick_lms200_mm), 40 (hokuyo_utm30lx) | 0.001 to 10000 | scans (turns) per second |
//! | `elevations_deg` | ° | `[0]`; 16 lasers −15…+15 (vlp16), 64 lasers +2…−24.9 (hdl64e) | 1 to 256 numbers, each -90 to 90 | rotating only: the lasers' elevations, in firing order |
//! | `firing_offsets_s` | s | 0 each; the preset's (vlp16, hdl64e) | 1 to 256 numbers, each 0 to 1 | rotating only: each laser's firing time within a column, < 1; one per laser of `elevations_deg` |
//! | `min_range_m` | m | 0.1; 0.4 (vlp16), 0.9 (hdl64e) | 0 to 100000 | nearer returns read −inf |
//! | `max_range_m` | m | 100; 81.9 (sick_lms200), 8.18 (sick_lms200_mm), 30 (hokuyo_utm30lx), 120 (hdl64e) | 0.001 to 100000 | farther returns read +inf; > `min_range_m` |
//! | `range_resolution_m` | m | 0.001; 0.01 (sick_lms200), 0.002 (vlp16, hdl64e) | 0 to 10 | range quantum (0 = no quantisation) |
//! | `range_noise_m` | m | 0.01; 0.005 (sick_lms200, sick_lms200_mm), 0.015 (vlp16) | 0 to 10 | Gaussian range noise σ (pulsed) |
//! | `ranging` | – | `pulsed` | `pulsed`, `phase` | pulsed time of flight or phase shift (AMCW) |
//! | `returns` | – | `strongest` | `first`, `strongest`, `last`, `dual` | the echoes reported; `dual` (strongest and last) needs `ranging = "pulsed"` |
//! | `min_separation_m` | m | 0.75 | 0 to 1000 | echoes closer than this merge (pulsed) |
//! | `modulation_hz` | Hz | 1e7 | 1 to 1e10 | modulation frequency (phase): ambiguity range c/(2f) |
//! | `modulation2_hz` | Hz | none | 1 to 1e10 | second modulation frequency, for unwrapping (phase) |
//! | `phase_noise_rad` | rad | 0.01 | 0 to 10 | phase σ at the detection threshold, ∝ 1/√amplitude (phase) |
//! | `divergence_mrad` | mrad | 3; 4.4 (sick_lms200, sick_lms200_mm), 2 (hdl64e) | 0 to 100 | full angle of the beam's footprint |
//! | `subrays` | – | 1 | 1 to 32 | sub-rays per beam; beams × sub-rays ≤ 16 777 216 per scan |
//! | `layers` | – | 2 | 1 to 3 | surfaces per sub-ray (continuation through glass) |
//! | `detection_threshold` | – | 0.1/(0.4·`max_range_m`)² | 1e-30 to 1000000 | least return amplitude |
//! | `extinction_per_m` | 1/m | 0 | 0 to 10 | extinction α: two-way loss exp(−2αr) |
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
//! (fields x y z intensity ring time return label instance vx vy vz radial_velocity), KITTI
//! `.bin` (x y z intensity) and SemanticKITTI `.label` (class | instance << 16 a point).
//!
//! Each return carries the truth of the surface it came from: the triangle of its strongest
//! echo (merged echoes and a phase-shift lidar's phasor sum of several surfaces take the
//! strongest part's) gives its class and instance, and the velocity of that surface point (at
//! its true range along the beam, before noise, quantisation or wrapping) relative to the
//! sensor, in the sensor frame at the firing time, follows from the rig's motion
//! (`sensor::shared::truth`); `radial_velocity` is its part along the beam, positive receding.

mod config;
pub mod layout;
mod pattern;
mod sensor;
pub mod twin;

pub use config::{LidarConfig, LidarKeys, PatternSpec, Ranging, Returns};
pub use pattern::Pattern;
pub use sensor::{Lidar, Scan};

/// The scene file's `kind = "lidar"`.
pub const KIND: crate::sensor::plugin::Kind = crate::sensor::plugin::Kind {
    name: "lidar",
    parse: |table, ctx| Ok(Box::new(LidarConfig::parse(table, ctx)?)),
    keys: &LidarKeys::TABLE,
    shaders: &[&layout::SHADER],
};
