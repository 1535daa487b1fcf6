//! Rust mirrors of the WGSL structs (twins in `shaders/shared/types.wgsl` and the sensor
//! shaders). Sizes and member offsets are checked against naga's reflection in
//! `tests/layout.rs`.

use bytemuck::{Pod, Zeroable};

/// Miss marker for [`GpuHit::prim`] and [`GpuHit::material`].
pub const NO_HIT: u32 = u32::MAX;

/// A ray. WGSL twin: `Ray` in `shaders/shared/types.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuRay {
    /// Origin, metres (world frame).
    pub origin: [f32; 3],
    /// Hits nearer than this are ignored, metres.
    pub tmin: f32,
    /// Unit direction.
    pub dir: [f32; 3],
    /// Hits at or beyond this are ignored, metres (may be +inf).
    pub tmax: f32,
}

impl GpuRay {
    /// A ray from `origin` along unit `dir`, hits accepted in (tmin, tmax).
    pub fn new(origin: [f32; 3], dir: [f32; 3], tmin: f32, tmax: f32) -> Self {
        GpuRay { origin, tmin, dir, tmax }
    }
}

/// A hit. WGSL twin: `Hit` in `shaders/shared/types.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuHit {
    /// Distance along the ray, metres; +inf on a miss.
    pub t: f32,
    /// Triangle index in scene order; [`NO_HIT`] on a miss.
    pub prim: u32,
    /// Barycentric coordinate of v1.
    pub u: f32,
    /// Barycentric coordinate of v2.
    pub v: f32,
    /// Unit geometric normal, turned to face the ray origin (zero on a miss).
    pub normal: [f32; 3],
    /// Material index; [`NO_HIT`] on a miss.
    pub material: u32,
}

impl GpuHit {
    /// The miss record.
    pub const MISS: GpuHit =
        GpuHit { t: f32::INFINITY, prim: NO_HIT, u: 0.0, v: 0.0, normal: [0.0; 3], material: NO_HIT };

    /// True when the ray hit something.
    pub fn is_hit(&self) -> bool {
        self.prim != NO_HIT
    }
}

/// A compressed wide BVH node, obvhs's 80-byte layout. WGSL twin: `CwNode` in
/// `shaders/shared/types.wgsl`, which reads the child bytes packed four to a `u32`.
pub type GpuCwNode = obvhs::cwbvh::node::CwBvhNode;

/// A triangle in BVH leaf order, full f32. WGSL twin: `Triangle` in
/// `shaders/shared/types.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuTriangle {
    /// Vertex 0, metres.
    pub v0: [f32; 3],
    /// Material index.
    pub material: u32,
    /// Vertex 1, metres.
    pub v1: [f32; 3],
    /// Object index (scene `[[mesh]]` entry).
    pub object: u32,
    /// Vertex 2, metres.
    pub v2: [f32; 3],
    /// Triangle index in scene order (reported as `Hit.prim`).
    pub prim: u32,
}

/// A sensor material. WGSL twin: `Material` in `shaders/shared/types.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuMaterial {
    /// Diffuse IR reflectivity, 0..1.
    pub reflectivity: f32,
    /// Specular fraction, 0..1.
    pub specularity: f32,
    /// Specular (Phong) exponent.
    pub specular_exponent: f32,
    /// Transmission, 0..1.
    pub transmission: f32,
    /// Acoustic reflectivity, 0..1.
    pub acoustic_reflectivity: f32,
    /// Acoustic roughness, 0..1.
    pub acoustic_roughness: f32,
    /// Index into the scene's `textures`, or [`NO_TEXTURE`] (uniform ρ).
    pub texture: u32,
    /// Padding to 32 bytes.
    pub _pad: f32,
}

/// `GpuMaterial::texture` of an untextured material.
pub const NO_TEXTURE: u32 = u32::MAX;
/// `GpuTexture::kind` of a luminance image sampled at the hit's UV.
pub const TEXTURE_IMAGE: u32 = 1;
/// `GpuTexture::kind` of value noise of the world-space hit point.
pub const TEXTURE_NOISE: u32 = 2;

