//! The sonar's configuration: its keys, presets and their checks.
use serde::Deserialize;

use crate::error::Result;
use crate::keys::table::{greater, int, key_table, num, Allowed};
use crate::keys::Ctx;
use crate::sensor::shared::math::bessel_j1_f64;
use crate::sensor::shared::transducers::{TransducerKeys, Transducers};

/// Beam pattern model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Beam {
    /// Circular piston: D(θ) = 2·J1(ka·sin θ)/(ka·sin θ).
    Piston,
    /// A cos² main lobe reaching 0 at the half-angle, no side lobes.
    Lobe,
}

/// Firing schedule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Firing {
    /// All transducers at once.
    Simultaneous,
    /// Transducer i fires at (i mod groups)·group_delay_s.
    Groups,
}

impl crate::keys::table::KeyValue for Beam {}

impl crate::keys::table::KeyValue for Firing {}

key_table! {
    /// The sonar's keys (`kind = "sonar"`).
    pub struct SonarKeys("sonar") {
        preset: String, "–", "`polaroid6500`", Allowed::Text("`polaroid6500`, `maxbotix_mb1000`, `generic`"),
            "the transducer whose values are the defaults";
        frequency_hz: f64, "Hz", "49 400 (polaroid6500)", num(1000.0, 1e6),
            "carrier frequency; sets `absorption_db_per_m` ∝ f unless that is given";
        beam: Beam, "–", "`piston` (polaroid6500)", Allowed::Choice(&["piston", "lobe"]),
            "beam pattern: `piston` 2·J1(ka sin θ)/(ka sin θ), side lobes included; `lobe` cos² main lobe";
        radius_m: f64, "m", "0.0192", num(1e-4, 0.5), "piston radius a (`beam = \"piston\"`)";
        half_angle_deg: f64, "°", "12.7 (polaroid6500)", num(1.0, 90.0), "the lobe's first null (`beam = \"lobe\"`)";
        temperature_c: f64, "°C", "20", num(-50.0, 60.0), "air temperature: c = 331.3 + 0.606·T m/s";
        blanking_s: f64, "s", "0.00238 (polaroid6500)", num(0.0, 1.0),
            "receiver blanking: dead zone c·blanking/2 (not with `dead_zone_m`)";
        dead_zone_m: f64, "m", "from `blanking_s` (0.409, polaroid6500)", num(0.0, 100.0),
            "no reading nearer (not with `blanking_s`)";
        max_range_m: f64, "m", "10.7 (polaroid6500)", num(0.01, 100.0), "farthest reading; > the dead zone";
        resolution_m: f64, "m", "0.01 (polaroid6500)", num(1e-4, 1.0),
            "time-bin width; `max_range_m` / `resolution_m` ≤ 65 536 bins";
        rays: u32, "–", "4096", int(1, 65_536), "rays per emitter per ping; transducers × rays ≤ 4 194 304";
        max_bounces: u32, "–", "3", int(1, 8), "surfaces a ray meets";
        threshold: f64, "–", "0.05·10^(−α·2R/10)/(2R)²", greater(0.0),
            "echo energy that triggers a reading (R = `max_range_m`, α = `absorption_db_per_m`)";
        absorption_db_per_m: f64, "dB/m", "1.6 at 49.4 kHz (∝ `frequency_hz`)", num(0.0, 100.0), "air absorption α";
        average3: bool, "–", "false", Allowed::Bool, "report the mean of the current and last two readings";
        firing: Firing, "–", "`simultaneous`", Allowed::Choice(&["simultaneous", "groups"]),
            "`simultaneous`: all transducers at once; `groups`: transducer i fires at (i mod `groups`)·`group_delay_s`";
        groups: u32, "–", "transducers", int(1, 256), "firing groups, ≤ the transducers (`firing = \"groups\"` only)";
        group_delay_s: f64, "s", "0.05", num(0.0, 10.0), "delay between groups";
        ..transducers: TransducerKeys;
    }
}

/// Validated sonar parameters (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct SonarConfig {
    /// Preset name.
    pub preset: String,
    /// Carrier frequency, Hz.
    pub frequency_hz: f64,
    /// Beam model.
    pub beam: Beam,
    /// Piston radius, m.
    pub radius_m: f64,
    /// Lobe half-angle, °.
    pub half_angle_deg: f64,
    /// Air temperature, °C.
    pub temperature_c: f64,
    /// Dead zone, m.
    pub dead_zone_m: f64,
    /// Maximum range, m.
    pub max_range_m: f64,
    /// Bin width, m.
    pub resolution_m: f64,
    /// Rays per emitter.
    pub rays: u32,
    /// Surfaces per ray.
    pub max_bounces: u32,
    /// Threshold override.
    pub threshold: Option<f64>,
    /// Air absorption, dB/m.
    pub absorption_db_per_m: f64,
    /// Three-reading average.
    pub average3: bool,
    /// A single transducer at the mount, a ring or an array (x = acoustic axis).
    pub transducers: Transducers,
    /// Firing schedule.
    pub firing: Firing,
    /// Groups.
    pub groups: u32,
    /// Delay between groups, s.
    pub group_delay_s: f64,
}

