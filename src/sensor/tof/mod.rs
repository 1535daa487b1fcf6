//! Time-of-flight (AMCW) depth camera, Kinect v2 style: an emitter at the camera centre floods
//! the scene with light modulated at one or more frequencies, and every pixel correlates what
//! comes back with the modulation at four phase offsets. Passes in `src/sensor/tof/tof.wgsl`
//! (`rangesim.tof.*`, twins in `sensor::tof::twin`); the casts go through the shared stage.
//!
//! | key | unit | default | allowed | meaning |
//! |---|---|---|---|---|
//! | `preset` | – | `kinect_v2` | `kinect_v2`, `generic` | the device whose values the other keys default to |
//! | `width` | px | 512 (kinect_v2), 320 (generic) | 16 to 4096 | image width; a size other than the preset's scales its intrinsics |
//! | `height` | px | 424 (kinect_v2), 240 (generic) | 16 to 4096 | image height |
//! | `frequencies_hz` | Hz | [16e6, 80e6, 120e6] (kinect_v2), [20e6] (generic) | 1 to 4 numbers, each 1000 to 2e9 | modulation frequencies, rounded to whole Hz; the highest ÷ their greatest common divisor ≤ 4096 |
//! | `integration_ms` | ms | 1 (kinect_v2, generic) | 0.001 to 1000 | integration time |
//! | `gain` | e⁻/ms | 20 000 (kinect_v2, generic) | 0 to 1e9 | tap amplitude of a white Lambertian wall facing the camera at 1 m |
//! | `ambient` | e⁻/ms | 500 (kinect_v2, generic) | 0 to 1e9 | ambient light per tap |
//! | `read_noise` | e⁻ | 20 (kinect_v2, generic) | 0 to 1000000 | read-noise σ per tap |
//! | `full_well` | e⁻ | 200 000 (kinect_v2, generic) | 1 to 1e12 | a tap reaching it saturates the pixel (invalid) |
//! | `min_amplitude` | e⁻ | 100 (kinect_v2, generic) | 0 to 1e9 | least amplitude at every frequency |
//! | `min_confidence` | – | 0.5 (kinect_v2, generic) | 0 to 1 | least agreement of the frequencies |
//! | `subpixel_samples` | – | 2 (kinect_v2, generic) | 1 to 4 | n × n sub-rays over each pixel's footprint |
//! | `multipath_rays` | – | 4 (kinect_v2, generic) | 0 to 64 | one-bounce samples per pixel (0: no multipath) |
//! | `layers` | – | 3 (kinect_v2, generic) | 1 to 3 | surfaces per sub-ray, glass included (a slab pane is two); 1: stops at the first |
//! | `min_range_m` | m | 0.5 (kinect_v2), 0.2 (generic) | 0 to 10000 | nearer returns are invalid (distance along the ray) |
//! | `max_range_m` | m | 4.5 (kinect_v2), 7 (generic) | 0 to 10000 | farther returns are invalid; > `min_range_m` |
//! | `fx` | px | the preset's, scaled with `width` | 0.001 to 1000000 | horizontal focal length, `fy` too unless given (not with `hfov_deg`) |
//! | `hfov_deg` | ° | the preset's | > 0 and < 180 | horizontal field of view: sets `fx` and `fy` from `width` (not with `fx`) |
//! | `fy` | px | `fx` | 0.001 to 1000000 | vertical focal length |
//! | `cx` | px | width / 2 | -100000 to 100000 | principal point, x (pixel centres at +0.5) |
//! | `cy` | px | height / 2 | -100000 to 100000 | principal point, y |
//!
//! The presets' intrinsics: `kinect_v2` 70.6° horizontal field of view (fx = fy = 361.6 px),
//! `generic` 60° (277.1 px), the principal point at the image centre; another `width` or
//! `height` scales them (the field of view kept).
//!
//! Physics, per pixel and modulation frequency f (c the speed of light, d the one-way
//! distance: the emitter sits at the camera centre and floods the camera's field of view):
//! - a surface at distance r returns a = G·t·ρ·((1 − s)·cos θ + s·max(cos 2θ, 0)^k)/r² · T²
//!   electrons of amplitude (G the gain, t the integration time, ρ the albedo (reflectivity × texture), s and k
//!   its specularity and exponent, θ the incidence angle, T the transmission of every pane the
//!   ray passed: the camera ray continues through transmissive surfaces and each surface met
//!   adds its own phasor), with phase φ = 4π·f·d/c. The n × n sub-rays of a pixel each carry
//!   1/n² of it and their phasors a·e^{iφ} add, so a pixel across a depth edge reads between
//!   the two surfaces (flying pixels).
//! - multipath: `multipath_rays` cosine-weighted rays leave the surface p each sub-ray ended
//!   on; where one hits q, q is in the emitter's cone and sees the emitter (a visibility ray
//!   to the camera centre), it
//!   adds a phasor of path |c − q| + |q − p| + |p − c| and amplitude
//!   G·t·T_p·ρ_p·ρ_q·cos θ_q/|c − q|² ÷ `multipath_rays`: the radiance ρ_q/π·E_q of q lit by
//!   the emitter, gathered at p over the hemisphere (the cosine-weighted pdf cos/π cancels the
//!   cosine at p and leaves π) and sent on by p (ρ_p/π), in the units of the direct return.
//!   Every bounce is treated as diffuse. Concave corners then read too far (Fuchs 2010).
//! - the four taps A_k = B + a·cos(φ + k·π/2), k = 0..3, B = ambient·t + Σa (the light's own
//!   offset), each with shot noise (Gaussian, variance A_k electrons) and read noise σ_r,
//!   drawn as the one Gaussian of their summed variance A_k + σ_r² (the two are independent);
//!   a tap at the full well saturates the pixel. Then φ = atan2(A3 − A1, A0 − A2),
//!   a = ½·√((A3 − A1)² + (A0 − A2)²) and d_f = c·φ/(4π·f) in the ambiguity range c/(2f).
//!   The phase noise is σ_φ = √(B + σ_r²)/(√2·a) (A0 − A2 and A3 − A1 each have variance
//!   2B + 2σ_r²), the distance noise σ_d = c/(4π·f)·σ_φ: 14.8 mm at 20 MHz on a 0.8 wall at
//!   2 m (a = 4000 e⁻, B = 4500 e⁻).
//! - unwrapping: among the wrap counts w of the highest frequency f_h (d = d_h + w·c/(2f_h),
//!   within the set's ambiguity range c/(2·gcd(f))), the one that minimises Σ_f wrap(φ_f −
//!   4π·f·d/c)²; every frequency is unwrapped next to it and the distance is their mean
//!   weighted by 1/σ_d² ∝ (a_f·f)². Confidence = max(0, 1 − rms_f(residual phase)/(π/2)): 1
//!   when the frequencies agree exactly (always with one frequency).
//! - a pixel is valid when no tap saturated, every amplitude is at least `min_amplitude`, the
//!   confidence at least `min_confidence` and the distance within the reported range.
//!
//! Noise and multipath draws are keyed on (seed, frame, sensor index, pixel). Files per frame:
//! `depth.exr` (z along the optical axis, m, NaN invalid), `depth_mm.png` (16-bit millimetres,
//! 0 invalid), `depth.png` (false-colour preview with a colour bar), `amplitude.exr`
//! (electrons), `amplitude.png` (16-bit, the frame's brightest pixel white), `confidence.png`
//! (16-bit, 0..1 → 0..65535). With a bag: `/<name>/depth/image_raw` (16UC1 mm),
//! `/<name>/depth/camera_info`, `/<name>/ir/image_raw` (mono16 amplitude in electrons, clamped)
//! and `/<name>/points` (the valid pixels), in `<name>_optical`.

