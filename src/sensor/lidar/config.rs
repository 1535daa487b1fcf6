//! The lidar's configuration: its keys, presets and their checks.

use serde::Deserialize;

use super::pattern::{self, Pattern};
use crate::error::Result;
use crate::keys::table::{above, greater, int, key_table, num, numbers, Allowed};
use crate::keys::Ctx;

/// How range is measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Ranging {
    /// Pulsed time of flight: t = 2d/c.
    Pulsed,
    /// Amplitude-modulated continuous wave: φ = 4πfd/c mod 2π.
    Phase,
}

impl crate::keys::table::KeyValue for Ranging {}

/// Which returns a pulsed sensor reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Returns {
    /// The nearest echo.
    First,
    /// The strongest echo.
    Strongest,
    /// The farthest echo.
    Last,
    /// The strongest and the last (the second strongest when they coincide).
    Dual,
}

impl crate::keys::table::KeyValue for Returns {}

key_table! {
    /// The lidar's keys (`kind = "lidar"`).
    pub struct LidarKeys("lidar") {
        preset: String, "–", "none",
            Allowed::Text("`sick_lms200` (cm mode), `sick_lms200_mm`, `hokuyo_utm30lx`, `vlp16`, `hdl64e`"),
            "a scanner whose values are the defaults of the keys below";
        pattern: String, "–", "`rotating`; `planar` (sick_lms200, sick_lms200_mm, hokuyo_utm30lx)",
            Allowed::Text("`planar`, `rotating`, or a CSV file of `azimuth_deg, elevation_deg, time_s`"),
            "where the beams go (a file's path relative to the scene file)";
        fov_deg: f64, "°", "180; 270 (hokuyo_utm30lx)", above(0.0, 360.0), "planar only: the field of view swept";
        step_deg: f64, "°", "0.5 (planar), 0.2 (rotating); 0.25 (hokuyo_utm30lx), 0.17578125 (hdl64e)", greater(0.0),
            "azimuth step (not with a CSV pattern); at most 1 000 000 steps over `fov_deg` (planar) or 360° \
             (rotating), at most 16 777 216 beams per scan";
        rate_hz: f64, "Hz", "10; 75 (sick_lms200, sick_lms200_mm), 40 (hokuyo_utm30lx)", num(1e-3, 1e4),
            "scans (turns) per second";
        elevations_deg: Vec<f64>, "°", "`[0]`; 16 lasers −15…+15 (vlp16), 64 lasers +2…−24.9 (hdl64e)",
            numbers(-90.0, 90.0, 1, 256), "rotating only: the lasers' elevations, in firing order";
        firing_offsets_s: Vec<f64>, "s", "0 each; the preset's (vlp16, hdl64e)", numbers(0.0, 1.0, 1, 256),
            "rotating only: each laser's firing time within a column, < 1; one per laser of `elevations_deg`";
        min_range_m: f64, "m", "0.1; 0.4 (vlp16), 0.9 (hdl64e)", num(0.0, 1e5), "nearer returns read −inf";
        max_range_m: f64, "m", "100; 81.9 (sick_lms200), 8.18 (sick_lms200_mm), 30 (hokuyo_utm30lx), 120 (hdl64e)",
            num(1e-3, 1e5), "farther returns read +inf; > `min_range_m`";
        range_resolution_m: f64, "m", "0.001; 0.01 (sick_lms200), 0.002 (vlp16, hdl64e)", num(0.0, 10.0),
            "range quantum (0 = no quantisation)";
        range_noise_m: f64, "m", "0.01; 0.005 (sick_lms200, sick_lms200_mm), 0.015 (vlp16)", num(0.0, 10.0),
            "Gaussian range noise σ (pulsed)";
        ranging: Ranging, "–", "`pulsed`", Allowed::Choice(&["pulsed", "phase"]),
            "pulsed time of flight or phase shift (AMCW)";
        returns: Returns, "–", "`strongest`", Allowed::Choice(&["first", "strongest", "last", "dual"]),
            "the echoes reported; `dual` (strongest and last) needs `ranging = \"pulsed\"`";
        min_separation_m: f64, "m", "0.75", num(0.0, 1e3), "echoes closer than this merge (pulsed)";
        modulation_hz: f64, "Hz", "1e7", num(1.0, 1e10), "modulation frequency (phase): ambiguity range c/(2f)";
        modulation2_hz: f64, "Hz", "none", num(1.0, 1e10), "second modulation frequency, for unwrapping (phase)";
        phase_noise_rad: f64, "rad", "0.01", num(0.0, 10.0),
            "phase σ at the detection threshold, ∝ 1/√amplitude (phase)";
        divergence_mrad: f64, "mrad", "3; 4.4 (sick_lms200, sick_lms200_mm), 2 (hdl64e)", num(0.0, 100.0),
            "full angle of the beam's footprint";
        subrays: u32, "–", "1", int(1, 32), "sub-rays per beam; beams × sub-rays ≤ 16 777 216 per scan";
        layers: u32, "–", "2", int(1, 3), "surfaces per sub-ray (continuation through glass)";
        detection_threshold: f64, "–", "0.1/(0.4·`max_range_m`)²", num(1e-30, 1e6), "least return amplitude";
        extinction_per_m: f64, "1/m", "0", num(0.0, 10.0), "extinction α: two-way loss exp(−2αr)";
    }
}