/// A material's texture. WGSL twin: `Texture` in `shaders/shared/texture.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuTexture {
    /// [`TEXTURE_IMAGE`] or [`TEXTURE_NOISE`].
    pub kind: u32,
    /// Image width, texels (0 for noise).
    pub width: u32,
    /// Image height, texels (0 for noise).
    pub height: u32,
    /// Index of the image's first texel in `texels` (row 0 at the top).
    pub offset: u32,
    /// Wrap along u: 0 repeat, 1 clamp to edge, 2 mirrored repeat ([`crate::scene::Wrap`]).
    pub wrap_s: u32,
    /// Wrap along v, as `wrap_s`.
    pub wrap_t: u32,
    /// Noise lattice cell size, m.
    pub scale: f32,
    /// Noise contrast, 0..1.
    pub contrast: f32,
}

impl From<&crate::scene::Material> for GpuMaterial {
    fn from(m: &crate::scene::Material) -> Self {
        GpuMaterial {
            reflectivity: m.reflectivity,
            specularity: m.specularity,
            specular_exponent: m.specular_exponent,
            transmission: m.transmission,
            acoustic_reflectivity: m.acoustic_reflectivity,
            acoustic_roughness: m.acoustic_roughness,
            texture: NO_TEXTURE,
            _pad: 0.0,
        }
    }
}

/// Parameters of one cast dispatch. WGSL twin: `CastParams` in `shaders/raycast.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuCastParams {
    /// Rays in this batch.
    pub count: u32,
    /// Rays per image row when the invocations walk the rays in tiles; 0: in order.
    pub width: u32,
    /// Tile width in rays (its height is 64 / width), when `width` > 0.
    pub tile_width: u32,
    /// Padding to 16 bytes.
    pub _pad: u32,
}

/// Pinhole camera. WGSL twin: `CameraParams` in `shaders/camera.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuCameraParams {
    /// World-from-optical rotation, column 0 (optical x = image right), w unused.
    pub axis_x: [f32; 4],
    /// Column 1 (optical y = image down), w unused.
    pub axis_y: [f32; 4],
    /// Column 2 (optical z = forward), w unused.
    pub axis_z: [f32; 4],
    /// Camera centre in the world, metres; w unused.
    pub origin: [f32; 4],
    /// fx, fy, cx, cy in pixels.
    pub intrinsics: [f32; 4],
    /// Brown–Conrady k1, k2, p1, p2.
    pub distortion: [f32; 4],
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Nearer returns are reported as −inf, metres.
    pub min_range: f32,
    /// Farther returns are reported as +inf, metres.
    pub max_range: f32,
    /// First image row of this band, rows in the band, unused, unused.
    pub band: [u32; 4],
}

/// One camera pixel's measurements. WGSL twin: `CameraPixel` in `shaders/camera.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuCameraPixel {
    /// z along the optical axis, metres (REP 118 NaN/±inf).
    pub depth: f32,
    /// Euclidean range, metres (REP 118 NaN/±inf).
    pub range: f32,
    /// ρ·cos θ·(1 m / r)², 0 for no return.
    pub intensity: f32,
    /// Material index + 1 (0 = no hit).
    pub material: u32,
    /// Unit normal in the optical frame (zero for no hit).
    pub normal: [f32; 3],
    /// Object index + 1 (0 = no hit).
    pub object: u32,
}

/// One lidar beam of the scan pattern. WGSL twin: `LidarBeam` in `shaders/lidar.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuLidarBeam {
    /// Azimuth in the sensor frame, rad (counter-clockwise from x).
    pub azimuth: f32,
    /// Elevation, rad (positive up).
    pub elevation: f32,
    /// Firing time after the scan start, s.
    pub time: f32,
    /// Beam index in firing order (RNG key).
    pub index: u32,
    /// Ring (laser by elevation, lowest first): range-image row from the bottom.
    pub ring: u32,
    /// Range-image column.
    pub column: u32,
    /// Padding to 32 bytes.
    pub _pad: [u32; 2],
}

/// A sensor world pose at one time of the scan. WGSL twin: `PoseSample` in `shaders/lidar.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuPoseSample {
    /// Rotation quaternion x, y, z, w (sensor body → world).
    pub rotation: [f32; 4],
    /// Position (m) in xyz; w unused.
    pub position: [f32; 4],
}