pub mod layout;
pub mod twin;

use crate::engine::Binding;
use crate::engine::{BindLayout, Buffer, Engine, Pass};
use crate::error::{Error, Result};
use crate::keys::table::{int, key_table, num, numbers, Allowed};
use crate::keys::Ctx;
use crate::layout::{GpuHit, GpuRay};
use crate::output::png;
use crate::product::topic::{depth_camera, optical};
use crate::product::Intrinsics;
use crate::product::{ImageF32, Product};
use crate::rays::{Layout, Query};
use crate::sensor::plugin::{Capture, FrameCtx, Gives, Sensor, SensorConfig};
use crate::sensor::shared::pinhole::{depth_readings, focal, PinholeKeys};
use crate::sensor::tof::layout::{GpuTofParams, GpuTofPixel};
use twin::{MAX_CANDIDATES, MAX_FREQS, MAX_MULTIPATH};

pub use crate::sensor::shared::physics::SPEED_OF_LIGHT;

key_table! {
    /// The time-of-flight camera's keys (`kind = "tof"`).
    pub struct TofKeys("tof") {
        preset: String, "–", "`kinect_v2`", Allowed::Choice(&["kinect_v2", "generic"]),
            "the device whose values the other keys default to";
        width: u32, "px", "512 (kinect_v2), 320 (generic)", int(16, 4096),
            "image width; a size other than the preset's scales its intrinsics";
        height: u32, "px", "424 (kinect_v2), 240 (generic)", int(16, 4096), "image height";
        frequencies_hz: Vec<f64>, "Hz", "[16e6, 80e6, 120e6] (kinect_v2), [20e6] (generic)",
            numbers(1e3, 2e9, 1, MAX_FREQS),
            "modulation frequencies, rounded to whole Hz; the highest ÷ their greatest common divisor ≤ 4096";
        integration_ms: f64, "ms", "1 (kinect_v2, generic)", num(1e-3, 1e3), "integration time";
        gain: f64, "e⁻/ms", "20 000 (kinect_v2, generic)", num(0.0, 1e9),
            "tap amplitude of a white Lambertian wall facing the camera at 1 m";
        ambient: f64, "e⁻/ms", "500 (kinect_v2, generic)", num(0.0, 1e9), "ambient light per tap";
        read_noise: f64, "e⁻", "20 (kinect_v2, generic)", num(0.0, 1e6), "read-noise σ per tap";
        full_well: f64, "e⁻", "200 000 (kinect_v2, generic)", num(1.0, 1e12),
            "a tap reaching it saturates the pixel (invalid)";
        min_amplitude: f64, "e⁻", "100 (kinect_v2, generic)", num(0.0, 1e9),
            "least amplitude at every frequency";
        min_confidence: f64, "–", "0.5 (kinect_v2, generic)", num(0.0, 1.0),
            "least agreement of the frequencies";
        subpixel_samples: u32, "–", "2 (kinect_v2, generic)", int(1, 4),
            "n × n sub-rays over each pixel's footprint";
        multipath_rays: u32, "–", "4 (kinect_v2, generic)", int(0, MAX_MULTIPATH as i64),
            "one-bounce samples per pixel (0: no multipath)";
        layers: u32, "–", "3 (kinect_v2, generic)", int(1, 3),
            "surfaces per sub-ray, glass included (a slab pane is two); 1: stops at the first";
        min_range_m: f64, "m", "0.5 (kinect_v2), 0.2 (generic)", num(0.0, 1e4),
            "nearer returns are invalid (distance along the ray)";
        max_range_m: f64, "m", "4.5 (kinect_v2), 7 (generic)", num(0.0, 1e4),
            "farther returns are invalid; > `min_range_m`";
        ..pinhole: PinholeKeys;
    }
}