/// Where the beams go.
#[derive(Debug, Clone, PartialEq)]
pub enum PatternSpec {
    /// One beam sweeping `fov_deg`.
    Planar {
        /// Field of view, °.
        fov_deg: f64,
        /// Azimuth step, °.
        step_deg: f64,
    },
    /// A spinning head of lasers.
    Rotating {
        /// Laser elevations in firing order, °.
        elevations_deg: Vec<f64>,
        /// Firing time of each laser within a column, s.
        offsets_s: Vec<f64>,
        /// Azimuth step between columns, °.
        step_deg: f64,
    },
    /// Beams read from a CSV file.
    Custom {
        /// The file.
        path: std::path::PathBuf,
        /// Its beams.
        pattern: Pattern,
    },
}

/// Validated lidar parameters (see the module doc for units and ranges).
#[derive(Debug, Clone, PartialEq)]
pub struct LidarConfig {
    /// Preset name, if any.
    pub preset: Option<String>,
    /// Scan pattern.
    pub pattern: PatternSpec,
    /// Turns (scans) per second, Hz.
    pub rate_hz: f64,
    /// Minimum range, m.
    pub min_range_m: f64,
    /// Maximum range, m.
    pub max_range_m: f64,
    /// Range quantum, m.
    pub range_resolution_m: f64,
    /// Gaussian range noise σ, m.
    pub range_noise_m: f64,
    /// Ranging principle.
    pub ranging: Ranging,
    /// Reported returns.
    pub returns: Returns,
    /// Echo merge distance, m.
    pub min_separation_m: f64,
    /// Modulation frequency, Hz.
    pub modulation_hz: f64,
    /// Second modulation frequency, Hz.
    pub modulation2_hz: Option<f64>,
    /// Phase noise σ at threshold, rad.
    pub phase_noise_rad: f64,
    /// Full divergence, mrad.
    pub divergence_mrad: f64,
    /// Sub-rays per beam.
    pub subrays: u32,
    /// Surfaces per sub-ray.
    pub layers: u32,
    /// Detection threshold (amplitude); `None` = the default for `max_range_m`.
    pub detection_threshold: Option<f64>,
    /// Extinction, 1/m.
    pub extinction_per_m: f64,
}

/// VLP-16 firing order (elevations, °).
const VLP16_ORDER: [f64; 16] = [-15., 1., -13., 3., -11., 5., -9., 7., -7., 9., -5., 11., -3., 13., -1., 15.];

