//! `rangesim bench`: for each shipped scene and a synthetic 1M-triangle one, BVH build time,
//! rays/s of the cast core for a 640×480 camera and an HDL-64E-like scan (64 × 2048 rays) on
//! the WGSL path, the native CPU backend and the CPU reference traversal side by side, each
//! sensor's frame rate on both backends, and end-to-end frames/s of `render` (ray generation,
//! cast, post-processing, readback and file writing); then the moving street cast as two
//! levels against one flattened tree, and the top-level rebuild (`moving.rs`). `--verbose`
//! adds where a cast and a `render` frame spend their time; `--scaling` the growth with the
//! triangle count.

pub mod grid;
pub mod matching;
pub mod moving;
pub mod scaling;
pub mod synthetic;
pub mod workload;
pub mod writers;

use std::fmt::Write as _;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;

use crate::accel::Accel;
use crate::cast::{Backend, Caster, Layout, Query};
use crate::config::{self, RunConfig};
use crate::cpu::reference;
use crate::engine::Engine;
use crate::error::{Error, Result};
use crate::gpu::Gpu;
use crate::layout::{GpuHit, GpuRay};
use crate::render::{self, RenderOptions};
use workload::Still;
pub use workload::{best_of, camera_rays, hdl64_rays};

/// Shipped scenes measured, in order.
const SCENES: [&str; 2] = ["room.toml", "yard.toml"];
/// Triangles of the synthetic scene measured after them.
const MILLION: usize = 1_000_000;

/// What `rangesim bench` runs.
#[derive(Debug, Clone, Default)]
pub struct BenchOptions {
    /// One repeat instead of three (a quick look, not a measurement).
    pub quick: bool,
    /// Adds the stage profile of a cast and of a `render` frame.
    pub verbose: bool,
    /// Runs the triangle-count scaling series instead of the scene workloads.
    pub scaling: bool,
    /// Runs the moving-world figures only.
    pub moving: bool,
    /// Runs the occupancy-grid figures only.
    pub grids: bool,
    /// Runs the scan-matching figures only.
    pub matching: bool,
    /// Profiles only the `render` frames of this scene file, stage by stage.
    pub profile: Option<std::path::PathBuf>,
}

/// One measured workload.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CastFigures {
    /// Workload name.
    pub workload: String,
    /// Rays per cast.
    pub rays: usize,
    /// Fraction of rays that hit.
    pub hit_fraction: f64,
    /// Mrays/s through the WGSL traversal on the adapter (host rays → host hits).
    pub gpu_mrays: f64,
    /// Mrays/s through the native CPU backend.
    pub cpu_mrays: f64,
    /// Mrays/s through the CPU reference traversal (BVH2, all cores).
    pub reference_mrays: f64,
    /// Ray layout the CPU backend was given.
    pub layout: String,
}

/// Figures of one scene.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SceneFigures {
    /// Scene name.
    pub scene: String,
    /// Triangles.
    pub triangles: usize,
    /// Scene loading, s.
    pub load_s: f64,
    /// BVH2 build (GPU layout and reference), s.
    pub bvh2_build_s: f64,
    /// Packing for the CPU backend, s.
    pub cpu_pack_s: f64,
    /// Cast workloads.
    pub casts: Vec<CastFigures>,
    /// `render` frames/s end to end (files written), by path ([`PATHS`]).
    pub render_fps: Vec<(String, f64)>,
    /// The path `--backend auto` takes on this machine.
    pub auto_path: String,
    /// HDL-64E lidar scans (ray generation, casts, echoes, returns, readback).
    pub lidar: Vec<LidarFigures>,
    /// Sonar: a 24-transducer ring fired together, 4096 rays each, 3 bounces: pings/s per path.
    pub sonar_pings_per_s: Vec<(String, f64)>,
    /// Kinect v1 frames/s at 640 × 480 (camera and projector rays, IR, block matching) per path.
    pub structured_light_fps: Vec<(String, f64)>,
    /// Light striper frames/s at 640 × 480 (a red grid of 5 stripes and 5 crossing sheets: rays
    /// and shadow rays through glass, the RGB image, per-line peaks, crossings, and the
    /// verdict) per path.
    pub light_striper_fps: Vec<(String, f64)>,
    /// Kinect v2 time-of-flight frames/s at 512 × 424 (2 × 2 sub-rays, glass layers, 4
    /// multipath samples, taps, unwrapping) per path.
    pub tof_fps: Vec<(String, f64)>,
    /// Stereo pairs (both cameras' rays through glass, images, two block matches, the
    /// left-right check) frames/s per path: the D435 at 848 × 480 with its projector, and the
    /// passive generic pair at 1280 × 720.
    pub stereo_fps: Vec<StereoFigures>,
}

