// Physical constants of the passes. Rust twin: sensor::shared::physics (a test pins the two).

// Speed of light in vacuum, m/s.
const SPEED_OF_LIGHT: f32 = 299792458.0;
