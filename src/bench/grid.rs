//! The occupancy grid's figures of `rangesim bench`: one frame's update of a 24-sonar ring into
//! a 20 m × 20 m grid at 5 cm and of a VLP-16 scan (16 × 1800 beams) into a 40 m × 40 m one, on
//! each engine (the native twins, the WGSL passes), and the true map of the room at 5 cm. The
//! VLP-16 scans: the room's own (`top` in room.toml, 1.5 m up, its first frame) into the grid the
//! room gives; a synthetic one in open space (every beam reading 3 to 18 m) 1.5 m up with the
//! grid's default band (0.05 to 2 m: the beams clear the band where they leave it); and the
//! same with every beam whole (no band), the worst case.

use std::path::Path;
use std::time::Instant;

use glam::{DQuat, DVec3, Vec3};

use crate::accel::Accel;
use crate::bench::workload::{best_of, Still};
use crate::cast::{Backend, Caster};
use crate::config;
use crate::engine::Engine;
use crate::error::Result;
use crate::gpu::Gpu;
use crate::pose::Pose;
use crate::sensor::occupancy_grid::grid::GridSpec;
use crate::sensor::occupancy_grid::{truth, Fuser, Model, OccupancyGridConfig};
use crate::sensor::plugin::{BeamReading, Given, Readings};

/// One update workload on one engine.
#[derive(Debug, Clone, serde::Serialize)]
pub struct GridUpdate {
    /// Workload name.
    pub workload: String,
    /// `cpu` (twins) or `gpu` (WGSL).
    pub engine: String,
    /// Beams a frame.
    pub beams: usize,
    /// Cells of the grid.
    pub cells: usize,
    /// Best time of one frame's update, ms (placing, passes, waiting for the device).
    pub ms: f64,
    /// The budget, ms.
    pub budget_ms: f64,
}

/// The grid figures.
#[derive(Debug, Clone, serde::Serialize)]
pub struct GridFigures {
    /// The updates.
    pub updates: Vec<GridUpdate>,
    /// Cells of the room's true map at 5 cm.
    pub truth_cells: usize,
    /// Its time, ms.
    pub truth_ms: f64,
}

/// A ring of `n` transducers 0.2 m out, each reading `range(i)`.
fn ring(n: usize, half_angle: f64, range: impl Fn(usize) -> f64) -> Readings {
    let beams = (0..n)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            let axis = DVec3::new(a.cos(), a.sin(), 0.0);
            BeamReading { origin: axis * 0.2, axis, range_m: range(i) }
        })
        .collect();
    Readings { half_angle_rad: half_angle, max_range_m: 10.7, resolution_m: 0.02, beams }
}

/// A VLP-16 scan: 16 elevations from −15° to 15°, 1800 azimuths, each beam reading a range
/// from 3 to 18 m (a deterministic spread), max 100 m.
fn vlp16() -> Readings {
    let mut beams = Vec::with_capacity(16 * 1800);
    for a in 0..1800 {
        for l in 0..16 {
            let (az, el) = ((a as f64 * 0.2).to_radians(), (-15.0 + 2.0 * l as f64).to_radians());
            let axis = DVec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
            let range_m = 3.0 + ((a * 7 + l * 13) % 150) as f64 / 10.0;
            beams.push(BeamReading { origin: DVec3::ZERO, axis, range_m });
        }
    }
    Readings { half_angle_rad: 0.0, max_range_m: 100.0, resolution_m: 0.0, beams }
}

/// The room's VLP-16 (`top` in `dir/room.toml`) at the rig's first pose: its readings, its
/// mount, the rig pose and the grid the room's triangles in the default band give.
fn room_scan(dir: &Path) -> Result<(Readings, Pose, Pose, GridSpec)> {
    let cfg = config::load(&dir.join("room.toml"))?;
    let scene = crate::render::load_scene(&cfg)?;
    let spec = cfg.sensors.iter().find(|s| s.name == "top").ok_or_else(|| {
        crate::error::Error::Limit("the room's rig has no lidar \"top\" for the grid benchmark".into())
    })?;
    let rig = cfg.trajectory.pose_at(0.0);
    let still = Still::new(Engine::Host, &scene, rig.compose(&spec.mount));
    let caster = Caster::new(None, std::sync::Arc::new(Accel::build(&scene)?), &scene, Backend::Cpu)?;
    let capture = spec.config.build(Engine::Host)?.capture(&still.giving_ctx(&caster))?;
    let readings = capture.readings.filter(|r| !r.beams.is_empty()).ok_or_else(|| {
        crate::error::Error::Limit("the room's lidar \"top\" gave no readings for the grid benchmark".into())
    })?;
    let band = OccupancyGridConfig::default().band_m;
    let grid = truth::spec_for(&scene.triangles, 0.05, band, None)?;
    Ok((readings, spec.mount, rig, grid))
}