/// One stereo workload on one path.
#[derive(Debug, Clone, serde::Serialize)]
pub struct StereoFigures {
    /// The preset.
    pub preset: String,
    /// Path name ([`PATHS`]).
    pub backend: String,
    /// Frames per second.
    pub fps: f64,
}

/// One lidar workload.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LidarFigures {
    /// Workload name.
    pub workload: String,
    /// Sub-rays per scan (beams × sub-rays).
    pub rays: usize,
    /// Path ([`PATHS`]).
    pub backend: String,
    /// Sub-rays per second through the whole lidar pipeline, millions.
    pub mrays: f64,
    /// Scans per second.
    pub scans_per_s: f64,
}

fn measure(
    gpu: &Gpu,
    name: &str,
    rays: &[GpuRay],
    gpu_caster: &Caster,
    cpu_caster: &Caster,
    accel: &Accel,
    material: &[u32],
    repeat: u32,
    layout: Layout,
) -> Result<CastFigures> {
    let mrays = |s: f64| rays.len() as f64 / s / 1e6;
    let (gs, hits) = best_of(repeat, || gpu_caster.cast_host(Some(gpu), rays, Query::Closest, layout))?;
    let mut out = Vec::new();
    let (cs, _) = best_of(repeat, || cpu_caster.cast_host_into(Some(gpu), rays, Query::Closest, layout, &mut out))?;
    let (rs, _) = best_of(repeat, || {
        Ok(rays.par_iter().map(|r| reference::trace(accel, material, r, Query::Closest)).collect::<Vec<GpuHit>>())
    })?;
    Ok(CastFigures {
        workload: name.into(),
        rays: rays.len(),
        hit_fraction: hits.iter().filter(|h| h.is_hit()).count() as f64 / rays.len().max(1) as f64,
        gpu_mrays: mrays(gs),
        cpu_mrays: mrays(cs),
        reference_mrays: mrays(rs),
        layout: match layout {
            Layout::Linear => "linear".into(),
            Layout::Scattered => "scattered".into(),
            Layout::Image { width, tile_width } => format!("{width}-wide image, tiles {tile_width} wide"),
        },
    })
}