/// Lidar pass parameters. WGSL twin: `LidarParams` in `shaders/lidar.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuLidarParams {
    /// Beams in the pattern.
    pub beam_count: u32,
    /// Sub-rays per beam.
    pub subrays: u32,
    /// Layer being accumulated (0 = first surface; later layers continue through glass).
    pub layer: u32,
    /// Layers cast per beam.
    pub layers: u32,
    /// Pose samples in the table.
    pub pose_count: u32,
    /// 0 pulsed time of flight, 1 phase shift (AMCW).
    pub ranging: u32,
    /// 0 first, 1 strongest, 2 last, 3 dual (strongest and last).
    pub returns: u32,
    /// Seed of the run.
    pub seed: u32,
    /// Frame index.
    pub frame: u32,
    /// Sensor index in the rig.
    pub sensor: u32,
    /// Time between pose samples, s.
    pub pose_dt: f32,
    /// Full beam divergence, rad.
    pub divergence: f32,
    /// Minimum range, m (nearer → −inf).
    pub min_range: f32,
    /// Maximum range, m (farther → +inf).
    pub max_range: f32,
    /// Range quantum, m (0 = none).
    pub resolution: f32,
    /// Gaussian range noise σ, m (pulsed).
    pub range_noise: f32,
    /// Echoes closer than this merge into one, m (pulsed).
    pub min_separation: f32,
    /// Least detectable return amplitude.
    pub threshold: f32,
    /// Atmospheric extinction coefficient, 1/m (two-way loss exp(−2αr)).
    pub extinction: f32,
    /// Modulation frequency, Hz (phase).
    pub modulation_hz: f32,
    /// Second modulation frequency for unwrapping, Hz (0 = none).
    pub modulation2_hz: f32,
    /// Phase noise σ at the detection threshold, rad (falls as 1/√amplitude).
    pub phase_noise: f32,
    /// Padding to a multiple of 16 bytes.
    pub _pad: [u32; 2],
}

/// One beam's result. WGSL twin: `LidarOut` in `shaders/lidar.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuLidarOut {
    /// Return 0: point in the sensor frame (m) and intensity in w.
    pub p0: [f32; 4],
    /// Return 1 (dual mode).
    pub p1: [f32; 4],
    /// Reported ranges of returns 0 and 1, m (REP 118: NaN none, ±inf out of range).
    pub range: [f32; 2],
    /// Returns reported (0, 1 or 2).
    pub count: u32,
    /// Padding to 48 bytes.
    pub _pad: u32,
}

/// One sonar transducer of a ring, in the world frame for the current ping. WGSL twin:
/// `Transducer` in `shaders/sonar.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuTransducer {
    /// Face centre, m (world); w = firing time after the ping start, s.
    pub position: [f32; 4],
    /// Unit acoustic axis (world); w unused.
    pub axis: [f32; 4],
    /// A unit vector perpendicular to the axis (world), to build the sampling frame; w unused.
    pub side: [f32; 4],
}

/// Sonar pass parameters. WGSL twin: `SonarParams` in `shaders/sonar.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuSonarParams {
    /// Transducers in the ring.
    pub transducers: u32,
    /// Rays per emitter.
    pub rays: u32,
    /// First receiver of the current chunk.
    pub rx_first: u32,
    /// Receivers in the current chunk.
    pub rx_count: u32,
    /// Time bins per receiver.
    pub bins: u32,
    /// 0 piston (2·J1(x)/x), 1 lobe (cos² main lobe to `half_angle`).
    pub beam: u32,
    /// Seed of the run.
    pub seed: u32,
    /// Frame index.
    pub frame: u32,
    /// Sensor index in the rig.
    pub sensor: u32,
    /// ka of the piston (wavenumber × radius).
    pub ka: f32,
    /// Lobe half-angle (first null), rad.
    pub half_angle: f32,
    /// Largest angle sampled off the axis (transmit and receive), rad.
    pub max_angle: f32,
    /// Speed of sound, m/s.
    pub speed: f32,
    /// Range bin width, m.
    pub bin_m: f32,
    /// Maximum range, m.
    pub max_range: f32,
    /// Echo energy that triggers a reading.
    pub threshold: f32,
    /// Air absorption, dB/m.
    pub absorption_db_per_m: f32,
    /// Bounce being traced (0 = first hit).
    pub bounce: u32,
    /// 1 / Σ D² over one emitter's rays: each ray's share of the radiated energy.
    pub energy_norm: f32,
    /// cos(max_angle): the edge of the sampled cone, as a cosine.
    pub cos_max_angle: f32,
}