impl LidarConfig {
    /// A scanner with `pattern` turning at `rate_hz` up to `max_range_m`, other values default.
    pub fn new(pattern: PatternSpec, rate_hz: f64, max_range_m: f64) -> LidarConfig {
        LidarConfig {
            preset: None,
            pattern,
            rate_hz,
            min_range_m: 0.1,
            max_range_m,
            range_resolution_m: 0.001,
            range_noise_m: 0.01,
            ranging: Ranging::Pulsed,
            returns: Returns::Strongest,
            min_separation_m: 0.75,
            modulation_hz: 10e6,
            modulation2_hz: None,
            phase_noise_rad: 0.01,
            divergence_mrad: 3.0,
            subrays: 1,
            layers: 2,
            detection_threshold: None,
            extinction_per_m: 0.0,
        }
    }

    /// SICK LMS 200 in cm mode: 180°, 0.5°, 75 Hz, 81.9 m, 10 mm resolution.
    pub fn sick_lms200() -> LidarConfig {
        let mut c = Self::new(PatternSpec::Planar { fov_deg: 180.0, step_deg: 0.5 }, 75.0, 81.9);
        c.preset = Some("sick_lms200".into());
        c.range_resolution_m = 0.01;
        c.range_noise_m = 0.005;
        c.divergence_mrad = 4.4;
        c
    }

    /// SICK LMS 200 in mm mode: 8.18 m, 1 mm resolution.
    pub fn sick_lms200_mm() -> LidarConfig {
        let mut c = Self::sick_lms200();
        c.preset = Some("sick_lms200_mm".into());
        c.max_range_m = 8.18;
        c.range_resolution_m = 0.001;
        c
    }

    /// Hokuyo UTM-30LX: 270°, 0.25°, 40 Hz, 0.1–30 m.
    pub fn hokuyo_utm30lx() -> LidarConfig {
        let mut c = Self::new(PatternSpec::Planar { fov_deg: 270.0, step_deg: 0.25 }, 40.0, 30.0);
        c.preset = Some("hokuyo_utm30lx".into());
        c
    }

    /// Velodyne VLP-16: 16 lasers −15°…+15° fired 2.304 µs apart in device order, 0.2° at
    /// 10 Hz, 100 m, ±3 cm (σ = 1.5 cm).
    pub fn vlp16() -> LidarConfig {
        let offsets = (0..16).map(|i| i as f64 * 2.304e-6).collect();
        let pattern = PatternSpec::Rotating { elevations_deg: VLP16_ORDER.to_vec(), offsets_s: offsets, step_deg: 0.2 };
        let mut c = Self::new(pattern, 10.0, 100.0);
        c.preset = Some("vlp16".into());
        c.min_range_m = 0.4;
        c.range_resolution_m = 0.002;
        c.range_noise_m = 0.015;
        c
    }

    /// Velodyne HDL-64E: 64 lasers from +2° to −24.9° (upper block at 1/3°, lower block to
    /// −24.9°), upper and lower lasers fired in pairs, 2048 columns at 10 Hz (1.31 M points/s),
    /// 120 m.
    pub fn hdl64e() -> LidarConfig {
        let column_s = 1.0 / (10.0 * 2048.0);
        let mut el = Vec::with_capacity(64);
        let mut off = Vec::with_capacity(64);
        for i in 0..32 {
            el.push(2.0 - i as f64 / 3.0);
            off.push(i as f64 * column_s / 32.0);
            el.push(-8.83 - i as f64 * (24.9 - 8.83) / 31.0);
            off.push(i as f64 * column_s / 32.0);
        }
        let pattern = PatternSpec::Rotating { elevations_deg: el, offsets_s: off, step_deg: 360.0 / 2048.0 };
        let mut c = Self::new(pattern, 10.0, 120.0);
        c.preset = Some("hdl64e".into());
        c.min_range_m = 0.9;
        c.range_resolution_m = 0.002;
        c.range_noise_m = 0.01;
        c.divergence_mrad = 2.0;
        c
    }

    /// The preset called `name`.
    pub fn preset(name: &str) -> Option<LidarConfig> {
        Some(match name {
            "sick_lms200" => Self::sick_lms200(),
            "sick_lms200_mm" => Self::sick_lms200_mm(),
            "hokuyo_utm30lx" => Self::hokuyo_utm30lx(),
            "vlp16" => Self::vlp16(),
            "hdl64e" => Self::hdl64e(),
            _ => return None,
        })
    }