fn bench_scene(gpu: &Gpu, cfg: &RunConfig, quick: bool) -> Result<SceneFigures> {
    let repeat = if quick { 1 } else { 3 };
    let t = Instant::now();
    let scene = render::load_scene(cfg)?;
    let load_s = t.elapsed().as_secs_f64();
    let accel = Arc::new(Accel::build(&scene)?);
    let gpu_caster = Caster::new(Some(gpu), accel.clone(), &scene, Backend::Gpu)?;
    let t = Instant::now();
    let cpu_caster = Caster::new(None, accel.clone(), &scene, Backend::Cpu)?;
    let cpu_pack_s = t.elapsed().as_secs_f64();
    // The first sensor's pose at frame 0 places the camera and the scanner.
    let pose =
        cfg.sensors.first().map(|s| cfg.trajectory.pose_at(cfg.frame_time(0)).compose(&s.mount)).unwrap_or_default();
    let cam = camera_rays(&pose, 640, 480, 90.0);
    let scan = hdl64_rays(pose.translation);
    let casts = vec![
        measure(
            gpu,
            "camera 640x480",
            &cam,
            &gpu_caster,
            &cpu_caster,
            &accel,
            &scene.material,
            repeat,
            Layout::image(640),
        )?,
        measure(
            gpu,
            "hdl64e 64x2048",
            &scan,
            &gpu_caster,
            &cpu_caster,
            &accel,
            &scene.material,
            repeat,
            Layout::image(64),
        )?,
    ];
    let frames = if quick { 2 } else { 5 };
    let out = std::env::temp_dir().join(format!("rangesim-bench-{}", std::process::id()));
    let fps = |engine: Engine, backend: Backend| -> Result<f64> {
        let _ = std::fs::remove_dir_all(&out);
        let opts = RenderOptions { frames: Some(frames), ..RenderOptions::new(&out, backend) };
        let s = render::render_on(engine, cfg, &opts)?;
        Ok(s.rendered as f64 / s.frames_s)
    };
    // One still rig per engine (the scene's buffers made once) for every sensor workload.
    let on_gpu = Still::new(Engine::Gpu(gpu), &scene, pose);
    let native = Still::new(Engine::Host, &scene, pose);
    let paths = [
        Path3 { name: PATHS[0], still: &on_gpu, caster: &gpu_caster },
        Path3 { name: PATHS[1], still: &on_gpu, caster: &cpu_caster },
        Path3 { name: PATHS[2], still: &native, caster: &cpu_caster },
    ];
    let lidar = lidar_figures(&paths, repeat)?;
    let sonar_pings_per_s = sonar_figures(&paths, repeat)?;
    let structured_light_fps = structured_light_figures(&paths, repeat)?;
    let light_striper_fps = light_striper_figures(&paths, repeat)?;
    let tof_fps = tof_figures(&paths, repeat)?;
    let stereo_fps = stereo_figures(&paths, repeat)?;
    let render_fps = vec![
        (PATHS[0].to_string(), fps(Engine::Gpu(gpu), Backend::Gpu)?),
        (PATHS[1].to_string(), fps(Engine::Gpu(gpu), Backend::Cpu)?),
        (PATHS[2].to_string(), fps(Engine::Host, Backend::Cpu)?),
    ];
    let _ = std::fs::remove_dir_all(&out);
    Ok(SceneFigures {
        scene: cfg.name.clone(),
        triangles: scene.triangles.len(),
        load_s,
        bvh2_build_s: accel.stats.build_s,
        cpu_pack_s,
        casts,
        render_fps,
        auto_path: if gpu.is_software() { PATHS[2] } else { PATHS[0] }.into(),
        lidar,
        sonar_pings_per_s,
        structured_light_fps,
        light_striper_fps,
        tof_fps,
        stereo_fps,
    })
}

/// The three ways a frame can run: every pass and the cast in WGSL; WGSL passes around the
/// native cast (`--backend gpu` casting on the CPU backend, what a software adapter ran before
/// the native passes); every pass native (`--backend cpu`).
pub const PATHS: [&str; 3] = ["wgsl", "wgsl+cpu-cast", "native"];

/// One path's engine, rig and caster.
struct Path3<'a> {
    name: &'static str,
    still: &'a Still<'a>,
    caster: &'a Caster,
}

/// Frames/s of a 640 × 480 Kinect v1 (both ray passes, IR, reference once, block matching).
fn structured_light_figures(paths: &[Path3], repeat: u32) -> Result<Vec<(String, f64)>> {
    use crate::sensor::structured_light::{StructuredLight, StructuredLightConfig};
    let make = |e: Engine| StructuredLight::new(e, StructuredLightConfig::kinect_v1());
    Ok(per_second(per_path(paths, repeat, make, |sl, ctx| sl.render(ctx))?))
}

/// The bench's light striper: 640 × 480, a red grid of 5 stripes 7° apart and 5 crossing
/// sheets 8° apart, working depths 0.6–2 m.
fn striper_grid() -> crate::sensor::light_striper::LightStriperConfig {
    use crate::sensor::light_striper::{LightStriperConfig, Pattern};
    LightStriperConfig {
        intrinsics: crate::product::Intrinsics::from_hfov(640, 480, 70.0),
        pattern: Pattern::Grid,
        stripes: 5,
        stripe_pitch_deg: 15.0,
        stripe_spacing_deg: 7.0,
        columns: 5,
        column_spacing_deg: 8.0,
        depth_m: [0.6, 2.0],
        color: Some([1.0, 0.0, 0.0]),
        ambient: 0.2,
        ..LightStriperConfig::default()
    }
}

