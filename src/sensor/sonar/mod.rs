//! In-air ultrasonic sonar: single transducers and rings, with a physical echo model. Each
//! ping is sampled by rays over the transducer's beam pattern (weighted by D²); at every hit
//! the energy scattered back toward each receiver follows a lobe around the mirror direction
//! whose width is the material's acoustic roughness, so smooth walls return echoes only near
//! normal incidence and otherwise reflect the ping on (specular error); a wall tilted inside the
//! cone reports its nearest point (foreshortening); any path from emitter i that reaches
//! receiver j inside j's listening window lands in j's echo (crosstalk). Passes in
//! `src/sensor/sonar/sonar.wgsl` (`rangesim.sonar.*`), casts through the shared stage.
//!
//! | key | unit | default | allowed | meaning |
//! |---|---|---|---|---|
//! | `preset` | – | `polaroid6500` | `polaroid6500`, `maxbotix_mb1000`, `generic` | the transducer whose values are the defaults |
//! | `frequency_hz` | Hz | 49 400 (polaroid6500) | 1000 to 1000000 | carrier frequency; sets `absorption_db_per_m` ∝ f unless that is given |
//! | `beam` | – | `piston` (polaroid6500) | `piston`, `lobe` | beam pattern: `piston` 2·J1(ka sin θ)/(ka sin θ), side lobes included; `lobe` cos² main lobe |
//! | `radius_m` | m | 0.0192 | 0.0001 to 0.5 | piston radius a (`beam = "piston"`) |
//! | `half_angle_deg` | ° | 12.7 (polaroid6500) | 1 to 90 | the lobe's first null (`beam = "lobe"`) |
//! | `temperature_c` | °C | 20 | -50 to 60 | air temperature: c = 331.3 + 0.606·T m/s |
//! | `blanking_s` | s | 0.00238 (polaroid6500) | 0 to 1 | receiver blanking: dead zone c·blanking/2 (not with `dead_zone_m`) |
//! | `dead_zone_m` | m | from `blanking_s` (0.409, polaroid6500) | 0 to 100 | no reading nearer (not with `blanking_s`) |
//! | `max_range_m` | m | 10.7 (polaroid6500) | 0.01 to 100 | farthest reading; > the dead zone |
//! | `resolution_m` | m | 0.01 (polaroid6500) | 0.0001 to 1 | time-bin width; `max_range_m` / `resolution_m` ≤ 65 536 bins |
//! | `rays` | – | 4096 | 1 to 65536 | rays per emitter per ping; transducers × rays ≤ 4 194 304 |
//! | `max_bounces` | – | 3 | 1 to 8 | surfaces a ray meets |
//! | `threshold` | – | 0.05·10^(−α·2R/10)/(2R)² | > 0 | echo energy that triggers a reading (R = `max_range_m`, α = `absorption_db_per_m`) |
//! | `absorption_db_per_m` | dB/m | 1.6 at 49.4 kHz (∝ `frequency_hz`) | 0 to 100 | air absorption α |
//! | `average3` | – | false | `true`, `false` | report the mean of the current and last two readings |
//! | `firing` | – | `simultaneous` | `simultaneous`, `groups` | `simultaneous`: all transducers at once; `groups`: transducer i fires at (i mod `groups`)·`group_delay_s` |
//! | `groups` | – | transducers | 1 to 256 | firing groups, ≤ the transducers (`firing = "groups"` only) |
//! | `group_delay_s` | s | 0.05 | 0 to 10 | delay between groups |
//! | `ring` | – | none | a table of ring keys: `count`, `radius_m`, `height_m`, `start_deg` | transducers evenly spaced on a circle, facing outward (not with `array`; with neither, one at the mount) |
//! | `array` | – | none | tables of pose keys: `translation`, `rotation_deg`, `rotation` | 1 to 256 transducers at explicit poses in the sensor frame, x along the beam (not with `ring`) |
//!
//! The defaults are `polaroid6500`'s; `maxbotix_mb1000` has 42 kHz, a 35° `lobe`, a 0.15 m
//! dead zone, 6.45 m and 0.0254 m bins, `generic` 40 kHz, a 30° `lobe`, a 0.3 m dead zone and
//! 5 m; both absorb 1.6 dB/m × f / 49.4 kHz. The `ring` and `array` keys place the transducers
//! (their own keys in [`crate::sensor::shared::transducers`]).
//!
//! Energy units: a ray carries its share of the ping (Σ = 1 per emitter); an echo is
//! ρ·lobe(ψ)·D_rx²·10^(−α·L/10)/L² for path length L. Readings are the first bin whose energy
//! reaches the threshold after the dead zone, quantised down to the bin; none → +inf. A
//! reading names the surface it came from: the class and instance of its bin's strongest echo
//! (kept per bin beside the envelope: each echo's energy in eighths of an octave above its
//! surface's label id, by an atomic maximum; ties go to the larger id).
//! Files per frame: `ranges.json`, `ranges.csv` (angle, reading, filtered reading, true axis
//! distance, echo count, class and instance per transducer), `range.exr` (1 × N readings), `echo.exr`
//! (transducers × bins) with an `echo.png` preview, and `polar.png`, a top-down view of the
//! scene cut at the ring's height with every cone and reading drawn on it.

mod config;
pub mod layout;
mod ping;
pub mod twin;

pub use crate::sensor::shared::transducers::Ring;
pub use config::{speed_of_sound, Beam, Firing, SonarConfig, SonarKeys};
pub use ping::{Ping, Sonar};

/// The scene file's `kind = "sonar"`.
pub const KIND: crate::sensor::plugin::Kind = crate::sensor::plugin::Kind {
    name: "sonar",
    parse: |table, ctx| Ok(Box::new(SonarConfig::parse(table, ctx)?)),
    keys: &SonarKeys::TABLE,
    shaders: &[&layout::SHADER],
};
