//! Command-line interface: `render`, `serve`, `merge`, `info`, `adapters`, `cast`, `bench`, `map`, `match`, `schema`, `keys`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Instant;

use anyhow::{bail, Context};
use clap::{Parser, Subcommand};
use rangesim::accel::Accel;
use rangesim::cast::{Backend, Caster, Layout, Query};
use rangesim::gpu::context;
use rangesim::layout::GpuRay;
use rangesim::render::{self, RenderOptions};
use rangesim::sensor::occupancy_grid::truth;
use rangesim::shard::Shard;
use rangesim::{bench, config, scene};

/// GPU-accelerated range-sensor simulator.
#[derive(Parser)]
#[command(name = "rangesim", version, about)]
struct Cli {
    /// Print only warnings and errors.
    #[arg(short, long, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render every sensor of a scene for every frame into OUT/<scene>/.
    Render {
        /// Scene file (.toml).
        scene: PathBuf,
        /// Output root folder.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Number of frames (overrides [run] frames).
        #[arg(long)]
        frames: Option<u32>,
        /// Seed (overrides [run] seed).
        #[arg(long)]
        seed: Option<u64>,
        /// Where the frame runs: cpu = every pass native on host memory (no GPU driver needed),
        /// gpu = every pass and the cast in WGSL on the device, auto = gpu on a real GPU, else cpu.
        #[arg(long, value_enum, default_value = "auto")]
        backend: Backend,
        /// Also write the run as a ROS 2 bag (rosbag2, MCAP storage, CDR) in OUT/<scene>/bag/.
        #[arg(long)]
        bag: bool,
        /// Render shard K (0-based) of N contiguous blocks of frames, `K/N`; `auto` takes them
        /// from a Slurm job array (SLURM_ARRAY_TASK_ID…) or a Kubernetes Indexed Job
        /// (JOB_COMPLETION_INDEX, with --shards). Then `rangesim merge OUT/<scene>`.
        #[arg(long, value_name = "K/N|auto")]
        shard: Option<String>,
        /// The number of shards, for `--shard auto` under Kubernetes (the Job's completions).
        #[arg(long, value_name = "N")]
        shards: Option<u32>,
    },
    /// Stream the rig live over the Foxglove WebSocket protocol: every frame's bag topics, as
    /// it renders along the trajectory, in a loop. Open ws://HOST:PORT in Foxglove.
    Serve {
        /// Scene file (.toml).
        scene: PathBuf,
        /// The address to listen on (only this machine by default).
        #[arg(long, default_value = "127.0.0.1")]
        host: String,
        /// The port (0: a free one).
        #[arg(long, default_value_t = rangesim::serve::DEFAULT_PORT)]
        port: u16,
        /// Frames per second of wall time (default: the scene's [trajectory] rate_hz).
        #[arg(long, value_name = "HZ")]
        rate: Option<f64>,
        /// Stop after this many passes over the trajectory (default: run until interrupted).
        #[arg(long, value_name = "N")]
        loops: Option<u32>,
        /// Seed (overrides [run] seed).
        #[arg(long)]
        seed: Option<u64>,
        /// Where the frame runs (as for render).
        #[arg(long, value_enum, default_value = "auto")]
        backend: Backend,
    },
    /// Join the shards of a run rendered with --shard: writes manifest.json, poses.txt and the
    /// bag, or lists the frames still missing.
    Merge {
        /// The run's folder, OUT/<scene>.
        dir: PathBuf,
    },
    /// Describe a mesh or scene file: triangles, materials, bounds, BVH build.
    Info {
        /// A .gltf, .glb, .obj or scene .toml file.
        file: PathBuf,
    },
    /// List the GPU adapters wgpu sees and which one would be chosen.
    Adapters,
    /// Cast raw rays (f32 records ox oy oz dx dy dz) against a mesh; write one f32 distance per ray.
    Cast {
        /// Mesh file, in its own coordinates (no up-axis rotation).
        mesh: PathBuf,
        /// Rays file: little-endian f32 records ox oy oz dx dy dz, unit directions.
        #[arg(long)]
        rays: PathBuf,
        /// Output file: one little-endian f32 distance per ray, +inf for a miss.
        #[arg(long)]
        out: PathBuf,
        /// Cast this many times (each timed).
        #[arg(long, default_value_t = 1)]
        repeat: u32,
        /// Cast backend.
        #[arg(long, value_enum, default_value = "auto")]
        backend: Backend,
        /// closest or any.
        #[arg(long, default_value = "closest")]
        query: Query,
        /// The rays are a row-major image this many rays wide: the CPU backend then traces
        /// tiles of 64 rays together.
        #[arg(long)]
        image_width: Option<u32>,
        /// Width of those tiles, 1 to 64 (their height is 64 / width): 8 for a camera, and for
        /// a multi-beam scan given one firing column per row (as the lidar sensors cast theirs).
        #[arg(long, default_value_t = 8)]
        tile_width: u32,
    },
    /// Measure the ray-cast core and the sensor pipelines on the shipped scenes.
    Bench {
        /// Folder with the shipped scenes.
        #[arg(long, default_value = "scenes")]
        scenes: PathBuf,
        /// Fewer repeats (a quick look, not a measurement).
        #[arg(long)]
        quick: bool,
        /// Also profile a cast and a `render` frame stage by stage.
        #[arg(long)]
        verbose: bool,
        /// Measure the growth with the triangle count instead (synthetic scenes of 100k, 1M
        /// and 5M triangles: load, build, casts, a `render` frame, peak memory).
        #[arg(long)]
        scaling: bool,
        /// Measure the moving world only: the street with 50 moving instances cast as two
        /// levels against one flattened tree, and the top-level rebuild of 1000 instances.
        #[arg(long, conflicts_with = "scaling")]
        moving: bool,
        /// Measure the occupancy grids only: a 24-sonar ring's and a VLP-16 scan's update of a
        /// frame on each path, and the room's true map.
        #[arg(long, conflicts_with_all = ["scaling", "moving"])]
        grids: bool,
        /// Measure scan matching only: one planar and one VLP-16 ICP match of the room's scans,
        /// beside Open3D's on the same clouds when its Python imports it.
        #[arg(long, conflicts_with_all = ["scaling", "moving", "grids"])]
        matching: bool,
        /// Profile only the `render` frames of this scene, stage by stage, on both paths (8
        /// frames; 2 with --quick).
        #[arg(long, value_name = "SCENE", conflicts_with_all = ["scaling", "moving", "grids", "matching"])]
        profile: Option<PathBuf>,
    },
    /// Write a scene's true occupancy map over a height band as ROS `map_server` files:
    /// OUT/map.pgm (occupied 0, free 254) and OUT/map.yaml.
    Map {
        /// Scene file (.toml).
        scene: PathBuf,
        /// The height band, world z from Z0 to Z1 (m, Z1 above Z0): a cell is occupied where a
        /// surface of the scene crosses it within the band.
        #[arg(long, required = true, num_args = 2, value_names = ["Z0", "Z1"], allow_negative_numbers = true)]
        band: Vec<f64>,
        /// Cell side (m).
        #[arg(long, default_value_t = 0.05)]
        resolution: f64,
        /// Grid size W H (m) from --origin; without them the grid covers the surfaces in the
        /// band, one cell more each side.
        #[arg(long, num_args = 2, value_names = ["W", "H"], requires = "origin")]
        size: Option<Vec<f64>>,
        /// World x, y (m) of the grid's lower-left corner, with --size.
        #[arg(long, num_args = 2, value_names = ["X", "Y"], allow_negative_numbers = true, requires = "size")]
        origin: Option<Vec<f64>>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
    },
    /// Match a finished run's lidar scans by ICP (seeded by an odometry), against the
    /// encoders-only estimate and the truth: trajectories, ATE/RPE, lines and maps in
    /// OUT/<scene>/match/.
    Match {
        /// The run's folder (OUT/<scene>, with its manifest.json).
        dir: PathBuf,
        /// The lidar whose scans are matched.
        #[arg(long)]
        lidar: String,
        /// The odometry that seeds the matches and is the encoders-only estimate.
        #[arg(long)]
        odometry: Option<String>,
        /// scan-to-scan, or scan-to-map after it.
        #[arg(long, value_enum, default_value = "scan-to-map")]
        mode: rangesim::matching::track::Mode,
        /// ICP's error metric: point-to-plane (point to line for a planar scanner) or
        /// point-to-point.
        #[arg(long, value_enum, default_value = "point-to-plane")]
        metric: rangesim::matching::icp::Metric,
        /// Voxel side of the scans' sub-sampling, m (default: none for a planar scanner, 0.3
        /// for a multi-beam one).
        #[arg(long)]
        voxel: Option<f64>,
        /// Where the maps are fused: cpu, gpu or auto (as for render).
        #[arg(long, value_enum, default_value = "auto")]
        backend: Backend,
        /// The run's scene file (default: as its manifest.json names it, from this folder).
        #[arg(long)]
        scene: Option<PathBuf>,
    },
    /// Print the JSON Schema of the scene file (for editors: `rangesim schema > scene.schema.json`).
    Schema,
    /// Print the keys of a sensor kind (or of every kind and the scene file's own tables) as
    /// Markdown tables.
    Keys {
        /// A sensor kind (`camera`, `lidar`, …) or a table of the scene file (`scene`, `mesh`,
        /// `material`, `trajectory`, `run`).
        kind: Option<String>,
    },
}