/// Frames/s of [`striper_grid`], the verdict included.
fn light_striper_figures(paths: &[Path3], repeat: u32) -> Result<Vec<(String, f64)>> {
    use crate::sensor::light_striper::LightStriper;
    let cfg = striper_grid();
    cfg.check_sheets().map_err(|(key, why)| crate::error::Error::Limit(format!("bench striper `{key}`: {why}")))?;
    let make = |e: Engine| LightStriper::new(e, cfg.clone());
    Ok(per_second(per_path(paths, repeat, make, |ls, ctx| {
        let f = ls.render(ctx)?;
        ls.judge(&f, &ctx.pose, 1)
    })?))
}

/// Frames/s of a 512 × 424 Kinect v2 time-of-flight camera (its preset: sub-rays, layers,
/// multipath bounce and visibility casts, taps, unwrapping).
fn tof_figures(paths: &[Path3], repeat: u32) -> Result<Vec<(String, f64)>> {
    use crate::sensor::tof::{Tof, TofConfig};
    let make = |e: Engine| Tof::new(e, TofConfig::kinect_v2());
    Ok(per_second(per_path(paths, repeat, make, |tof, ctx| tof.render(ctx))?))
}

/// Frames/s of the two stereo presets (`realsense_d435` with its projector, `generic` passive).
fn stereo_figures(paths: &[Path3], repeat: u32) -> Result<Vec<StereoFigures>> {
    use crate::sensor::stereo::{Stereo, StereoConfig};
    let mut out = Vec::new();
    for cfg in [StereoConfig::realsense_d435(), StereoConfig::generic()] {
        let make = |e: Engine| Stereo::new(e, cfg.clone());
        for (backend, fps) in per_second(per_path(paths, repeat, make, |s, ctx| s.render(ctx))?) {
            out.push(StereoFigures { preset: cfg.preset.clone(), backend, fps });
        }
    }
    Ok(out)
}

/// Pings/s of a Polaroid 24-ring (4096 rays per transducer, 3 bounces, simultaneous firing).
fn sonar_figures(paths: &[Path3], repeat: u32) -> Result<Vec<(String, f64)>> {
    use crate::sensor::sonar::Sonar;
    let cfg = sonar_ring24();
    let make = |e: Engine| Sonar::new(e, cfg.clone());
    Ok(per_second(per_path(paths, repeat, make, |sonar, ctx| sonar.ping(ctx))?))
}

/// The bench's sonar ([`SONAR_ROW`]): a ring of 24 Polaroid 6500 transducers, 0.2 m in radius.
fn sonar_ring24() -> crate::sensor::sonar::SonarConfig {
    use crate::sensor::sonar::{Ring, SonarConfig};
    let mut cfg = SonarConfig::polaroid6500();
    cfg.transducers.ring = Some(Ring { count: 24, radius_m: 0.2, height_m: 0.0, start_deg: 0.0 });
    cfg
}

/// The bench's HDL-64E with `subrays` sub-rays a beam.
fn hdl64e(subrays: u32) -> crate::sensor::lidar::LidarConfig {
    let mut cfg = crate::sensor::lidar::LidarConfig::hdl64e();
    cfg.subrays = subrays;
    cfg
}

/// Seconds per call by path → calls per second.
fn per_second(times: Vec<(String, f64)>) -> Vec<(String, f64)> {
    times.into_iter().map(|(name, s)| (name, 1.0 / s)).collect()
}

/// Builds a sensor with `make` on every path's engine and times `op` on it (best of
/// `repeat`); returns seconds per call by path name.
fn per_path<S, T>(
    paths: &[Path3],
    repeat: u32,
    make: impl Fn(Engine) -> Result<S>,
    mut op: impl FnMut(&mut S, &crate::sensor::plugin::FrameCtx) -> Result<T>,
) -> Result<Vec<(String, f64)>> {
    paths
        .iter()
        .map(|p| {
            let mut sensor = make(p.still.engine)?;
            let ctx = p.still.ctx(p.caster);
            let (s, _) = best_of(repeat, || op(&mut sensor, &ctx))?;
            Ok((p.name.to_string(), s))
        })
        .collect()
}