/// Validated time-of-flight parameters (see the module doc for units and ranges).
#[derive(Debug, Clone, PartialEq)]
#[allow(missing_docs)]
pub struct TofConfig {
    pub preset: String,
    /// The pinhole model (no distortion).
    pub intrinsics: Intrinsics,
    /// Modulation frequencies, whole Hz.
    pub frequencies_hz: Vec<f64>,
    pub integration_ms: f64,
    /// e⁻/ms.
    pub gain: f64,
    /// e⁻/ms.
    pub ambient: f64,
    /// e⁻.
    pub read_noise: f64,
    /// e⁻.
    pub full_well: f64,
    /// e⁻.
    pub min_amplitude: f64,
    pub min_confidence: f64,
    /// Sub-rays per pixel axis.
    pub subpixel_samples: u32,
    pub multipath_rays: u32,
    pub layers: u32,
    pub min_range_m: f64,
    pub max_range_m: f64,
}

/// Greatest common divisor.
fn gcd(a: u64, b: u64) -> u64 {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

impl TofConfig {
    /// Kinect v2 (Kinect for Xbox One): 512 × 424, 70.6° × 60°, three frequencies (16, 80 and
    /// 120 MHz: ambiguity ranges 9.37, 1.87 and 1.25 m, together 18.7 m), 0.5–4.5 m.
    pub fn kinect_v2() -> TofConfig {
        TofConfig {
            preset: "kinect_v2".into(),
            intrinsics: Intrinsics::centred(512, 424, focal(512, 70.6)),
            frequencies_hz: vec![16e6, 80e6, 120e6],
            integration_ms: 1.0,
            gain: 20_000.0,
            ambient: 500.0,
            read_noise: 20.0,
            full_well: 200_000.0,
            min_amplitude: 100.0,
            min_confidence: 0.5,
            subpixel_samples: 2,
            multipath_rays: 4,
            layers: 3,
            min_range_m: 0.5,
            max_range_m: 4.5,
        }
    }

    /// A generic single-frequency camera: 320 × 240, 60° hfov, 20 MHz (ambiguity 7.49 m),
    /// 0.2–7 m.
    pub fn generic() -> TofConfig {
        TofConfig {
            preset: "generic".into(),
            intrinsics: Intrinsics::from_hfov(320, 240, 60.0),
            frequencies_hz: vec![20e6],
            min_range_m: 0.2,
            max_range_m: 7.0,
            ..Self::kinect_v2()
        }
    }

    /// The same camera at `width` × `height` (intrinsics scaled, the field of view kept).
    pub fn scaled(&self, width: u32, height: u32) -> TofConfig {
        TofConfig { intrinsics: self.intrinsics.scaled(width, height), ..self.clone() }
    }

    /// Ambiguity range c/(2f) of frequency `f_hz`, m.
    pub fn ambiguity_m(f_hz: f64) -> f64 {
        SPEED_OF_LIGHT / (2.0 * f_hz)
    }

    /// Greatest common divisor of the frequencies, Hz.
    pub fn gcd_hz(&self) -> u64 {
        self.frequencies_hz.iter().fold(0, |g, &f| gcd(g, f.round() as u64))
    }

    /// The unambiguous range of the frequency set, c/(2·gcd), m.
    pub fn unambiguous_range_m(&self) -> f64 {
        Self::ambiguity_m(self.gcd_hz() as f64)
    }

    /// Wrap counts of the highest frequency the unwrapping searches: f_max / gcd.
    pub fn candidates(&self) -> u64 {
        let f_max = self.frequencies_hz.iter().fold(0.0f64, |m, &f| m.max(f)).round() as u64;
        f_max / self.gcd_hz().max(1)
    }

    /// Amplitude (e⁻) of a surface of reflectivity `rho` at distance `r_m`, seen at incidence
    /// cosine `cos`: G·t·ρ·cos/r².
    pub fn amplitude_e(&self, rho: f64, cos: f64, r_m: f64) -> f64 {
        self.gain * self.integration_ms * rho * cos / (r_m * r_m)
    }

    /// Phase noise σ_φ (rad) of a pixel of amplitude `a_e` whose taps' offset is
    /// ambient·t + a: √(B + σ_r²)/(√2·a).
    pub fn sigma_phase_rad(&self, a_e: f64) -> f64 {
        let b = self.ambient * self.integration_ms + a_e;
        (b + self.read_noise * self.read_noise).sqrt() / (std::f64::consts::SQRT_2 * a_e)
    }

    /// Distance noise σ_d = c/(4π·f)·σ_φ (m) at frequency `f_hz` and amplitude `a_e`.
    pub fn sigma_distance_m(&self, f_hz: f64, a_e: f64) -> f64 {
        SPEED_OF_LIGHT / (4.0 * std::f64::consts::PI * f_hz) * self.sigma_phase_rad(a_e)
    }

    /// Parses and validates the keys of a `[[sensor]]` table.
    pub fn parse(table: toml::Table, ctx: &Ctx) -> Result<TofConfig> {
        let k = TofKeys::read(table, ctx)?;
        let preset = match k.preset.as_deref() {
            None | Some("kinect_v2") => Self::kinect_v2(),
            Some("generic") => Self::generic(),
            Some(p) => return Err(ctx.err("preset", format!("unknown preset {p:?}"))),
        };
        let mut c = preset.clone();
        let (w, h) = (k.width.unwrap_or(c.intrinsics.width), k.height.unwrap_or(c.intrinsics.height));
        if (w, h) != (c.intrinsics.width, c.intrinsics.height) {
            c = preset.scaled(w, h);
        }
        k.pinhole.apply(ctx, &mut c.intrinsics)?;
        if let Some(fs) = k.frequencies_hz {
            c.frequencies_hz = fs.iter().map(|f| f.round()).collect();
            if c.candidates() > MAX_CANDIDATES as u64 {
                return Err(ctx.err(
                    "frequencies_hz",
                    format!(
                        "the frequencies' greatest common divisor is {} Hz: their unambiguous range \
                         c/(2·gcd) = {:.1} m holds {} wraps of the highest; at most {MAX_CANDIDATES} allowed \
                         (choose frequencies with a larger common divisor)",
                        c.gcd_hz(),
                        c.unambiguous_range_m(),
                        c.candidates()
                    ),
                ));
            }
        }
        c.integration_ms = k.integration_ms.unwrap_or(c.integration_ms);
        c.gain = k.gain.unwrap_or(c.gain);
        c.ambient = k.ambient.unwrap_or(c.ambient);
        c.read_noise = k.read_noise.unwrap_or(c.read_noise);
        c.full_well = k.full_well.unwrap_or(c.full_well);
        c.min_amplitude = k.min_amplitude.unwrap_or(c.min_amplitude);
        c.min_confidence = k.min_confidence.unwrap_or(c.min_confidence);
        c.subpixel_samples = k.subpixel_samples.unwrap_or(c.subpixel_samples);
        c.multipath_rays = k.multipath_rays.unwrap_or(c.multipath_rays);
        c.layers = k.layers.unwrap_or(c.layers);
        c.min_range_m = k.min_range_m.unwrap_or(c.min_range_m);
        c.max_range_m = k.max_range_m.unwrap_or(c.max_range_m);
        if c.max_range_m <= c.min_range_m {
            return Err(ctx.err("max_range_m", format!("{} must be > min_range_m ({})", c.max_range_m, c.min_range_m)));
        }
        Ok(c)
    }

    /// The parameters of one dispatch (surface layer `layer`) for sensor world pose `pose`.
    fn params(&self, ctx: &FrameCtx, layer: u32) -> GpuTofParams {
        let [axis_x, axis_y, axis_z] = ctx.pose.optical_axes();
        let o = ctx.pose.translation;
        let mut frequencies = [0.0f32; 4];
        for (dst, f) in frequencies.iter_mut().zip(&self.frequencies_hz) {
            *dst = *f as f32;
        }
        let t = self.integration_ms;
        GpuTofParams {
            axis_x,
            axis_y,
            axis_z,
            origin: [o.x as f32, o.y as f32, o.z as f32, 0.0],
            intrinsics: self.intrinsics.gpu(),
            frequencies,
            width: self.intrinsics.width,
            height: self.intrinsics.height,
            samples: self.subpixel_samples,
            freq_count: self.frequencies_hz.len() as u32,
            layer,
            layers: self.layers,
            multipath_rays: self.multipath_rays,
            candidates: self.candidates() as u32,
            seed: (ctx.seed ^ (ctx.seed >> 32)) as u32,
            frame: ctx.frame,
            sensor: ctx.sensor_index,
            _pad0: 0,
            gain: (self.gain * t) as f32,
            ambient: (self.ambient * t) as f32,
            read_noise: self.read_noise as f32,
            full_well: self.full_well as f32,
            min_amplitude: self.min_amplitude as f32,
            min_confidence: self.min_confidence as f32,
            min_range: self.min_range_m as f32,
            max_range: self.max_range_m as f32,
        }
    }
}

impl SensorConfig for TofConfig {
    fn kind(&self) -> &'static str {
        "tof"
    }

    fn gives(&self) -> Gives {
        Gives::Rays
    }

    fn keys(&self) -> serde_json::Map<String, serde_json::Value> {
        TofKeys {
            preset: Some(self.preset.clone()),
            width: Some(self.intrinsics.width),
            height: Some(self.intrinsics.height),
            frequencies_hz: Some(self.frequencies_hz.clone()),
            integration_ms: Some(self.integration_ms),
            gain: Some(self.gain),
            ambient: Some(self.ambient),
            read_noise: Some(self.read_noise),
            full_well: Some(self.full_well),
            min_amplitude: Some(self.min_amplitude),
            min_confidence: Some(self.min_confidence),
            subpixel_samples: Some(self.subpixel_samples),
            multipath_rays: Some(self.multipath_rays),
            layers: Some(self.layers),
            min_range_m: Some(self.min_range_m),
            max_range_m: Some(self.max_range_m),
            pinhole: PinholeKeys::of(&self.intrinsics),
        }
        .to_json()
    }

    fn derived(&self) -> serde_json::Value {
        let ambiguity: Vec<f64> = self.frequencies_hz.iter().map(|&f| Self::ambiguity_m(f)).collect();
        let f_max = self.frequencies_hz.iter().fold(0.0f64, |m, &f| m.max(f));
        let white_2m = self.amplitude_e(1.0, 1.0, 2.0);
        serde_json::json!({
            "ambiguity_m": ambiguity,
            "unambiguous_range_m": self.unambiguous_range_m(),
            "sigma_d_white_2m_highest_frequency_m": self.sigma_distance_m(f_max, white_2m),
            "frame": "optical (z forward, x right, y down)",
        })
    }

    fn outputs(&self) -> Vec<String> {
        let own = ["depth.exr", "depth_mm.png", "depth.png", "amplitude.exr", "amplitude.png", "confidence.png"];
        own.iter().chain(&crate::sensor::camera::TRUTH_OUTPUTS).map(|s| s.to_string()).collect()
    }

    fn frames(&self, name: &str) -> Vec<(String, crate::pose::Pose)> {
        vec![(format!("{name}_optical"), optical())]
    }

    fn build(&self, engine: Engine) -> Result<Box<dyn Sensor>> {
        Ok(Box::new(Tof::new(engine, self.clone())?))
    }
}