/// Runs the CLI; errors are printed with their context chain, exit code 1.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let level = if cli.quiet { "warn" } else { "info" };
    env_logger::Builder::from_env(
        env_logger::Env::default().default_filter_or(format!("warn,rangesim={level},foxglove={level}")),
    )
    .format_timestamp(None)
    .init();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Render { scene, out, frames, seed, backend, bag, shard, shards } => {
            if shards.is_some() && shard.is_none() {
                bail!("--shards goes with --shard auto");
            }
            let shard = shard.map(|s| Shard::parse(&s, shards, |k| std::env::var(k).ok())).transpose()?;
            let cfg = config::load(&scene)?;
            let opts = RenderOptions { out, frames, seed, quiet: cli.quiet, backend, bag, shard };
            let s = render::render(&cfg, &opts)?;
            if !cli.quiet {
                println!(
                    "rendered {} frame(s), skipped {} complete, in {:.2} s ({} passes, {} cast, on {}): {}",
                    s.rendered,
                    s.skipped,
                    s.frames_s,
                    s.passes,
                    s.backend,
                    s.adapter,
                    s.dir.display()
                );
                if let Some(b) = &s.bag {
                    println!("bag: {} messages on {} topics: {}", b.messages, b.topics.len(), b.dir.display());
                    for t in &b.topics {
                        println!("  {:<32} {:<34} {:>6}", t.topic, t.kind, t.count);
                    }
                }
            }
            Ok(())
        }
        Command::Serve { scene, host, port, rate, loops, seed, backend } => {
            let cfg = config::load(&scene)?;
            let opts = rangesim::serve::ServeOptions { host: host.clone(), port, rate_hz: rate, loops, seed, backend };
            let quiet = cli.quiet;
            rangesim::serve::serve(&cfg, &opts, |port| {
                if !quiet {
                    println!("serving {} on ws://{host}:{port} (open it in Foxglove; Ctrl-C stops)", cfg.name);
                }
            })?;
            Ok(())
        }
        Command::Merge { dir } => {
            let s = rangesim::merge::merge(&dir)?;
            if !cli.quiet {
                println!("merged {} shard(s), {} frames: {}", s.parts, s.frames, s.dir.display());
                if let Some(b) = &s.bag {
                    println!("bag: {} messages on {} topics: {}", b.messages, b.topics.len(), b.dir.display());
                }
            }
            Ok(())
        }
        Command::Info { file } => info(&file),
        Command::Adapters => {
            let list = context::list_adapters();
            let chosen = context::choose(&list);
            if list.is_empty() {
                println!("no adapters. {}", context::NO_ADAPTER_HINT);
            }
            for (i, (info, compute)) in list.iter().enumerate() {
                let mark = if Some(i) == chosen { "*" } else { " " };
                let note = if *compute { "" } else { "  (no compute shaders)" };
                println!("{mark} {}{note}", context::describe(info));
            }
            Ok(())
        }
        Command::Cast { mesh, rays, out, repeat, backend, query, image_width, tile_width } => {
            if !(1..=64).contains(&tile_width) {
                bail!("--tile-width {tile_width}: must be 1 to 64");
            }
            let layout = match image_width {
                Some(0) => bail!("--image-width: must be at least 1"),
                Some(width) => Layout::Image { width, tile_width },
                None => Layout::Linear,
            };
            cast(&mesh, &rays, &out, repeat, backend, query, layout)
        }
        Command::Bench { scenes, quick, verbose, scaling, moving, grids, matching, profile } => {
            let report =
                bench::run(&scenes, bench::BenchOptions { quick, verbose, scaling, moving, grids, matching, profile })?;
            println!("{}", report);
            Ok(())
        }
        Command::Map { scene, band, resolution, size, origin, out } => {
            let band = pair("--band", &band)?;
            let size_origin = match (size, origin) {
                (Some(size), Some(origin)) => Some((pair("--size", &size)?, pair("--origin", &origin)?)),
                _ => None,
            };
            map(&scene, band, resolution, size_origin, &out, cli.quiet)
        }
        Command::Match { dir, lidar, odometry, mode, metric, voxel, backend, scene } => {
            let opts = rangesim::matching::MatchOptions {
                lidar,
                odometry,
                mode,
                metric,
                voxel_m: voxel,
                scene,
                ..Default::default()
            };
            let gpu = render::open_device(backend)?;
            let r = rangesim::matching::match_run(rangesim::engine::Engine::new(gpu.as_ref()), &dir, &opts)?;
            if !cli.quiet {
                print!("{}", rangesim::matching::summary(&r));
            }
            Ok(())
        }
        Command::Schema => {
            println!("{}", serde_json::to_string_pretty(&rangesim::schema::scene_schema())?);
            Ok(())
        }
        Command::Keys { kind } => keys(kind.as_deref()),
    }
}