impl SonarConfig {
    /// Polaroid 6500 with its 600-series electrostatic transducer: 49.4 kHz, 0.15–10.7 m,
    /// 2.38 ms blanking (0.41 m at 343 m/s), 38.4 mm piston (first null 12.7°).
    pub fn polaroid6500() -> SonarConfig {
        SonarConfig {
            preset: "polaroid6500".into(),
            frequency_hz: 49_400.0,
            beam: Beam::Piston,
            radius_m: 0.0192,
            half_angle_deg: 12.7,
            temperature_c: 20.0,
            dead_zone_m: speed_of_sound(20.0) * 2.38e-3 / 2.0,
            max_range_m: 10.7,
            resolution_m: 0.01,
            rays: 4096,
            max_bounces: 3,
            threshold: None,
            absorption_db_per_m: 1.6,
            average3: false,
            transducers: Transducers::default(),
            firing: Firing::Simultaneous,
            groups: 1,
            group_delay_s: 0.05,
        }
    }

    /// MaxBotix LV-MaxSonar-EZ0 (MB1000)-like: 42 kHz, a wide main lobe (35° half-angle),
    /// 0.15–6.45 m, 1 inch resolution.
    pub fn maxbotix_mb1000() -> SonarConfig {
        SonarConfig {
            preset: "maxbotix_mb1000".into(),
            frequency_hz: 42_000.0,
            beam: Beam::Lobe,
            half_angle_deg: 35.0,
            dead_zone_m: 0.15,
            max_range_m: 6.45,
            resolution_m: 0.0254,
            absorption_db_per_m: 1.6 * 42.0 / 49.4,
            ..Self::polaroid6500()
        }
    }

    /// A generic 40 kHz transducer: 30° half-angle lobe, 0.3–5 m, 1 cm.
    pub fn generic() -> SonarConfig {
        SonarConfig {
            preset: "generic".into(),
            frequency_hz: 40_000.0,
            beam: Beam::Lobe,
            half_angle_deg: 30.0,
            dead_zone_m: 0.3,
            max_range_m: 5.0,
            absorption_db_per_m: 1.6 * 40.0 / 49.4,
            ..Self::polaroid6500()
        }
    }

    /// Speed of sound, m/s.
    pub fn speed(&self) -> f64 {
        speed_of_sound(self.temperature_c)
    }

    /// Wavenumber × piston radius.
    pub fn ka(&self) -> f64 {
        std::f64::consts::TAU * self.frequency_hz / self.speed() * self.radius_m
    }

    /// Full width of the main lobe, rad: between a piston's first nulls (ka sin θ = 3.8317, the
    /// first zero of J1), or twice a lobe's half-angle.
    pub fn main_lobe_rad(&self) -> f64 {
        match self.beam {
            Beam::Piston => 2.0 * (3.831706 / self.ka()).min(1.0).asin(),
            Beam::Lobe => 2.0 * self.half_angle_deg.to_radians(),
        }
    }

    /// Largest off-axis angle sampled, rad: the third null of a piston (side lobes included),
    /// the half-angle of a lobe.
    pub fn max_angle(&self) -> f64 {
        match self.beam {
            Beam::Piston => (10.1735 / self.ka()).min(1.0).asin(),
            Beam::Lobe => self.half_angle_deg.to_radians(),
        }
    }

    /// Pressure directivity D(θ). CPU twin of `directivity` in `src/sensor/sonar/sonar.wgsl`.
    pub fn directivity(&self, theta: f64) -> f64 {
        if theta > self.max_angle() {
            return 0.0;
        }
        match self.beam {
            Beam::Lobe => {
                let h = self.half_angle_deg.to_radians();
                if theta >= h {
                    0.0
                } else {
                    (0.5 * std::f64::consts::PI * theta / h).cos().powi(2)
                }
            }
            Beam::Piston => {
                let x = self.ka() * theta.sin();
                if x.abs() < 1e-4 {
                    1.0
                } else {
                    2.0 * bessel_j1_f64(x) / x
                }
            }
        }
    }

    /// The detection threshold in force.
    pub fn threshold(&self) -> f64 {
        self.threshold.unwrap_or_else(|| {
            let l = 2.0 * self.max_range_m;
            0.05 * 10f64.powf(-0.1 * self.absorption_db_per_m * l) / (l * l)
        })
    }

    /// Transducers.
    pub fn count(&self) -> u32 {
        self.transducers.count()
    }

    /// Transducer poses in the sensor frame (see [`Transducers::local_poses`]).
    pub fn local_poses(&self) -> Vec<crate::pose::Pose> {
        self.transducers.local_poses()
    }