/// HDL-64E scans with 1 and 7 sub-rays per beam from `pose`, on each path.
fn lidar_figures(paths: &[Path3], repeat: u32) -> Result<Vec<LidarFigures>> {
    use crate::sensor::lidar::Lidar;
    let mut out = Vec::new();
    for subrays in [1, 7] {
        let lc = hdl64e(subrays);
        let rays = 64 * 2048 * subrays as usize;
        let make = |e: Engine| Lidar::new(e, lc.clone());
        for (backend, s) in per_path(paths, repeat, make, |lidar, ctx| lidar.scan(ctx))? {
            out.push(LidarFigures {
                workload: format!("hdl64e x{subrays} sub-rays"),
                rays,
                backend,
                mrays: rays as f64 / s / 1e6,
                scans_per_s: 1.0 / s,
            });
        }
    }
    Ok(out)
}

/// Runs the benchmark over the shipped scenes in `dir` (and the synthetic ones) and formats
/// the report.
pub fn run(dir: &Path, opts: BenchOptions) -> Result<String> {
    let gpu = Gpu::new()?;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "rangesim bench — adapter: {} ({:?}), {} CPU threads, CPU kernel {}",
        gpu.info.name,
        gpu.info.backend,
        rayon::current_num_threads(),
        crate::cpu::packet::Isa::detect().name()
    );
    if opts.scaling {
        let rows = scaling::run(&gpu, &scaling::SIZES, opts.quick)?;
        let _ = writeln!(s, "\nscaling (synthetic terrain with boulders):\n{}", scaling::format(&rows));
        let _ = write!(s, "\njson: {}", serde_json::to_string(&rows).unwrap_or_default());
        return Ok(s);
    }
    if opts.grids {
        let grids = grid::run(&gpu, dir, opts.quick)?;
        s.push_str(&grid::format(&grids));
        let _ = write!(s, "\njson grids: {}", serde_json::to_string(&grids).unwrap_or_default());
        return Ok(s);
    }
    if opts.matching {
        let figures = matching::run(dir, opts.quick)?;
        s.push_str(&matching::format(&figures));
        let _ = write!(s, "\njson matching: {}", serde_json::to_string(&figures).unwrap_or_default());
        return Ok(s);
    }
    if let Some(path) = &opts.profile {
        let _ = writeln!(s, "\nprofile (while profiling, every GPU pass waits for the queue: times are its own)");
        let cfg = config::load(path)?;
        profile_render(&mut s, &gpu, &cfg, if opts.quick { 2 } else { 8 })?;
        profile_workloads(&mut s, &cfg)?;
        return Ok(s);
    }
    if opts.moving {
        let moving = moving::run(&gpu, dir, opts.quick)?;
        s.push_str(&moving::format(&moving));
        let _ = write!(s, "\njson moving: {}", serde_json::to_string(&moving).unwrap_or_default());
        return Ok(s);
    }
    let mut configs = Vec::new();
    for name in SCENES {
        let path = dir.join(name);
        if !path.is_file() {
            return Err(Error::io(&path, std::io::Error::new(std::io::ErrorKind::NotFound, "shipped scene missing")));
        }
        configs.push(config::load(&path)?);
    }
    let scratch = std::env::temp_dir().join(format!("rangesim-bench-scenes-{}", std::process::id()));
    configs.push(config::load(&scaling::write_scene(&scratch, MILLION)?)?);
    let figures: Vec<SceneFigures> = configs.iter().map(|c| bench_scene(&gpu, c, opts.quick)).collect::<Result<_>>()?;
    for f in &figures {
        format_scene(&mut s, f);
    }
    let moving = moving::run(&gpu, dir, opts.quick)?;
    s.push_str(&moving::format(&moving));
    let grids = grid::run(&gpu, dir, opts.quick)?;
    s.push_str(&grid::format(&grids));
    let matches = matching::run(dir, opts.quick)?;
    s.push_str(&matching::format(&matches));
    if opts.verbose {
        let _ = writeln!(s, "\nprofile (while profiling, every GPU pass waits for the queue: times are its own)");
        profile_cast(&mut s, &gpu, &configs[0])?;
        let rows = writers::table(Engine::Gpu(&gpu), &configs[0])?;
        let _ = writeln!(
            s,
            "\nwriter: every image of one {} frame, every lossless compression (one thread; * = used)",
            configs[0].name
        );
        s.push_str(&writers::format(&rows));
        for cfg in &configs {
            profile_render(&mut s, &gpu, cfg, 2)?;
        }
    }
    let _ = std::fs::remove_dir_all(&scratch);
    let _ = write!(s, "\njson: {}", serde_json::to_string(&figures).unwrap_or_default());
    let _ = write!(s, "\njson moving: {}", serde_json::to_string(&moving).unwrap_or_default());
    let _ = write!(s, "\njson grids: {}", serde_json::to_string(&grids).unwrap_or_default());
    let _ = write!(s, "\njson matching: {}", serde_json::to_string(&matches).unwrap_or_default());
    Ok(s)
}