/// Structured-light camera parameters. WGSL twin: `SlParams` in `shaders/structured_light.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuSlParams {
    /// World-from-optical rotation, column 0 (image right); w unused.
    pub axis_x: [f32; 4],
    /// Column 1 (image down); w unused.
    pub axis_y: [f32; 4],
    /// Column 2 (forward); w unused.
    pub axis_z: [f32; 4],
    /// Camera centre (world, m); w unused.
    pub origin: [f32; 4],
    /// Projector centre (world, m): the camera centre + baseline along image right; w unused.
    pub projector: [f32; 4],
    /// Camera fx, fy, cx, cy (px); the projector shares them.
    pub intrinsics: [f32; 4],
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Seed of the run.
    pub seed: u32,
    /// Frame index.
    pub frame: u32,
    /// Sensor index in the rig.
    pub sensor: u32,
    /// f·b, px·m.
    pub fb: f32,
    /// Distance of the reference plane, m.
    pub ref_z: f32,
    /// Projector power (IR of a white wall facing it at 1 m where a dot is 1).
    pub gain: f32,
    /// Ambient IR.
    pub ambient: f32,
    /// Read noise σ.
    pub read_noise: f32,
    /// Shot noise: σ² = shot_k · signal.
    pub shot_k: f32,
    /// Padding to a multiple of 16 bytes.
    pub _pad: u32,
}

/// Block-matching parameters. WGSL twin: `MatchParams` in `shaders/block_match.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuMatchParams {
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Half the matching window (4 for 9 × 9).
    pub half_window: u32,
    /// First image row of the chunk being dispatched.
    pub row0: u32,
    /// Rows in that chunk.
    pub rows: u32,
    /// Smallest disparity searched, px (image x matches reference column x − d).
    pub disp_min: i32,
    /// Largest disparity searched, px.
    pub disp_max: i32,
    /// Sub-pixel steps per pixel (8 for 1/8 px).
    pub subpixel: f32,
    /// f·b, px·m (signed: 1/z = d/fb + inv_ref_z).
    pub fb: f32,
    /// 1 / the reference distance, 1/m (0: the reference is at infinity, as a stereo pair's).
    pub inv_ref_z: f32,
    /// Least normalised cross-correlation of a valid match.
    pub ncc_min: f32,
    /// Least margin between the best and the second-best (non-adjacent) correlation.
    pub ncc_margin: f32,
    /// Nearest reported depth, m.
    pub min_depth: f32,
    /// Farthest reported depth, m.
    pub max_depth: f32,
    /// Least standard deviation of the image's window (0: no check).
    pub texture_min: f32,
    /// Padding to a multiple of 16 bytes.
    pub _pad: u32,
}

/// Parameters of the projector casts. WGSL twin: `ProjectorParams` in `shaders/projector.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuProjectorParams {
    /// Projector centre (world, m); w unused.
    pub projector: [f32; 4],
    /// Camera rays (pixels).
    pub pixels: u32,
    /// The layer just cast (0 for the first surface).
    pub layer: u32,
    /// Surfaces a path meets at most (1: it stops at the first).
    pub layers: u32,
    /// Padding to a multiple of 16 bytes.
    pub _pad: u32,
}