/// Prints the key tables: `kind`'s, or every one.
fn keys(kind: Option<&str>) -> anyhow::Result<()> {
    let tables = rangesim::schema::tables();
    let chosen: Vec<_> = tables.iter().filter(|(name, _)| kind.is_none_or(|k| k == *name)).collect();
    if chosen.is_empty() {
        let names: Vec<&str> = tables.iter().map(|(n, _)| *n).collect();
        bail!("unknown kind or table {:?}; expected one of {}", kind.unwrap_or_default(), names.join(", "));
    }
    for (i, (name, table)) in chosen.iter().enumerate() {
        if chosen.len() > 1 {
            println!("{}## `{name}`\n", if i > 0 { "\n" } else { "" });
        }
        print!("{}", table.markdown());
    }
    Ok(())
}

/// The two values of a two-valued option.
fn pair(flag: &str, values: &[f64]) -> anyhow::Result<[f64; 2]> {
    match values {
        [a, b] => Ok([*a, *b]),
        _ => bail!("{flag}: expected two numbers, got {}", values.len()),
    }
}

/// Writes the true map of `scene` over `band` into `out`/map.pgm and map.yaml; nothing is
/// written unless the grid is valid and computed.
fn map(
    scene: &Path,
    band: [f64; 2],
    resolution: f64,
    size_origin: Option<([f64; 2], [f64; 2])>,
    out: &Path,
    quiet: bool,
) -> anyhow::Result<()> {
    let cfg = config::load(scene)?;
    let s = render::load_scene(&cfg)?;
    let t = Instant::now();
    let spec = truth::spec_for(&s.triangles, resolution, band, size_origin).with_context(|| {
        format!(
            "the grid of --band {} {} at --resolution {resolution} (z_min_m z_max_m, resolution_m)",
            band[0], band[1]
        )
    })?;
    let grid = truth::true_grid(&s.triangles, &spec);
    let secs = t.elapsed().as_secs_f64();
    let image = spec.pgm(|k| Some(if grid[k] { 1.0 } else { 0.0 }));
    let pgm = out.join("map.pgm");
    rangesim::output::atomic::write(&pgm, &rangesim::output::pgm(&image))?;
    rangesim::output::atomic::write(&out.join("map.yaml"), spec.yaml("map.pgm").as_bytes())?;
    if !quiet {
        println!(
            "map: {} x {} cells ({}), {} occupied, in {secs:.3} s: {}",
            spec.width,
            spec.height,
            spec.cells(),
            grid.iter().filter(|&&o| o).count(),
            pgm.display()
        );
    }
    Ok(())
}

