//! `rangesim bench --scaling`: how load, build, cast and a whole `render` frame grow with the
//! triangle count, on synthetic terrain-and-boulder scenes written as binary glTF and loaded
//! through a scene file like any user's asset. Peak resident memory per triangle is read from
//! the kernel (`VmHWM`, reset before each render where Linux allows it).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use glam::{DQuat, DVec3};

use crate::accel::Accel;
use crate::bench::synthetic;
use crate::bench::workload::{best_of, camera_rays, hdl64_rays};
use crate::cast::{Backend, Caster, Layout, Query};
use crate::config::{self, RunConfig};
use crate::error::{Error, Result};
use crate::gpu::Gpu;
use crate::pose::Pose;
use crate::render::{self, RenderOptions};

/// Triangle counts of `--scaling`.
pub const SIZES: [usize; 4] = [100_000, 1_000_000, 5_000_000, 20_000_000];

/// One scene size.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ScalingRow {
    /// Triangles in the scene.
    pub triangles: usize,
    /// Scene loading (glTF import, merge), s.
    pub load_s: f64,
    /// BVH2 build, s.
    pub build_s: f64,
    /// Build time over n · log2 n, ns: flat when the build is O(n log n).
    pub build_ns_per_n_log_n: f64,
    /// BVH2 depth.
    pub bvh_depth: usize,
    /// Packing for the CPU backend, s.
    pub cpu_pack_s: f64,
    /// Camera 640 × 480 through the CPU backend, Mrays/s.
    pub camera_cpu_mrays: f64,
    /// HDL-64E scan (64 × 2048) through the CPU backend, Mrays/s.
    pub hdl_cpu_mrays: f64,
    /// Camera 640 × 480 through the WGSL path, Mrays/s (`None`: the scene does not fit the
    /// adapter's buffer limits).
    pub camera_gpu_mrays: Option<f64>,
    /// Why the WGSL path was not measured, if it was not.
    pub gpu_note: Option<String>,
    /// One `render` frame (camera + HDL-64E, auto backend), files written, s; load and build
    /// reported separately above.
    pub render_frame_s: f64,
    /// `render`'s load + build + frame, s.
    pub render_total_s: f64,
    /// Peak resident memory of the process during a run's set-up (the scene loaded, the BVH
    /// built, the cast stage and scene buffers made: what grows with the scene), bytes.
    pub setup_peak_bytes: u64,
    /// (peak during the set-up − resident before it) / triangles.
    pub setup_bytes_per_triangle: f64,
    /// Peak resident memory of the process during `render` (the set-up and one frame with its
    /// files), bytes.
    pub peak_rss_bytes: u64,
    /// (peak during `render` − resident before it) / triangles: the set-up's and the frame's
    /// working set (images, clouds and encoded files, the same whatever the scene) together.
    pub bytes_per_triangle: f64,
}

/// A resident-memory figure of this process from `/proc/self/status` (`VmRSS`, `VmHWM`), bytes.
fn proc_status(key: &str) -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with(key))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Resets `VmHWM` to the current resident size (Linux ≥ 4.0); false where it cannot.
fn reset_peak() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// The sensor height above the terrain at the origin.
fn ground() -> f64 {
    synthetic::height(0.0, 0.0) as f64
}

/// Writes the scene of `triangles` triangles and its scene file into `dir`; returns the file.
pub fn write_scene(dir: &Path, triangles: usize) -> Result<PathBuf> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let name = format!("synthetic-{triangles}");
    let mesh = synthetic::terrain_with_boulders(triangles, 1);
    synthetic::write_glb(&mesh, &dir.join(format!("{name}.glb")))?;
    let g = ground();
    let toml = format!(
        r#"# Synthetic bench scene: terrain with boulders, {n} triangles, z up.
name = "{name}"

[[mesh]]
path = "{name}.glb"
up = "z"

[[sensor]]
name = "front"
kind = "camera"
translation = [0.0, 0.0, {cam}]
width = 640
height = 480
hfov_deg = 90.0
max_range_m = 150.0

[[sensor]]
name = "roof"
kind = "lidar"
preset = "hdl64e"
translation = [0.0, 0.0, {lidar}]

[trajectory]
rate_hz = 10.0

[[trajectory.keyframe]]
t = 0.0
translation = [0.0, 0.0, 0.0]
rotation_deg = [0.0, 0.0, 0.0]

[run]
frames = 1
seed = 1
"#,
        n = mesh.triangle_count(),
        cam = g + 1.8,
        lidar = g + 2.0
    );
    let path = dir.join(format!("{name}.toml"));
    crate::output::atomic::write(&path, toml.as_bytes())?;
    Ok(path)
}