/// Light-striper parameters. WGSL twin: `StriperParams` in `shaders/light_striper.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuStriperParams {
    /// World-from-optical rotation, column 0 (image right); w unused.
    pub axis_x: [f32; 4],
    /// Column 1 (image down); w unused.
    pub axis_y: [f32; 4],
    /// Column 2 (forward); w unused.
    pub axis_z: [f32; 4],
    /// Camera centre (world, m); w unused.
    pub origin: [f32; 4],
    /// Stripe projector centre (world, m); w unused.
    pub projector: [f32; 4],
    /// Unit normal of the light plane (world); w = its offset n·projector.
    pub plane: [f32; 4],
    /// Sensor body frame x (forward), y (left), z (up) in the world, for the profile points.
    pub body_x: [f32; 4],
    /// Body y axis (world).
    pub body_y: [f32; 4],
    /// Body z axis (world).
    pub body_z: [f32; 4],
    /// fx, fy, cx, cy (px).
    pub intrinsics: [f32; 4],
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Seed of the run.
    pub seed: u32,
    /// Frame index.
    pub frame: u32,
    /// Angular half-width (σ) of the light sheet, rad.
    pub sheet_sigma: f32,
    /// Stripe power (a white surface facing it at 1 m on the sheet's centre).
    pub gain: f32,
    /// Ambient light.
    pub ambient: f32,
    /// Read noise σ.
    pub read_noise: f32,
    /// Least peak brightness of a detected stripe.
    pub threshold: f32,
    /// Sensor index in the rig.
    pub sensor: u32,
    /// Padding to a multiple of 16 bytes.
    pub _pad: [u32; 2],
}

/// One column's stripe. WGSL twin: `StripePoint` in `shaders/light_striper.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuStripePoint {
    /// Triangulated point in the sensor body frame (m); w = range from the camera (m). NaN
    /// where the column has no stripe.
    pub point: [f32; 4],
    /// Sub-pixel stripe row (NaN where none), peak brightness, unused, unused.
    pub row: [f32; 4],
}

/// Time-of-flight camera parameters. WGSL twin: `TofParams` in `shaders/tof.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuTofParams {
    /// World-from-optical rotation, column 0 (image right); w unused.
    pub axis_x: [f32; 4],
    /// Column 1 (image down); w unused.
    pub axis_y: [f32; 4],
    /// Column 2 (forward); w unused.
    pub axis_z: [f32; 4],
    /// Camera centre, where the emitter sits too (world, m); w unused.
    pub origin: [f32; 4],
    /// fx, fy, cx, cy (px).
    pub intrinsics: [f32; 4],
    /// Modulation frequencies, Hz (the first `freq_count`; the rest 0).
    pub frequencies: [f32; 4],
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Sub-rays per pixel along each axis (n × n per pixel).
    pub samples: u32,
    /// Modulation frequencies in use, 1..4.
    pub freq_count: u32,
    /// Surface layer being accumulated (0 = the first surface along the camera ray).
    pub layer: u32,
    /// Surfaces a sub-ray may meet (continuation through transmissive ones).
    pub layers: u32,
    /// Multipath (one-bounce) samples per pixel; 0 = none.
    pub multipath_rays: u32,
    /// Wrap counts of the highest frequency searched: c/(2·gcd) ÷ c/(2·f_max).
    pub candidates: u32,
    /// Seed of the run.
    pub seed: u32,
    /// Frame index.
    pub frame: u32,
    /// Sensor index in the rig.
    pub sensor: u32,
    /// Padding.
    pub _pad0: u32,
    /// Signal electrons per tap of a white Lambertian wall facing the camera at 1 m (the
    /// integration time included).
    pub gain: f32,
    /// Ambient electrons per tap (integration time included).
    pub ambient: f32,
    /// Read noise σ per tap, electrons.
    pub read_noise: f32,
    /// Full-well capacity, electrons: a tap that reaches it saturates the pixel.
    pub full_well: f32,
    /// Least amplitude (electrons) at every frequency of a valid pixel.
    pub min_amplitude: f32,
    /// Least confidence (agreement of the frequencies, 0..1) of a valid pixel.
    pub min_confidence: f32,
    /// Nearest reported distance, m.
    pub min_range: f32,
    /// Farthest reported distance, m.
    pub max_range: f32,
}

