//! In-air ultrasonic sonar: single transducers and rings, with a physical echo model. Each
//! ping is sampled by rays over the transducer's beam pattern (weighted by D²); at every hit
//! the energy scattered back toward each receiver follows a lobe around the mirror direction
//! whose width is the material's acoustic roughness, so smooth walls return echoes only near
//! normal incidence and otherwise reflect the ping on (specular error); a wall tilted inside the
//! cone reports its nearest point (foreshortening); any path from emitter i that reaches
//! receiver j inside j's listening window lands in j's echo (crosstalk). Passes in
//! `shaders/sonar.wgsl` (`rangesim.sonar.*`), casts through the shared stage.
//!
//! | key | unit | default (`polaroid6500`) | allowed |
//! |---|---|---|---|
//! | `preset` | – | `polaroid6500` | `polaroid6500`, `maxbotix_mb1000`, `generic` |
//! | `frequency_hz` | Hz | 49 400 | 1 000..1 000 000 |
//! | `beam` | – | `piston` | `piston` (2·J1(ka sin θ)/(ka sin θ), side lobes included) or `lobe` (cos² main lobe) |
//! | `radius_m` | m | 0.0192 | piston radius, 0.1 mm..0.5 m |
//! | `half_angle_deg` | ° | 30 | lobe: first null, 1..90 |
//! | `temperature_c` | °C | 20 | −50..60: c = 331.3 + 0.606·T m/s |
//! | `blanking_s` | s | 2.38 ms | ≥ 0: dead zone c·blanking/2 (0.41 m) |
//! | `dead_zone_m` | m | from `blanking_s` | ≥ 0 (instead of `blanking_s`) |
//! | `max_range_m` | m | 10.7 | > dead zone, ≤ 100 |
//! | `resolution_m` | m | 0.01 | time-bin width, 0.1 mm..1 m |
//! | `rays` | – | 4096 | rays per emitter per ping, 1..65 536 |
//! | `max_bounces` | – | 3 | surfaces a ray meets, 1..8 |
//! | `threshold` | – | 0.05·10^(−α·2R/10)/(2R)² | > 0: echo energy that triggers a reading |
//! | `absorption_db_per_m` | dB/m | 1.6 at 49.4 kHz (∝ f) | ≥ 0 |
//! | `average3` | – | false | average the current and last two readings |
//! | `ring` | – | none | `{ count = N, radius_m, height_m, start_deg }`: N transducers facing outward |
//! | `array` | – | none | `[{ translation, rotation_deg }, …]`: transducers at explicit poses (x = axis) |
//! | `firing` | – | `simultaneous` | `simultaneous` or `groups` |
//! | `groups`, `group_delay_s` | –, s | N, 0.05 | transducer i fires at (i mod groups)·delay |
//!
//! Energy units: a ray carries its share of the ping (Σ = 1 per emitter); an echo is
//! ρ·lobe(ψ)·D_rx²·10^(−α·L/10)/L² for path length L. Readings are the first bin whose energy
//! reaches the threshold after the dead zone, quantised down to the bin; none → +inf.
//! Files per frame: `ranges.json`, `ranges.csv` (angle, reading, filtered reading, true axis
//! distance, echo count per transducer), `range.exr` (1 × N readings), `echo.exr`
//! (transducers × bins) with an `echo.png` preview, and `polar.png`, a top-down view of the
//! scene cut at the ring's height with every cone and reading drawn on it.

mod config;
pub mod layout;
mod ping;
pub mod twin;

pub use crate::sensor::shared::transducers::Ring;
pub use config::{bessel_j1, speed_of_sound, Beam, Firing, SonarConfig};
pub use ping::{Ping, Sonar};

/// The scene file's `kind = "sonar"`.
pub const KIND: crate::sensor::plugin::Kind = crate::sensor::plugin::Kind {
    name: "sonar",
    parse: |table, ctx| Ok(Box::new(SonarConfig::parse(table, ctx)?)),
    keys: &crate::keys::table::KeyTable { name: "TODO", keys: &[], groups: &[] },
    shaders: &[&layout::SHADER],
};