/// Measures one size.
fn measure(gpu: &Gpu, dir: &Path, triangles: usize, repeat: u32) -> Result<ScalingRow> {
    let cfg: RunConfig = config::load(&write_scene(dir, triangles)?)?;
    let t = Instant::now();
    let scene = render::load_scene(&cfg)?;
    let load_s = t.elapsed().as_secs_f64();
    let accel = Arc::new(Accel::build(&scene)?);
    let n = scene.triangles.len();
    let t = Instant::now();
    let cpu = Caster::new(None, accel.clone(), &scene, Backend::Cpu)?;
    let cpu_pack_s = t.elapsed().as_secs_f64();
    let cam_pose = Pose { translation: DVec3::new(0.0, 0.0, ground() + 1.8), rotation: DQuat::IDENTITY };
    let cam = camera_rays(&cam_pose, 640, 480, 90.0);
    let scan = hdl64_rays(DVec3::new(0.0, 0.0, ground() + 2.0));
    let mut out = Vec::new();
    let mrays = |rays: usize, s: f64| rays as f64 / s / 1e6;
    let (s, _) = best_of(repeat, || cpu.cast_host_into(Some(gpu), &cam, Query::Closest, Layout::image(640), &mut out))?;
    let camera_cpu_mrays = mrays(cam.len(), s);
    let (s, _) = best_of(repeat, || cpu.cast_host_into(Some(gpu), &scan, Query::Closest, Layout::image(64), &mut out))?;
    let hdl_cpu_mrays = mrays(scan.len(), s);
    drop(cpu);
    let (camera_gpu_mrays, gpu_note) = match Caster::new(Some(gpu), accel.clone(), &scene, Backend::Gpu) {
        Ok(g) => {
            let (s, _) = best_of(repeat.min(1), || g.cast_host(Some(gpu), &cam, Query::Closest, Layout::image(640)))?;
            (Some(mrays(cam.len(), s)), None)
        }
        Err(e) => (None, Some(e.to_string())),
    };
    let stats = accel.stats;
    drop((scene, accel, out, cam, scan));
    crate::heap::trim();
    let before = proc_status("VmRSS:").unwrap_or(0);
    reset_peak();
    let rig = crate::rig::Rig::new(crate::engine::Engine::Host, &cfg, render::load_scene(&cfg)?, Backend::Auto)?;
    let setup_peak = proc_status("VmHWM:").unwrap_or(0);
    drop(rig);
    crate::heap::trim();
    let before = before.min(proc_status("VmRSS:").unwrap_or(before));
    reset_peak();
    let opts = RenderOptions { frames: Some(1), ..RenderOptions::new(dir.join("out"), Backend::Auto) };
    let t = Instant::now();
    let summary = render::render_on(crate::engine::Engine::Host, &cfg, &opts)?;
    let render_total_s = t.elapsed().as_secs_f64();
    let peak = proc_status("VmHWM:").unwrap_or(0);
    Ok(ScalingRow {
        triangles: n,
        load_s,
        build_s: stats.build_s,
        build_ns_per_n_log_n: stats.build_s * 1e9 / (n as f64 * (n as f64).log2()),
        bvh_depth: stats.max_depth,
        cpu_pack_s,
        camera_cpu_mrays,
        hdl_cpu_mrays,
        camera_gpu_mrays,
        gpu_note,
        render_frame_s: summary.frames_s,
        render_total_s,
        setup_peak_bytes: setup_peak,
        setup_bytes_per_triangle: setup_peak.saturating_sub(before) as f64 / n as f64,
        peak_rss_bytes: peak,
        bytes_per_triangle: peak.saturating_sub(before) as f64 / n as f64,
    })
}