fn info(file: &Path) -> anyhow::Result<()> {
    let is_toml = file.extension().is_some_and(|e| e.eq_ignore_ascii_case("toml"));
    let (scene, sensors) = if is_toml {
        let cfg = config::load(file)?;
        let names: Vec<String> = cfg.sensors.iter().map(|s| format!("{} ({})", s.name, s.config.kind())).collect();
        (render::load_scene(&cfg)?, names)
    } else {
        let m = scene::load_mesh_file(file)?;
        for w in &m.warnings {
            log::warn!("{}: {w}", file.display());
        }
        let n = m.triangles.len();
        let s = scene::Scene {
            triangles: m.triangles,
            material: m.material,
            object: vec![0; n],
            materials: m.materials,
            uv: m.uv,
            ..Default::default()
        };
        (s, Vec::new())
    };
    if scene.triangles.is_empty() {
        bail!("{}: no triangles", file.display());
    }
    let accel = Accel::build(&scene)?;
    let (lo, hi) = scene.bounds().unwrap_or_default();
    let mats: Vec<_> = scene
        .materials
        .iter()
        .map(|m| serde_json::json!({"name": m.name, "reflectivity": m.reflectivity, "specularity": m.specularity, "transmission": m.transmission}))
        .collect();
    let v = serde_json::json!({
        "file": file, "triangles": scene.triangles.len(), "materials": mats,
        "bounds_min": lo.to_array(), "bounds_max": hi.to_array(),
        "bvh": accel.stats, "sensors": sensors,
    });
    println!("{}", serde_json::to_string_pretty(&v)?);
    Ok(())
}