/// Where a workload's readings are placed: the sensor's mount, the rig pose, the band and the
/// grid.
struct Placement {
    mount: Pose,
    rig: Pose,
    band: [f64; 2],
    spec: GridSpec,
}

impl Placement {
    /// A sensor `height` m up on a rig at the origin, cut to `band`, on a `size` m square grid
    /// centred on it at 5 cm.
    fn centred(height: f64, band: [f64; 2], size: f64) -> Result<Placement> {
        let mount = Pose { translation: DVec3::new(0.0, 0.0, height), rotation: DQuat::IDENTITY };
        let spec = GridSpec::covering([-size / 2.0; 2], [size / 2.0; 2], 0.05, band)?;
        Ok(Placement { mount, rig: Pose::IDENTITY, band, spec })
    }
}

/// Times one frame's update of `readings` placed by `at` on `engine`.
fn update(
    engine: Engine,
    name: &str,
    readings: &Readings,
    at: &Placement,
    model: Model,
    repeat: u32,
) -> Result<GridUpdate> {
    let (spec, band, rig) = (at.spec, at.band, at.rig);
    let cfg = OccupancyGridConfig { model: Some(model), band_m: band, ..OccupancyGridConfig::default() };
    let mut fuser = Fuser::new(engine, cfg, spec, &[readings.half_angle_rad > 0.0])?;
    let given = Given { name: name.into(), mount: at.mount, readings: None, estimate: None };
    let (s, _) = best_of(repeat, || {
        fuser.fuse(&rig, &[(&given, readings)])?;
        // Waits for the device: a read of one word.
        fuser.probe()
    })?;
    let budget_ms = if readings.half_angle_rad > 0.0 { 1.0 } else { 5.0 };
    Ok(GridUpdate {
        workload: name.into(),
        engine: engine.name().into(),
        beams: readings.beams.len(),
        cells: spec.cells(),
        ms: s * 1e3,
        budget_ms,
    })
}

/// Measures the updates on both engines and the room's true map (`dir/room.toml`).
pub fn run(gpu: &Gpu, dir: &Path, quick: bool) -> Result<GridFigures> {
    let repeat = if quick { 2 } else { 15 };
    let sonar = ring(24, 15f64.to_radians(), |i| 2.0 + (i % 5) as f64 * 0.8);
    let scan = vlp16();
    let mut updates = Vec::new();
    let band = OccupancyGridConfig::default().band_m;
    let (room, mount, rig, room_grid) = room_scan(dir)?;
    let in_room = Placement { mount, rig, band, spec: room_grid };
    let (ring_at, open, whole) = (
        Placement::centred(0.5, band, 20.0)?,
        Placement::centred(1.5, band, 40.0)?,
        Placement::centred(0.0, [-100.0, 100.0], 40.0)?,
    );
    for engine in [Engine::Host, Engine::Gpu(gpu)] {
        let ring = "sonar ring 24 at 0.5 m, Murphy";
        updates.push(update(engine, ring, &sonar, &ring_at, Model::Murphy, repeat)?);
        updates.push(update(engine, "VLP-16 scan of the room", &room, &in_room, Model::LogOdds, repeat)?);
        updates.push(update(engine, "VLP-16, open 3-18 m, 1.5 m up", &scan, &open, Model::LogOdds, repeat)?);
        updates.push(update(engine, "VLP-16, open, whole beams", &scan, &whole, Model::LogOdds, repeat)?);
    }
    let cfg = config::load(&dir.join("room.toml"))?;
    let scene = crate::render::load_scene(&cfg)?;
    let triangles: Vec<[Vec3; 3]> = scene.triangles.clone();
    let spec = truth::spec_for(&triangles, 0.05, [0.05, 2.0], None)?;
    let t = Instant::now();
    let map = truth::true_grid(&triangles, &spec);
    let truth_ms = t.elapsed().as_secs_f64() * 1e3;
    Ok(GridFigures { updates, truth_cells: map.len(), truth_ms })
}

/// The figures as text.
pub fn format(f: &GridFigures) -> String {
    let mut s = String::from("\noccupancy grids: one frame's update (best of the runs; 5 cm cells)\n");
    s += &format!("  {:<36} {:>6} {:>7} {:>9} {:>9} {:>8}\n", "workload", "path", "beams", "cells", "ms", "budget");
    for u in &f.updates {
        s += &format!(
            "  {:<36} {:>6} {:>7} {:>9} {:>9.3} {:>6.0} ms\n",
            u.workload, u.engine, u.beams, u.cells, u.ms, u.budget_ms
        );
    }
    s += &format!("  the room's true map at 5 cm: {} cells in {:.1} ms (budget 500 ms)\n", f.truth_cells, f.truth_ms);
    s
}