/// Appends the profile `table` of an operation that took `total_s` on the thread that ran it:
/// each stage's whole and own time (the whole less the stages inside it), and how much of the
/// wall named stages account for.
fn format_profile(s: &mut String, title: &str, total_s: f64, table: &crate::profile::Table) {
    let _ = writeln!(s, "\n  {title}: {:.1} ms wall", total_s * 1e3);
    let _ = writeln!(s, "    {:<52} {:>10} {:>10} {:>7} {:>7}", "stage", "whole ms", "own ms", "calls", "own %");
    let line = |s: &mut String, r: &crate::profile::Row, indent: usize| {
        let stage = format!("{:indent$}{}", "", r.stage);
        let _ = writeln!(
            s,
            "    {stage:<52} {:>10.2} {:>10.2} {:>7} {:>6.1}%{}",
            r.total_s * 1e3,
            r.self_s * 1e3,
            r.calls,
            100.0 * r.self_s / total_s.max(1e-12),
            if r.frame { "  (own = unnamed)" } else { "" }
        );
    };
    // Each frame span, then the stages that ran inside it.
    for r in table.rows.iter().filter(|r| r.frame_of.is_none()) {
        line(s, r, 0);
        for inner in table.rows.iter().filter(|i| i.frame_of.as_deref() == Some(r.stage.as_str())) {
            line(s, inner, 2);
        }
    }
    let _ = writeln!(s, "    named: {:.1}% of the wall", 100.0 * table.named_share(total_s));
}

/// Where one cast of the scene's camera rays goes, on each backend: building, packing,
/// upload, traversal, readback.
fn profile_cast(s: &mut String, gpu: &Gpu, cfg: &RunConfig) -> Result<()> {
    let scene = render::load_scene(cfg)?;
    let pose =
        cfg.sensors.first().map(|s| cfg.trajectory.pose_at(cfg.frame_time(0)).compose(&s.mount)).unwrap_or_default();
    let cam = camera_rays(&pose, 640, 480, 90.0);
    for backend in [Backend::Gpu, Backend::Cpu] {
        crate::profile::enable(true);
        let t = Instant::now();
        let accel = Arc::new(Accel::build(&scene)?);
        let caster = Caster::new(Some(gpu), accel, &scene, backend)?;
        caster.cast_host(Some(gpu), &cam, Query::Closest, Layout::image(640))?;
        let total = t.elapsed().as_secs_f64();
        crate::profile::enable(false);
        let table = crate::profile::take();
        format_profile(
            s,
            &format!("{}: build + one 640x480 camera cast, {} backend", cfg.name, backend.name()),
            total,
            &table,
        );
    }
    Ok(())
}