/// Measures every size of `sizes` in a scratch folder (removed afterwards).
pub fn run(gpu: &Gpu, sizes: &[usize], quick: bool) -> Result<Vec<ScalingRow>> {
    let dir = std::env::temp_dir().join(format!("rangesim-scaling-{}", std::process::id()));
    let rows = sizes.iter().map(|&n| measure(gpu, &dir, n, if quick { 1 } else { 3 })).collect();
    let _ = std::fs::remove_dir_all(&dir);
    rows
}

/// The table of `rows`.
pub fn format(rows: &[ScalingRow]) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:>10} {:>7} {:>8} {:>11} {:>5} {:>8} {:>10} {:>10} {:>10} {:>9} {:>9} {:>9} {:>9} {:>8} {:>8}",
        "triangles",
        "load s",
        "build s",
        "ns/(n lg n)",
        "depth",
        "pack s",
        "cam cpu",
        "hdl cpu",
        "cam gpu",
        "frame s",
        "render s",
        "set-up MB",
        "B/tri",
        "peak MB",
        "B/tri"
    );
    for r in rows {
        let gpu = r.camera_gpu_mrays.map_or("-".to_string(), |m| format!("{m:.2}"));
        let _ = writeln!(
            s,
            "{:>10} {:>7.2} {:>8.3} {:>11.2} {:>5} {:>8.3} {:>10.2} {:>10.2} {:>10} {:>9.3} {:>9.2} {:>9.0} {:>9.0} {:>8.0} {:>8.0}",
            r.triangles,
            r.load_s,
            r.build_s,
            r.build_ns_per_n_log_n,
            r.bvh_depth,
            r.cpu_pack_s,
            r.camera_cpu_mrays,
            r.hdl_cpu_mrays,
            gpu,
            r.render_frame_s,
            r.render_total_s,
            r.setup_peak_bytes as f64 / 1e6,
            r.setup_bytes_per_triangle,
            r.peak_rss_bytes as f64 / 1e6,
            r.bytes_per_triangle
        );
        if let Some(note) = &r.gpu_note {
            let _ = writeln!(s, "{:>10}   WGSL path not measured: {note}", "");
        }
    }
    let _ = write!(
        s,
        "(cam/hdl columns in Mrays/s; the camera looks along +x from 1.8 m, the scan from 2 m; set-up: load, build, \
         cast stage and scene buffers, target <= 120 B/tri at 5M; peak: the set-up and one frame with its files)"
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The written scene loads through its scene file with the generated triangle count, z up
    /// as stored, and the sensors standing above the terrain.
    #[test]
    fn synthetic_scene_round_trips_through_the_loader() {
        let dir = tempfile::tempdir().unwrap();
        let path = write_scene(dir.path(), 20_000).unwrap();
        let cfg = config::load(&path).unwrap();
        let scene = render::load_scene(&cfg).unwrap();
        let mesh = synthetic::terrain_with_boulders(20_000, 1);
        assert_eq!(scene.triangles.len(), mesh.triangle_count());
        let (lo, hi) = scene.bounds().unwrap();
        assert!((lo.x + synthetic::HALF_SIZE_M).abs() < 1e-3 && (hi.y - synthetic::HALF_SIZE_M).abs() < 1e-3);
        assert!(hi.z < 10.0 && lo.z > -3.0, "z up: heights within a few metres ({lo}, {hi})");
        assert_eq!(cfg.sensors.len(), 2);
        assert!((cfg.sensors[0].mount.translation.z - (ground() + 1.8)).abs() < 1e-9);
    }
}
