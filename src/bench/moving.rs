//! The moving-world figures of `rangesim bench`: the shipped street with its traffic grown to
//! [`STREET_INSTANCES`] moving instances, cast as two levels (static world, shared mesh trees,
//! a top-level tree) against the same frame flattened into one tree; and the top-level
//! rebuild of [`TLAS_INSTANCES`] instances, in the tree and on each backend.

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use glam::{DVec3, Mat4};

use crate::accel::instances::{Instanced, Tlas};
use crate::accel::Accel;
use crate::bench::workload::{best_of, camera_rays, hdl64_rays, paired};
use crate::cast::{Backend, Caster, Layout, Query};
use crate::config;
use crate::error::{Error, Result};
use crate::gpu::Gpu;
use crate::pose::{Pose, Twist};
use crate::scene::motion::Motion;
use crate::scene::{Scene, SceneObject};

/// Moving instances of the street workload.
pub const STREET_INSTANCES: usize = 50;
/// Instances of the top-level rebuild workload.
pub const TLAS_INSTANCES: usize = 1000;
/// The frame time the street is measured at, s.
const AT_S: f64 = 1.5;

/// One cast workload, flattened against two-level, per backend.
#[derive(Debug, Clone, serde::Serialize)]
pub struct MovingCast {
    /// Workload name.
    pub workload: String,
    /// Backend name.
    pub backend: String,
    /// Rays per cast.
    pub rays: usize,
    /// Mrays/s, the frame flattened into one tree.
    pub flat_mrays: f64,
    /// Mrays/s, two levels.
    pub two_level_mrays: f64,
    /// Two levels' rays/s over the flattened tree's: the median of casts paired in turn.
    pub ratio: f64,
}

/// The moving-world figures.
#[derive(Debug, Clone, serde::Serialize)]
pub struct MovingFigures {
    /// Moving instances in the street workload, and the distinct meshes they share.
    pub instances: usize,
    /// Distinct meshes.
    pub meshes: usize,
    /// Casts.
    pub casts: Vec<MovingCast>,
    /// Top-level tree of [`TLAS_INSTANCES`] instances: build, ms.
    pub tlas_build_ms: f64,
    /// The same placed on the native backend (build and copy), ms.
    pub tlas_place_cpu_ms: f64,
    /// The same placed on the device (build and upload), ms.
    pub tlas_place_gpu_ms: f64,
    /// Rebuilding the one flattened tree of that frame instead (all its triangles), ms.
    pub flat_rebuild_ms: f64,
}

/// `scene` with copies of its moving objects added until `n` move: each copy drives at its
/// original's velocity from its original's start, shifted along the street by 7 m per copy
/// (and by 1.2 m sideways per round), so the traffic spreads out.
pub fn with_traffic(scene: &Scene, n: usize) -> Result<Scene> {
    let mut out = scene.clone();
    let moving: Vec<usize> = (0..scene.objects.len()).filter(|&i| scene.objects[i].motion.moves()).collect();
    if moving.is_empty() {
        return Err(Error::Limit("the street workload needs a moving object".into()));
    }
    let mut k = 0;
    while out.objects.iter().filter(|o| o.motion.moves()).count() < n {
        let src = &scene.objects[moving[k % moving.len()]];
        let round = (k / moving.len() + 1) as f64;
        let p = src.motion.pose_at(0.0);
        let shift = DVec3::new(7.0 * round * if k % 2 == 0 { 1.0 } else { -1.0 }, 1.2 * (round % 3.0 - 1.0), 0.0);
        let start = Pose { translation: p.translation + shift, rotation: p.rotation };
        let twist: Twist = src.motion.twist_at(0.0);
        let at = Mat4::from_rotation_translation(start.rotation.as_quat(), start.translation.as_vec3());
        let first = out.triangles.len();
        out.triangles.extend(src.local.iter().map(|t| t.map(|v| at.transform_point3(v))));
        out.material.extend_from_slice(&scene.material[src.range.clone()]);
        out.object.extend_from_slice(&scene.object[src.range.clone()]);
        if !out.uv.is_empty() {
            out.uv.extend_from_slice(&scene.uv[src.range.clone()]);
        }
        out.objects.push(SceneObject {
            name: format!("{}_{k}", src.name),
            entry: src.entry,
            range: first..out.triangles.len(),
            local: src.local.clone(),
            motion: Motion::Constant { start, twist },
            driven: false,
        });
        k += 1;
    }
    Ok(out)
}