/// Where `frames` `render` frames of the scene's rig go on the native path and on the WGSL
/// passes (around the native cast), files written.
fn profile_render(s: &mut String, gpu: &Gpu, cfg: &RunConfig, frames: u32) -> Result<()> {
    for (engine, path) in [(Engine::Host, PATHS[2]), (Engine::Gpu(gpu), PATHS[1])] {
        let out = std::env::temp_dir().join(format!("rangesim-bench-profile-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let opts = RenderOptions { frames: Some(frames), ..RenderOptions::new(&out, Backend::Cpu) };
        crate::profile::enable(true);
        let t = Instant::now();
        let summary = render::render_on(engine, cfg, &opts);
        let total = t.elapsed().as_secs_f64();
        crate::profile::enable(false);
        let table = crate::profile::take();
        let _ = std::fs::remove_dir_all(&out);
        let summary = summary?;
        let title = format!(
            "{}: render of {frames} frames ({:.1} frames/s), {path} path (load {:.1} ms, build {:.1} ms, frames {:.1} ms; file writing overlaps the next frame)",
            cfg.name,
            frames as f64 / summary.frames_s,
            summary.load_s * 1e3,
            summary.build_s * 1e3,
            summary.frames_s * 1e3
        );
        format_profile(s, &title, total, &table);
    }
    Ok(())
}

/// Where one frame of each heavy sensor workload of `bench` goes in the scene of `cfg`, on
/// the native path (after one warm-up frame).
fn profile_workloads(s: &mut String, cfg: &RunConfig) -> Result<()> {
    use crate::sensor::lidar::Lidar;
    use crate::sensor::sonar::Sonar;
    use crate::sensor::stereo::{Stereo, StereoConfig};
    use crate::sensor::tof::{Tof, TofConfig};
    let scene = render::load_scene(cfg)?;
    let caster = Caster::new(None, Arc::new(Accel::build(&scene)?), &scene, Backend::Cpu)?;
    let pose =
        cfg.sensors.first().map(|s| cfg.trajectory.pose_at(cfg.frame_time(0)).compose(&s.mount)).unwrap_or_default();
    let still = Still::new(Engine::Host, &scene, pose);
    let ctx = still.ctx(&caster);
    let mut one = |title: &str, op: &mut dyn FnMut() -> Result<()>| -> Result<()> {
        op()?;
        crate::profile::enable(true);
        let t = Instant::now();
        let done = op();
        let total = t.elapsed().as_secs_f64();
        crate::profile::enable(false);
        let table = crate::profile::take();
        done?;
        format_profile(s, &format!("{}: one frame of {title}, native path", cfg.name), total, &table);
        Ok(())
    };
    let tof = Tof::new(Engine::Host, TofConfig::kinect_v2())?;
    one(TOF_ROW, &mut || tof.render(&ctx).map(drop))?;
    for (preset, what) in [(StereoConfig::realsense_d435(), STEREO_ROWS[0]), (StereoConfig::generic(), STEREO_ROWS[1])]
    {
        let mut stereo = Stereo::new(Engine::Host, preset)?;
        one(what, &mut || stereo.render(&ctx).map(drop))?;
    }
    let mut sonar = Sonar::new(Engine::Host, sonar_ring24())?;
    one(SONAR_ROW, &mut || sonar.ping(&ctx).map(drop))?;
    let lidar = Lidar::new(Engine::Host, hdl64e(7))?;
    one("lidar hdl64e x7 sub-rays", &mut || lidar.scan(&ctx).map(drop))
}

/// Appends the figures of one scene.
fn format_scene(s: &mut String, f: &SceneFigures) {
    let _ = writeln!(
        s,
        "\n{}: {} triangles, load {:.3} s, BVH2 build {:.3} s, CPU backend packing {:.3} s",
        f.scene, f.triangles, f.load_s, f.bvh2_build_s, f.cpu_pack_s
    );
    let _ = writeln!(
        s,
        "  {:<16} {:>8} {:>6} {:>12} {:>12} {:>12} {:>9} {:>9}",
        "workload", "rays", "hit", "gpu Mray/s", "cpu Mray/s", "ref Mray/s", "gpu/ref", "cpu/ref"
    );
    for c in &f.casts {
        let _ = writeln!(
            s,
            "  {:<16} {:>8} {:>5.0}% {:>12.3} {:>12.3} {:>12.3} {:>8.2}x {:>8.2}x",
            c.workload,
            c.rays,
            c.hit_fraction * 100.0,
            c.gpu_mrays,
            c.cpu_mrays,
            c.reference_mrays,
            c.gpu_mrays / c.reference_mrays,
            c.cpu_mrays / c.reference_mrays
        );
    }
    let _ = writeln!(
        s,
        "  sensor pipelines, per path ({}); native/ratio = native ÷ wgsl+cpu-cast; target: the native figure \
         asked of a 2-core AVX-512 machine at about 4.5 GHz",
        PATHS.join(" | ")
    );
    let row = |s: &mut String, what: &str, unit: &str, v: &[(String, f64)]| {
        let get = |p: &str| v.iter().find(|(n, _)| n == p).map_or(f64::NAN, |x| x.1);
        let target = target(&f.scene, what).map_or(String::new(), |t| {
            format!("  target ≥ {t} ({})", if get(PATHS[2]) >= t { "met" } else { "not met" })
        });
        let _ = writeln!(
            s,
            "  {what:<44} {:>9.2} {:>9.2} {:>9.2} {unit:<9} native {:>6.1}x{target}",
            get(PATHS[0]),
            get(PATHS[1]),
            get(PATHS[2]),
            get(PATHS[2]) / get(PATHS[1])
        );
    };
    for subrays in [1, 7] {
        let w = format!("hdl64e x{subrays} sub-rays");
        let v: Vec<(String, f64)> =
            f.lidar.iter().filter(|l| l.workload == w).map(|l| (l.backend.clone(), l.scans_per_s)).collect();
        row(s, &format!("lidar {w}"), "scans/s", &v);
    }
    row(s, SONAR_ROW, "pings/s", &f.sonar_pings_per_s);
    row(s, "structured light 640x480 (Kinect v1)", "frames/s", &f.structured_light_fps);
    row(s, "light striper 640x480 (red grid 5+5 sheets)", "frames/s", &f.light_striper_fps);
    row(s, TOF_ROW, "frames/s", &f.tof_fps);
    for (preset, what) in [("realsense_d435", STEREO_ROWS[0]), ("generic", STEREO_ROWS[1])] {
        let v: Vec<(String, f64)> =
            f.stereo_fps.iter().filter(|r| r.preset == preset).map(|r| (r.backend.clone(), r.fps)).collect();
        row(s, what, "frames/s", &v);
    }
    row(s, &format!("{RENDER_ROW} (auto: {})", f.auto_path), "frames/s", &f.render_fps);
}

const SONAR_ROW: &str = "sonar 24-ring x4096 rays x3 bounces";
const TOF_ROW: &str = "time of flight 512x424 (Kinect v2)";
const STEREO_ROWS: [&str; 2] = ["stereo 848x480 (D435, projector)", "stereo 1280x720 (generic, passive)"];
const RENDER_ROW: &str = "render, end to end";

/// The native rate asked of row `what` of scene `scene` (frames, pings or scans per second on
/// a 2-core AVX-512 machine at about 4.5 GHz), where one is set.
fn target(scene: &str, what: &str) -> Option<f64> {
    let room = |w: &str| match w {
        _ if w.starts_with(RENDER_ROW) => Some(10.0),
        TOF_ROW => Some(15.0),
        _ if w == STEREO_ROWS[0] => Some(15.0),
        _ if w == STEREO_ROWS[1] => Some(5.0),
        SONAR_ROW => Some(25.0),
        "lidar hdl64e x7 sub-rays" => Some(60.0),
        _ => None,
    };
    match scene {
        "room" => room(what),
        "yard" if what.starts_with(RENDER_ROW) => Some(25.0),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    /// Each row the speed targets name has its target, on its scene only.
    #[test]
    fn targets_sit_beside_their_rows() {
        use super::{target, RENDER_ROW, SONAR_ROW, STEREO_ROWS, TOF_ROW};
        assert_eq!(target("room", &format!("{RENDER_ROW} (auto: native)")), Some(10.0));
        assert_eq!(target("yard", &format!("{RENDER_ROW} (auto: native)")), Some(25.0));
        assert_eq!(target("room", TOF_ROW), Some(15.0));
        assert_eq!(target("room", STEREO_ROWS[0]), Some(15.0));
        assert_eq!(target("room", STEREO_ROWS[1]), Some(5.0));
        assert_eq!(target("room", SONAR_ROW), Some(25.0));
        assert_eq!(target("room", "lidar hdl64e x7 sub-rays"), Some(60.0));
        assert_eq!(target("room", "lidar hdl64e x1 sub-rays"), None);
        assert_eq!(target("yard", TOF_ROW), None);
        assert_eq!(target("terrain", &format!("{RENDER_ROW} (auto: native)")), None);
    }

    /// The bench's striper is a pattern the sensor accepts (its sheets' bands do not overlap).
    #[test]
    fn the_bench_striper_is_a_valid_pattern() {
        super::striper_grid().check_sheets().unwrap_or_else(|(key, why)| panic!("{key}: {why}"));
    }
}