/// One time-of-flight pixel. WGSL twin: `TofPixel` in `shaders/tof.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuTofPixel {
    /// Depth along the optical axis, m; NaN unless `status` is 0.
    pub depth: f32,
    /// Measured (unwrapped) distance along the pixel's ray, m, whatever the status.
    pub distance: f32,
    /// Measured amplitude, electrons (mean over the frequencies).
    pub amplitude: f32,
    /// Agreement of the frequencies, 0..1 (1 with a single frequency).
    pub confidence: f32,
    /// 0 valid, 1 amplitude below the threshold, 2 saturated, 3 confidence below the
    /// threshold, 4 distance outside the reported range.
    pub status: u32,
    /// Padding to 32 bytes.
    pub _pad: [u32; 3],
}

/// IR proximity pass parameters. WGSL twin: `IrParams` in `shaders/ir_proximity.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuIrParams {
    /// Transducers of the sensor.
    pub transducers: u32,
    /// Rays per transducer's emitter cone.
    pub rays: u32,
    /// Seed of the run.
    pub seed: u32,
    /// Frame index.
    pub frame: u32,
    /// Sensor index in the rig.
    pub sensor: u32,
    /// Points of the voltage curve (the curve binding).
    pub curve_len: u32,
    /// tan of the emitter cone's half-angle.
    pub tan_half: f32,
    /// 1 / rays: each ray's share of the emitted power.
    pub inv_rays: f32,
    /// Received power of the reference card (90 % white facing the sensor at its maximum
    /// range), 1/m²: signals are relative to it.
    pub p_ref: f32,
    /// Least relative signal of a reading.
    pub min_signal: f32,
    /// Gaussian output noise σ, V.
    pub noise_v: f32,
    /// Output without a reading, V; also the far asymptote of the curve.
    pub no_return_v: f32,
}

/// One IR proximity transducer at the pose of its measurement. WGSL twin: `IrTransducer` in
/// `shaders/ir_proximity.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuIrTransducer {
    /// Emitter lens centre (world, m); w unused.
    pub emitter: [f32; 4],
    /// Receiver (PSD) lens centre (world, m); w unused.
    pub receiver: [f32; 4],
    /// Unit beam axis, transducer x (world); w unused.
    pub axis: [f32; 4],
    /// Unit transducer y, emitter → receiver (world); w unused.
    pub side: [f32; 4],
    /// Unit transducer z (world); w unused.
    pub up: [f32; 4],
}

/// One IR proximity transducer's measurement. WGSL twin: `IrReading` in
/// `shaders/ir_proximity.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuIrReading {
    /// Output voltage, V (noise included).
    pub voltage: f32,
    /// Depth the PSD triangulates (power-weighted, 1/z), m; NaN without a reading.
    pub depth: f32,
    /// Received power relative to the reference card.
    pub signal: f32,
    /// True depth along the beam axis from the emitter, m; +inf when the axis meets nothing.
    pub true_depth: f32,
}

/// Stereo pair parameters of one camera's passes. WGSL twin: `StereoParams` in
/// `shaders/stereo.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuStereoParams {
    /// World-from-optical rotation, column 0 (image right); both cameras share it.
    pub axis_x: [f32; 4],
    /// Column 1 (image down).
    pub axis_y: [f32; 4],
    /// Column 2 (forward).
    pub axis_z: [f32; 4],
    /// Centre of the camera the passes run for (world, m); w unused.
    pub origin: [f32; 4],
    /// Projector centre (world, m); w unused.
    pub projector: [f32; 4],
    /// fx, fy, cx, cy (px) of both cameras and the projector.
    pub intrinsics: [f32; 4],
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// 0 left, 1 right.
    pub camera: u32,
    /// 1 when the dot projector is on.
    pub projector_on: u32,
    /// Seed of the run.
    pub seed: u32,
    /// Frame index.
    pub frame: u32,
    /// Sensor index in the rig.
    pub sensor: u32,
    /// Padding.
    pub _pad0: u32,
    /// Image value of a white Lambertian surface in the ambient light.
    pub ambient: f32,
    /// Image value of a white wall facing the projector at 1 m under a full dot.
    pub gain: f32,
    /// Read noise σ.
    pub read_noise: f32,
    /// Shot noise: σ² = shot_k · signal.
    pub shot_k: f32,
    /// Largest left-right disagreement, px.
    pub lr_max: f32,
    /// Padding to 16 bytes.
    pub _pad: [f32; 3],
}