fn read_rays(path: &Path) -> anyhow::Result<Vec<GpuRay>> {
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read the rays file", path.display()))?;
    if bytes.len() % 24 != 0 {
        bail!(
            "{}: size {} bytes is not a multiple of 24 (records of 6 little-endian f32: ox oy oz dx dy dz)",
            path.display(),
            bytes.len()
        );
    }
    let vals: Vec<f32> = bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    vals.chunks_exact(6)
        .enumerate()
        .map(|(i, r)| {
            let len = (r[3] * r[3] + r[4] * r[4] + r[5] * r[5]).sqrt();
            if !r.iter().all(|v| v.is_finite()) || (len - 1.0).abs() > 1e-3 {
                bail!(
                    "{}: ray {i}: origin and direction must be finite and the direction of unit length (|d| = {len})",
                    path.display()
                );
            }
            Ok(GpuRay::new([r[0], r[1], r[2]], [r[3], r[4], r[5]], 0.0, f32::INFINITY))
        })
        .collect()
}

fn cast(
    mesh: &Path,
    rays: &Path,
    out: &Path,
    repeat: u32,
    backend: Backend,
    query: Query,
    layout: Layout,
) -> anyhow::Result<()> {
    let m = scene::load_mesh_file(mesh)?;
    if m.triangles.is_empty() {
        bail!("{}: the mesh has no triangles", mesh.display());
    }
    let rays = read_rays(rays)?;
    let object = vec![0u32; m.triangles.len()];
    let t = Instant::now();
    let accel = Arc::new(Accel::build_triangles(&m.triangles)?);
    let gpu = render::open_device(backend)?;
    let caster = Caster::with_materials(gpu.as_ref(), accel.clone(), &m.material, &object, backend)?;
    let build_s = t.elapsed().as_secs_f64();
    let mut cast_s = Vec::new();
    let mut hits = Vec::new();
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        caster.cast_host_into(gpu.as_ref(), &rays, query, layout, &mut hits)?;
        cast_s.push(t.elapsed().as_secs_f64());
    }
    let bytes: Vec<u8> = hits.iter().flat_map(|h| h.t.to_le_bytes()).collect();
    rangesim::output::atomic::write(out, &bytes)?;
    let line = serde_json::json!({
        "adapter": gpu.as_ref().map_or("none", |g| g.info.name.as_str()), "backend": caster.backend_name(), "triangles": m.triangles.len(),
        "rays": rays.len(), "build_s": build_s, "cast_s": cast_s,
    });
    println!("{line}");
    Ok(())
}