    /// The detection threshold in force.
    pub fn threshold(&self) -> f64 {
        self.detection_threshold.unwrap_or(0.1 / (0.4 * self.max_range_m).powi(2))
    }

    /// Beams per scan, without building the pattern.
    pub fn beam_count(&self) -> u64 {
        match &self.pattern {
            PatternSpec::Planar { fov_deg, step_deg } => (fov_deg / step_deg + 1e-6).floor() as u64 + 1,
            PatternSpec::Rotating { elevations_deg, step_deg, .. } => {
                (360.0 / step_deg).round().max(1.0) as u64 * elevations_deg.len() as u64
            }
            PatternSpec::Custom { pattern, .. } => pattern.beams.len() as u64,
        }
    }

    /// The beams of one scan.
    pub fn build_pattern(&self) -> Pattern {
        match &self.pattern {
            PatternSpec::Planar { fov_deg, step_deg } => pattern::planar(*fov_deg, *step_deg, self.rate_hz),
            PatternSpec::Rotating { elevations_deg, offsets_s, step_deg } => {
                pattern::rotating(elevations_deg, offsets_s, *step_deg, self.rate_hz)
            }
            PatternSpec::Custom { pattern, .. } => pattern.clone(),
        }
    }

    /// Parses and validates the lidar keys of a `[[sensor]]` table.
    pub fn parse(table: toml::Table, ctx: &Ctx) -> Result<LidarConfig> {
        let k = LidarKeys::read(table, ctx)?;
        let mut c = match &k.preset {
            Some(p) => Self::preset(p).ok_or_else(|| {
                ctx.err(
                    "preset",
                    format!(
                        "unknown preset {p:?}; expected sick_lms200, sick_lms200_mm, hokuyo_utm30lx, vlp16 or hdl64e"
                    ),
                )
            })?,
            None => Self::new(
                PatternSpec::Rotating { elevations_deg: vec![0.0], offsets_s: vec![0.0], step_deg: 0.2 },
                10.0,
                100.0,
            ),
        };
        c.pattern = parse_pattern(&k, &c.pattern, ctx)?;
        c.rate_hz = k.rate_hz.unwrap_or(c.rate_hz);
        c.min_range_m = k.min_range_m.unwrap_or(c.min_range_m);
        c.max_range_m = k.max_range_m.unwrap_or(c.max_range_m);
        if c.max_range_m <= c.min_range_m {
            return Err(ctx.err("max_range_m", format!("{} must be > min_range_m ({})", c.max_range_m, c.min_range_m)));
        }
        c.range_resolution_m = k.range_resolution_m.unwrap_or(c.range_resolution_m);
        c.range_noise_m = k.range_noise_m.unwrap_or(c.range_noise_m);
        c.min_separation_m = k.min_separation_m.unwrap_or(c.min_separation_m);
        c.modulation_hz = k.modulation_hz.unwrap_or(c.modulation_hz);
        c.modulation2_hz = k.modulation2_hz.or(c.modulation2_hz);
        c.phase_noise_rad = k.phase_noise_rad.unwrap_or(c.phase_noise_rad);
        c.divergence_mrad = k.divergence_mrad.unwrap_or(c.divergence_mrad);
        c.extinction_per_m = k.extinction_per_m.unwrap_or(c.extinction_per_m);
        c.detection_threshold = k.detection_threshold.or(c.detection_threshold);
        c.subrays = k.subrays.unwrap_or(c.subrays);
        c.layers = k.layers.unwrap_or(c.layers);
        c.ranging = k.ranging.unwrap_or(c.ranging);
        c.returns = k.returns.unwrap_or(c.returns);
        if c.ranging == Ranging::Phase && c.returns == Returns::Dual {
            return Err(ctx.err(
                "returns",
                "a phase-shift scanner measures one (mixed) range per beam: dual returns need ranging = \"pulsed\"",
            ));
        }
        let beams = c.beam_count();
        if beams > 1 << 24 {
            return Err(ctx.err("step_deg", format!("the pattern has {beams} beams; at most 16 777 216 per scan")));
        }
        if beams * c.subrays as u64 > 1 << 24 {
            return Err(ctx.err(
                "subrays",
                format!("{beams} beams × {} sub-rays is more than 16 777 216 rays per scan", c.subrays),
            ));
        }
        Ok(c)
    }
}