/// Measures the street (`dir/street.toml`) with [`STREET_INSTANCES`] moving instances and the
/// top-level rebuild of [`TLAS_INSTANCES`].
pub fn run(gpu: &Gpu, dir: &Path, quick: bool) -> Result<MovingFigures> {
    let repeat = if quick { 1 } else { 9 };
    let cfg = config::load(&dir.join("street.toml"))?;
    let period = 1.0 / cfg.rate_hz;
    let mut scene = with_traffic(&crate::render::load_scene(&cfg)?, STREET_INSTANCES)?;
    scene.place_at(AT_S);
    let inst = Instanced::from_scene(&scene)?.ok_or_else(|| Error::Limit("no moving instance".into()))?;
    let accel = Arc::new(Accel::build(&scene)?);
    let rig = cfg.trajectory.pose_at(AT_S);
    let eye = Pose { translation: rig.translation + DVec3::new(0.0, 0.0, 1.6), rotation: rig.rotation };
    let workloads = [
        ("camera 640x480", camera_rays(&eye, 640, 480, 90.0), Layout::image(640)),
        ("hdl64e scan", hdl64_rays(eye.translation + DVec3::new(0.0, 0.0, 0.3)), Layout::Linear),
    ];
    let mut casts = Vec::new();
    for backend in [Backend::Cpu, Backend::Gpu] {
        let flat = Caster::new(Some(gpu), accel.clone(), &scene, backend)?;
        let two = Caster::for_scene(Some(gpu), &scene, AT_S, period, backend)?;
        for (name, rays, layout) in &workloads {
            let mrays = |s: f64| rays.len() as f64 / s / 1e6;
            let (fs, ts, slower) = paired(
                repeat,
                || flat.cast_host(Some(gpu), rays, Query::Closest, *layout),
                || two.cast_host(Some(gpu), rays, Query::Closest, *layout),
            )?;
            casts.push(MovingCast {
                workload: name.to_string(),
                backend: backend.name().into(),
                rays: rays.len(),
                flat_mrays: mrays(fs),
                two_level_mrays: mrays(ts),
                ratio: 1.0 / slower,
            });
        }
    }
    // The top-level rebuild: the street's traffic grown to a thousand instances.
    let mut crowd = with_traffic(&scene, TLAS_INSTANCES)?;
    crowd.place_at(AT_S);
    let big = Instanced::from_scene(&crowd)?.ok_or_else(|| Error::Limit("no moving instance".into()))?;
    let poses = big.poses_at(&crowd, AT_S);
    let end = big.poses_at(&crowd, AT_S + period);
    let (build_s, _) = best_of(repeat, || Ok(Tlas::build(&big, &poses, &end)))?;
    let place = |backend: Backend| -> Result<f64> {
        let mut c = Caster::for_scene(Some(gpu), &crowd, AT_S, period, backend)?;
        let (s, _) = best_of(repeat, || c.place(Some(gpu), &crowd, AT_S, period))?;
        Ok(s)
    };
    let (cpu_s, gpu_s) = (place(Backend::Cpu)?, place(Backend::Gpu)?);
    let t = Instant::now();
    let flat_rebuild = Accel::build(&crowd)?;
    let flat_s = t.elapsed().as_secs_f64();
    drop(flat_rebuild);
    Ok(MovingFigures {
        instances: inst.instances.len(),
        meshes: inst.meshes.len(),
        casts,
        tlas_build_ms: build_s * 1e3,
        tlas_place_cpu_ms: cpu_s * 1e3,
        tlas_place_gpu_ms: gpu_s * 1e3,
        flat_rebuild_ms: flat_s * 1e3,
    })
}

/// The figures as text.
pub fn format(f: &MovingFigures) -> String {
    let mut s = format!(
        "\nmoving objects: street with {} moving instances of {} meshes, at t = {AT_S} s\n",
        f.instances, f.meshes
    );
    s += &format!(
        "  {:<16} {:>7} {:>8} {:>14} {:>14} {:>8}\n",
        "workload", "path", "rays", "flat Mray/s", "2-level Mray/s", "paired"
    );
    for c in &f.casts {
        s += &format!(
            "  {:<16} {:>7} {:>8} {:>14.2} {:>14.2} {:>7.0}%\n",
            c.workload,
            c.backend,
            c.rays,
            c.flat_mrays,
            c.two_level_mrays,
            100.0 * c.ratio
        );
    }
    s += &format!(
        "  top-level tree of {TLAS_INSTANCES} instances: build {:.3} ms, placed on the cpu backend {:.3} ms, \
         on the gpu backend {:.3} ms; rebuilding the flattened tree instead {:.1} ms\n",
        f.tlas_build_ms, f.tlas_place_cpu_ms, f.tlas_place_gpu_ms, f.flat_rebuild_ms
    );
    s
}