/// A time-of-flight camera with its passes and buffers (allocated once per run).
pub struct Tof {
    truth: crate::sensor::camera::TruthView,
    cfg: TofConfig,
    layout: BindLayout,
    passes: [Pass; 5],
    params: Buffer,
    rays: Buffer,
    hits: Buffer,
    state: Buffer,
    acc: Buffer,
    surface: Buffer,
    bounces: Buffer,
    bounce_hits: Buffer,
    lights: Buffer,
    light_hits: Buffer,
    pixels: Buffer,
}

/// One frame, per pixel (row-major).
#[derive(Debug, Clone)]
pub struct TofFrame {
    /// Depth along the optical axis, m (NaN invalid).
    pub depth: Vec<f32>,
    /// Measured distance along the pixel's ray, m, valid or not.
    pub distance: Vec<f32>,
    /// Amplitude, electrons.
    pub amplitude: Vec<f32>,
    /// Confidence, 0..1.
    pub confidence: Vec<f32>,
    /// Status: [`twin::VALID`] or why the pixel is invalid.
    pub status: Vec<u32>,
}

impl TofFrame {
    /// Whether pixel `i` is valid.
    pub fn valid(&self, i: usize) -> bool {
        self.status[i] == twin::VALID
    }
}

impl Tof {
    /// Builds the passes and buffers; fails when the sub-rays do not fit one binding.
    pub fn new(engine: Engine, cfg: TofConfig) -> Result<Tof> {
        let pixels = cfg.intrinsics.width as u64 * cfg.intrinsics.height as u64;
        let n = cfg.subpixel_samples as u64;
        let sub = pixels * n * n;
        let bounce = (pixels * cfg.multipath_rays as u64).max(1);
        let (ray, hit) = (std::mem::size_of::<GpuRay>() as u64, std::mem::size_of::<GpuHit>() as u64);
        let acc_bytes = sub * twin::ACC_STRIDE as u64 * 8;
        let biggest = (sub * ray).max(acc_bytes).max(bounce * ray);
        if biggest > engine.max_binding_bytes() {
            return Err(Error::Limit(format!(
                "a {}×{} time-of-flight frame with {n}×{n} sub-rays needs {} MiB in one binding; {} allows {} MiB",
                cfg.intrinsics.width,
                cfg.intrinsics.height,
                biggest >> 20,
                engine.adapter(),
                engine.max_binding_bytes() >> 20
            )));
        }
        use Binding::*;
        let layout = engine.layout(
            "rangesim.tof",
            &[
                Uniform, ReadWrite, Read, Read, ReadWrite, ReadWrite, ReadWrite, ReadWrite, Read, ReadWrite, Read,
                ReadWrite, Read, Read, Read,
            ],
        );
        let module = engine.shader(&layout::SHADER);
        let p = |label: &'static str, entry: &str, cpu| engine.pass(label, &module, entry, &layout, cpu);
        let s = |label: &str, size: u64| engine.storage(label, size);
        Ok(Tof {
            truth: crate::sensor::camera::TruthView::new(engine, cfg.intrinsics),
            passes: [
                p("rangesim.tof.rays", "make_rays", twin::make_rays),
                p("rangesim.tof.accumulate", "accumulate", twin::accumulate),
                p("rangesim.tof.bounce_rays", "make_bounce_rays", twin::make_bounce_rays),
                p("rangesim.tof.visibility_rays", "make_visibility_rays", twin::make_visibility_rays),
                p("rangesim.tof.resolve", "resolve", twin::resolve),
            ],
            layout,
            params: engine.uniform("rangesim.tof.params", std::mem::size_of::<GpuTofParams>() as u64),
            rays: s("rangesim.tof.rays", sub * ray),
            hits: s("rangesim.tof.hits", sub * hit),
            state: s("rangesim.tof.state", sub * 16),
            acc: s("rangesim.tof.acc", acc_bytes),
            surface: s("rangesim.tof.surface", sub * 32),
            bounces: s("rangesim.tof.bounces", bounce * ray),
            bounce_hits: s("rangesim.tof.bounce_hits", bounce * hit),
            lights: s("rangesim.tof.lights", bounce * ray),
            light_hits: s("rangesim.tof.light_hits", bounce * hit),
            pixels: s("rangesim.tof.pixels", pixels * std::mem::size_of::<GpuTofPixel>() as u64),
            cfg,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &TofConfig {
        &self.cfg
    }

    /// Renders one frame: sub-rays and their layers, the multipath bounce, then every pixel.
    pub fn render(&self, ctx: &FrameCtx) -> Result<TofFrame> {
        let engine = ctx.engine;
        let c = &self.cfg;
        let n = c.subpixel_samples;
        let pixels = c.intrinsics.width * c.intrinsics.height;
        let sub = pixels * n * n;
        let bounce = pixels * c.multipath_rays;
        let bind = engine.bind(
            "rangesim.tof",
            &self.layout,
            &[
                &self.params,
                &self.rays,
                &self.hits,
                &ctx.scene.materials,
                &self.state,
                &self.acc,
                &self.surface,
                &self.bounces,
                &self.bounce_hits,
                &self.lights,
                &self.light_hits,
                &self.pixels,
                &ctx.scene.textures,
                &ctx.scene.texels,
                &ctx.scene.prim_uv,
            ],
        );
        let [rays, accumulate, bounce_rays, visibility_rays, resolve] = &self.passes;
        let write = |layer| engine.write(&self.params, 0, bytemuck::bytes_of(&c.params(ctx, layer)));
        write(0);
        engine.dispatch(rays, &bind, sub)?;
        for layer in 0..c.layers {
            write(layer);
            let _span = crate::profile::span("tof: sub-rays cast");
            if layer == 0 {
                engine.cast(
                    ctx.caster,
                    &self.rays,
                    &self.hits,
                    sub,
                    Query::Closest,
                    Layout::image(c.intrinsics.width * n),
                )?;
            } else {
                // Only the sub-rays that passed a transmissive surface continue.
                engine.cast_live(ctx.caster, &self.rays, &self.hits, sub, Query::Closest)?;
            }
            drop(_span);
            engine.dispatch(accumulate, &bind, sub)?;
        }
        if bounce > 0 {
            engine.dispatch(bounce_rays, &bind, bounce)?;
            let span = crate::profile::span("tof: multipath bounces cast");
            engine.cast_scattered(ctx.caster, &self.bounces, &self.bounce_hits, bounce, Query::Closest)?;
            drop(span);
            engine.dispatch(visibility_rays, &bind, bounce)?;
            let _span = crate::profile::span("tof: bounce visibility cast");
            engine.cast_scattered(ctx.caster, &self.lights, &self.light_hits, bounce, Query::Any)?;
        }
        engine.dispatch(resolve, &bind, pixels)?;
        let px: Vec<GpuTofPixel> = engine.read_vec(&self.pixels, pixels as usize)?;
        Ok(TofFrame {
            depth: px.iter().map(|p| p.depth).collect(),
            distance: px.iter().map(|p| p.distance).collect(),
            amplitude: px.iter().map(|p| p.amplitude).collect(),
            confidence: px.iter().map(|p| p.confidence).collect(),
            status: px.iter().map(|p| p.status).collect(),
        })
    }
}

impl Sensor for Tof {
    fn capture(&mut self, ctx: &FrameCtx) -> Result<Capture> {
        let f = self.render(ctx)?;
        let k = &self.cfg;
        let (width, height) = (k.intrinsics.width, k.intrinsics.height);
        let img = |data| ImageF32 { width, height, channels: 1, data };
        let depth = img(f.depth);
        let depth_mm = png::to_u16_scaled(&depth, 1000.0);
        let near = k.min_range_m as f32;
        let preview = ctx
            .previews
            .then(|| png::depth_preview_with_bar(&depth, near, png::finite_max(&depth.data, near + 1.0), "depth, m"));
        let amplitude = img(f.amplitude);
        let brightest = png::finite_max(&amplitude.data, 1.0);
        let confidence = png::to_u16_scaled(&img(f.confidence), 65535.0);
        // The amplitude is the infrared image the Kinect v2 drivers publish.
        let topics = match ctx.bag {
            true => depth_camera(&depth_mm, png::to_u16_scaled(&amplitude, 1.0), &depth, k.intrinsics),
            false => Vec::new(),
        };
        let readings = ctx.give.then(|| depth_readings(&depth, &k.intrinsics, k.max_range_m));
        let mut products: Vec<Product> =
            preview.map(|image| Product::PngRgb { kind: "depth".into(), image }).into_iter().collect();
        products.extend([
            Product::Png16 { kind: "depth_mm".into(), image: depth_mm },
            Product::Png16 { kind: "amplitude".into(), image: png::to_u16_scaled(&amplitude, 65535.0 / brightest) },
            Product::Png16 { kind: "confidence".into(), image: confidence },
            Product::Exr { kind: "depth".into(), image: depth },
            Product::Exr { kind: "amplitude".into(), image: amplitude },
        ]);
        products.extend(self.truth.capture(ctx)?);
        Ok(Capture { products, topics, readings, estimate: None })
    }
}

impl std::fmt::Debug for Tof {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Tof").field("cfg", &self.cfg).finish_non_exhaustive()
    }
}

/// The scene file's `kind = "tof"`.
pub const KIND: crate::sensor::plugin::Kind = crate::sensor::plugin::Kind {
    name: "tof",
    parse: |table, ctx| Ok(Box::new(TofConfig::parse(table, ctx)?)),
    keys: &TofKeys::TABLE,
    shaders: &[&layout::SHADER],
};