    /// Parses and validates the sonar keys of a `[[sensor]]` table.
    pub fn parse(table: toml::Table, ctx: &Ctx) -> Result<SonarConfig> {
        let k = SonarKeys::read(table, ctx)?;
        let mut c = match k.preset.as_deref() {
            None | Some("polaroid6500") => Self::polaroid6500(),
            Some("maxbotix_mb1000") => Self::maxbotix_mb1000(),
            Some("generic") => Self::generic(),
            Some(p) => {
                return Err(ctx
                    .err("preset", format!("unknown preset {p:?}; expected polaroid6500, maxbotix_mb1000 or generic")))
            }
        };
        if let Some(f) = k.frequency_hz {
            if k.absorption_db_per_m.is_none() {
                c.absorption_db_per_m = 1.6 * f / 49_400.0;
            }
            c.frequency_hz = f;
        }
        c.beam = k.beam.unwrap_or(c.beam);
        c.radius_m = k.radius_m.unwrap_or(c.radius_m);
        c.half_angle_deg = k.half_angle_deg.unwrap_or(c.half_angle_deg);
        c.temperature_c = k.temperature_c.unwrap_or(c.temperature_c);
        match (k.blanking_s, k.dead_zone_m) {
            (Some(_), Some(_)) => return Err(ctx.err("dead_zone_m", "give `blanking_s` or `dead_zone_m`, not both")),
            (Some(b), None) => c.dead_zone_m = c.speed() * b / 2.0,
            (None, d) => c.dead_zone_m = d.unwrap_or(c.dead_zone_m),
        }
        c.max_range_m = k.max_range_m.unwrap_or(c.max_range_m);
        if c.max_range_m <= c.dead_zone_m {
            return Err(ctx.err(
                "max_range_m",
                format!("{} must be beyond the dead zone ({:.3} m)", c.max_range_m, c.dead_zone_m),
            ));
        }
        c.resolution_m = k.resolution_m.unwrap_or(c.resolution_m);
        if c.max_range_m / c.resolution_m > 65_536.0 {
            return Err(ctx.err("resolution_m", "more than 65 536 bins up to max_range_m"));
        }
        c.rays = k.rays.unwrap_or(c.rays);
        c.max_bounces = k.max_bounces.unwrap_or(c.max_bounces);
        c.threshold = k.threshold.or(c.threshold);
        c.absorption_db_per_m = k.absorption_db_per_m.unwrap_or(c.absorption_db_per_m);
        c.average3 = k.average3.unwrap_or(false);
        c.transducers = Transducers::parse(k.transducers, ctx)?;
        c.firing = k.firing.unwrap_or(Firing::Simultaneous);
        c.groups = match (c.firing, k.groups) {
            (Firing::Simultaneous, Some(_)) => return Err(ctx.err("groups", "applies to firing = \"groups\" only")),
            (Firing::Simultaneous, None) => 1,
            (Firing::Groups, g) => {
                let g = g.unwrap_or(c.count());
                ctx.range("groups", g as f64, 1.0, c.count() as f64)?;
                g
            }
        };
        c.group_delay_s = k.group_delay_s.unwrap_or(c.group_delay_s);
        if c.count() as u64 * c.rays as u64 > 1 << 22 {
            return Err(ctx.err(
                "rays",
                format!("{} transducers × {} rays is more than 4 194 304 rays per ping", c.count(), c.rays),
            ));
        }
        Ok(c)
    }
}

/// Speed of sound in air at `t_c` °C: c = 331.3 + 0.606·T m/s.
pub fn speed_of_sound(t_c: f64) -> f64 {
    331.3 + 0.606 * t_c
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Polaroid 6500 transducer's first null is at 12.7° (its preset's doc): a main lobe
    /// 25.4° wide.
    #[test]
    fn polaroid_main_lobe() {
        let w = SonarConfig::polaroid6500().main_lobe_rad().to_degrees();
        assert!((w - 25.4).abs() < 0.2, "{w}");
    }

    /// Piston directivity: D(0) = 1; the first null where ka·sin θ = 3.8317; the first side
    /// lobe at ka·sin θ = 5.1356 with |D| = 0.1323 (−17.6 dB).
    #[test]
    fn piston_directivity() {
        let c = SonarConfig::polaroid6500();
        let ka = c.ka();
        // k = 2π·49 400 / 343.42 = 903.8 rad/m, a = 19.2 mm → ka = 17.35.
        assert!((ka - 17.353).abs() < 0.01, "ka {ka}");
        assert!((c.directivity(0.0) - 1.0).abs() < 1e-12);
        let null = (3.8317 / ka).asin();
        assert!(c.directivity(null).abs() < 1e-4, "D(first null) = {}", c.directivity(null));
        assert!((null.to_degrees() - 12.75).abs() < 0.05);
        let lobe = c.directivity((5.1356 / ka).asin());
        assert!((lobe + 0.1323).abs() < 1e-3, "first side lobe {lobe}");
        assert_eq!(c.directivity(c.max_angle() + 0.01), 0.0);
    }

    /// c = 331.3 + 0.606·20 = 343.42 m/s; 2.38 ms of blanking is a 0.409 m dead zone.
    #[test]
    fn sound_speed_and_dead_zone() {
        assert!((speed_of_sound(20.0) - 343.42).abs() < 1e-9);
        assert!((SonarConfig::polaroid6500().dead_zone_m - 0.40867).abs() < 1e-4);
    }
}