fn parse_pattern(k: &LidarKeys, preset: &PatternSpec, ctx: &Ctx) -> Result<PatternSpec> {
    let (def_fov, def_step, def_el, def_off) = match preset {
        PatternSpec::Planar { fov_deg, step_deg } => (*fov_deg, *step_deg, vec![0.0], vec![0.0]),
        PatternSpec::Rotating { elevations_deg, offsets_s, step_deg } => {
            (180.0, *step_deg, elevations_deg.clone(), offsets_s.clone())
        }
        PatternSpec::Custom { .. } => (180.0, 0.5, vec![0.0], vec![0.0]),
    };
    let kind = match (&k.pattern, preset) {
        (Some(p), _) => p.as_str(),
        (None, PatternSpec::Planar { .. }) => "planar",
        (None, _) => "rotating",
    };
    // Keys of another kind of pattern are mistakes, not silently ignored values.
    let given = |key: &str, set: bool| -> Result<()> {
        if set {
            Err(ctx.err(key, format!("does not apply to a {kind} pattern")))
        } else {
            Ok(())
        }
    };
    match kind {
        "planar" => {
            given("elevations_deg", k.elevations_deg.is_some())?;
            given("firing_offsets_s", k.firing_offsets_s.is_some())?;
        }
        "rotating" => given("fov_deg", k.fov_deg.is_some())?,
        _ => {
            given("fov_deg", k.fov_deg.is_some())?;
            given("step_deg", k.step_deg.is_some())?;
            given("elevations_deg", k.elevations_deg.is_some())?;
            given("firing_offsets_s", k.firing_offsets_s.is_some())?;
        }
    }
    let step = k.step_deg.unwrap_or(if kind == "planar" && !matches!(preset, PatternSpec::Planar { .. }) {
        0.5
    } else {
        def_step
    });
    match kind {
        "planar" => {
            let fov = k.fov_deg.unwrap_or(def_fov);
            check_step(ctx, step, fov)?;
            Ok(PatternSpec::Planar { fov_deg: fov, step_deg: step })
        }
        "rotating" => {
            let el = k.elevations_deg.clone().unwrap_or(def_el);
            let off = match &k.firing_offsets_s {
                Some(o) => o.clone(),
                None if k.elevations_deg.is_some() => vec![0.0; el.len()],
                None => def_off,
            };
            if off.len() != el.len() || off.iter().any(|t| *t >= 1.0) {
                return Err(
                    ctx.err("firing_offsets_s", format!("one offset per laser ({}), each ≥ 0 and < 1 s", el.len()))
                );
            }
            check_step(ctx, step, 360.0)?;
            Ok(PatternSpec::Rotating { elevations_deg: el, offsets_s: off, step_deg: step })
        }
        file => {
            let path = ctx.dir.join(file);
            let text = std::fs::read_to_string(&path).map_err(|e| {
                ctx.err(
                    "pattern",
                    format!("expected \"planar\", \"rotating\" or a CSV file; cannot read {}: {e}", path.display()),
                )
            })?;
            let pattern = pattern::from_csv(&path, &text)?;
            Ok(PatternSpec::Custom { path, pattern })
        }
    }
}

/// At most a million steps of `step` (> 0, checked by the key table) over `span`.
fn check_step(ctx: &Ctx, step: f64, span: f64) -> Result<()> {
    if span / step <= 1e6 {
        Ok(())
    } else {
        Err(ctx.err("step_deg", format!("{step} is out of range: allowed > 0 with at most 1 000 000 steps")))
    }
}
