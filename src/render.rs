//! A dataset run: load the scene once, build the BVH and the sensors once, then capture every
//! frame and write `OUT/<scene>/`: `manifest.json`, `poses.txt` and `<sensor>/<frame:06>_*`.
//! Frames whose files all exist (from a run of the same scene and seed) are skipped. With
//! `bag`, each frame's messages go to its part of the bag and the parts are joined into
//! `OUT/<scene>/bag/` at the end ([`crate::bag::write`]).

use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;
use serde_json::json;

use crate::bag::{self, write::BagSummary, Message};
use crate::cast::{Backend, Caster};
use crate::config::{RunConfig, SensorSpec};
use crate::engine::Engine;
use crate::error::{Error, Result};
use crate::gpu::Gpu;
use crate::output::{self, manifest};
use crate::pose::Pose;
use crate::rig::Rig;
use crate::scene::{self, Scene};
use crate::shard::Shard;

/// Frames whose files may wait for the writer thread.
const WRITE_QUEUE: usize = 2;

/// Command-line choices for a run.
#[derive(Debug, Clone)]
pub struct RenderOptions {
    /// Output root; the run writes `out/<scene name>/`.
    pub out: PathBuf,
    /// Overrides `[run] frames`.
    pub frames: Option<u32>,
    /// Overrides `[run] seed`.
    pub seed: Option<u64>,
    /// No progress bar.
    pub quiet: bool,
    /// Where the frame runs: `cpu` runs every pass natively on host memory (no device needed),
    /// `gpu` runs every pass and the cast on the device, `auto` picks the device when it is a
    /// real GPU.
    pub backend: Backend,
    /// Also write the run as a ROS 2 bag, `out/<scene>/bag/`.
    pub bag: bool,
    /// Render only this block of frames, beside the other shards in the same folder; its part
    /// of the manifest goes to `manifest.d/` and `rangesim merge` writes the run's files.
    pub shard: Option<Shard>,
}

impl RenderOptions {
    /// A quiet render of the whole run into `out` on `backend`: the scene's frames and seed, no
    /// bag, no shard.
    pub fn new(out: impl Into<PathBuf>, backend: Backend) -> RenderOptions {
        RenderOptions { out: out.into(), frames: None, seed: None, quiet: true, backend, bag: false, shard: None }
    }
}

/// What a run did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RenderSummary {
    /// The run's folder.
    pub dir: PathBuf,
    /// Frames rendered now.
    pub rendered: u32,
    /// Frames skipped as already complete.
    pub skipped: u32,
    /// Seconds spent loading the scene.
    pub load_s: f64,
    /// Seconds spent building the BVH.
    pub build_s: f64,
    /// Seconds spent rendering and writing frames.
    pub frames_s: f64,
    /// The cast backend used.
    pub backend: &'static str,
    /// Where the passes ran: `gpu` (WGSL) or `cpu` (native twins).
    pub passes: &'static str,
    /// The adapter used.
    pub adapter: String,
    /// The bag written, with `bag`.
    pub bag: Option<BagSummary>,
}

/// Loads and merges the meshes of `cfg`, logging each skipped-content warning once.
pub fn load_scene(cfg: &RunConfig) -> Result<Scene> {
    let _span = crate::profile::span("scene load");
    let animation = cfg.animation.as_deref().map(|a| (cfg.path.as_path(), a));
    let (scene, warnings) = scene::assemble(&cfg.meshes, &cfg.materials, &cfg.classes, animation)?;
    for w in warnings {
        log::warn!("{w}");
    }
    if scene.triangles.is_empty() {
        return Err(Error::EmptyScene(cfg.path.clone()));
    }
    // The files' buffers, decoded and freed, go back before the BVH build needs the room.
    crate::heap::trim();
    Ok(scene)
}

fn pose_json(p: &Pose) -> serde_json::Value {
    let t = p.translation;
    let rpy = p.rpy().map(f64::to_degrees);
    json!({ "translation": [t.x, t.y, t.z], "rotation_deg": rpy, "quaternion_xyzw": p.quat_xyzw() })
}

/// Renders every frame of `cfg`: natively with `--backend cpu` (no device is opened), on the
/// adapter chosen from the environment with `gpu`; `auto` takes the adapter when it is a real
/// GPU and renders natively on a software one (or with no adapter at all).
pub fn render(cfg: &RunConfig, opts: &RenderOptions) -> Result<RenderSummary> {
    check_options(cfg, opts)?;
    let gpu = open_device(opts.backend)?;
    render_on(Engine::new(gpu.as_ref()), cfg, opts)
}

/// The device `backend` runs on: none for `cpu`; for `auto`, the chosen adapter when it is a
/// real GPU, none when it is a software rasteriser or when there is no adapter at all.
pub fn open_device(backend: Backend) -> Result<Option<Gpu>> {
    Ok(match backend {
        Backend::Cpu => None,
        Backend::Gpu => Some(Gpu::new()?),
        Backend::Auto => match Gpu::new() {
            Ok(g) if !g.is_software() => Some(g),
            Ok(g) => {
                log::info!("{} is a software rasteriser: every pass runs natively", g.info.name);
                None
            }
            Err(Error::NoAdapter(_)) => {
                log::info!("no GPU adapter: every pass runs natively");
                None
            }
            Err(e) => return Err(e),
        },
    })
}

fn check_options(cfg: &RunConfig, opts: &RenderOptions) -> Result<()> {
    cfg.check_sensors(opts.bag)?;
    if let Some(f) = opts.frames {
        crate::config::check_frames(Path::new("<command line>"), "--frames", f as u64)?;
    }
    Ok(())
}

/// Renders every frame of `cfg` on `engine` (its cast backend from `opts.backend`).
pub fn render_on(engine: Engine, cfg: &RunConfig, opts: &RenderOptions) -> Result<RenderSummary> {
    check_options(cfg, opts)?;
    for w in cfg.warnings() {
        log::warn!("{}: {w}", cfg.path.display());
    }
    let frames = opts.frames.unwrap_or(cfg.frames);
    let seed = opts.seed.unwrap_or(cfg.seed);
    let t0 = Instant::now();
    let scene = load_scene(cfg)?;
    let load_s = t0.elapsed().as_secs_f64();
    let mut rig = {
        let _span = crate::profile::span("render: rig set-up");
        Rig::new(engine, cfg, scene, opts.backend)?
    };
    let dir = opts.out.join(&cfg.name);
    let block = opts.shard.map_or(0..frames, |s| s.frames(frames));
    let part = opts.shard.map(|s| crate::shard::part_path(&dir, s));
    let resumable = same_run(&dir.join("manifest.json"), &cfg.scene_hash, seed)
        || part.as_ref().is_some_and(|p| same_run(p, &cfg.scene_hash, seed));
    let mut doc = manifest_json(cfg, rig.entries(), frames, seed, opts.bag, &rig.caster, &engine);
    {
        let _span = crate::profile::span("render: run files");
        match (&part, opts.shard) {
            (Some(path), Some(shard)) => crate::shard::write_part(path, doc, shard, block.clone())?,
            _ => write_run_files(&dir, &mut doc, cfg, frames)?,
        }
    }

    let mut files: SensorFiles = cfg.sensors.iter().map(|s| (s.name.clone(), s.outputs())).collect();
    if cfg.meshes.iter().any(|m| m.object.is_some()) {
        files.push((crate::objects::FOLDER.to_string(), vec![".json".to_string()]));
    }
    let bar = progress(block.len() as u32, opts.quiet);
    let (mut rendered, mut skipped) = (0, 0);
    let tf = Instant::now();
    // Frame N's files are encoded and written on a writer thread while frame N+1 renders; at
    // most WRITE_QUEUE frames wait, which bounds the memory they hold.
    std::thread::scope(|scope| -> Result<()> {
        let (tx, rx) = std::sync::mpsc::sync_channel::<Batch>(WRITE_QUEUE);
        let writer = scope.spawn(move || -> Result<()> {
            for batch in rx {
                // Encoded on the worker threads; written and synced here, where waiting on the
                // disk holds up no frame.
                let encoded: Vec<(PathBuf, Vec<u8>)> = batch
                    .files
                    .into_par_iter()
                    .map(|(path, p)| output::encode_product(&path, &p).map(|bytes| (path, bytes)))
                    .collect::<Result<_>>()?;
                {
                    let _span = crate::profile::span("write + sync");
                    output::atomic::write_all(&encoded)?;
                }
                // The part last: a frame with its part has all its files.
                if let Some((path, frame, messages)) = batch.part {
                    output::atomic::write(&path, &bag::write::encode_part(&path, frame, &messages)?)?;
                }
            }
            Ok(())
        });
        let captured = (|| -> Result<()> {
            for i in block {
                if resumable && frame_complete(&dir, &files, i, opts.bag) {
                    skipped += 1;
                    bar.inc(1);
                    continue;
                }
                rig.warm_up(cfg, i, seed)?;
                let frame = rig.capture(cfg, i, seed, opts.bag)?;
                let naming = crate::profile::span("render: the frame's file names");
                let mut files: Vec<_> = frame
                    .products
                    .into_iter()
                    .map(|(k, p)| (output::product_path(&dir, &cfg.sensors[k].name, i, &p.file_suffix()), p))
                    .collect();
                if let Some(value) = frame.objects {
                    let path = output::product_path(&dir, crate::objects::FOLDER, i, ".json");
                    files.push((path, crate::product::Product::Json { kind: String::new(), value }));
                }
                let part = opts.bag.then(|| (bag::write::part_path(&dir, i), i, frame.messages));
                drop(naming);
                let _span = crate::profile::span("render: waiting for the writer");
                if tx.send(Batch { files, part }).is_err() {
                    // The writer stopped on an error, which its join reports.
                    break;
                }
                rendered += 1;
                bar.inc(1);
            }
            Ok(())
        })();
        drop(tx);
        let _span = crate::profile::span("render: waiting for the writer");
        let written = writer.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        captured.and(written)
    })?;
    bar.finish_and_clear();
    let _span = crate::profile::span("render: run files");
    if opts.shard.is_none() {
        write_series(&dir, cfg.sensors.iter().map(|s| (s.name.as_str(), s.config.series())), frames)?;
    }
    // A shard's frames are one block of the bag: `merge` joins them.
    let bag = if opts.bag && opts.shard.is_none() { Some(bag::write::assemble(&dir, frames)?) } else { None };
    Ok(RenderSummary {
        dir,
        rendered,
        skipped,
        load_s,
        build_s: rig.caster.build_stats().build_s,
        frames_s: tf.elapsed().as_secs_f64(),
        backend: rig.caster.backend_name(),
        passes: engine.name(),
        adapter: engine.adapter(),
        bag,
    })
}

/// Writes each sensor's run files ([`crate::output::Series`]) from its frames `0..frames`.
pub fn write_series<'a>(
    dir: &Path,
    sensors: impl Iterator<Item = (&'a str, Vec<crate::output::Series>)>,
    frames: u32,
) -> Result<()> {
    for (name, series) in sensors {
        for s in &series {
            output::assemble_series(dir, name, s, frames)?;
        }
    }
    Ok(())
}

/// One frame for the writer thread: its files, and its part of the bag.
struct Batch {
    files: Vec<(PathBuf, crate::product::Product)>,
    part: Option<(PathBuf, u32, Vec<Message>)>,
}

fn progress(frames: u32, quiet: bool) -> indicatif::ProgressBar {
    if quiet {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(frames as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames  {per_sec}  eta {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
}

/// True when `manifest` exists and records the same scene hash and seed.
fn same_run(manifest: &Path, hash: &str, seed: u64) -> bool {
    let Ok(text) = std::fs::read_to_string(manifest) else { return false };
    let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else { return false };
    v["scene_hash"] == hash && v["seed"] == seed
}

/// Each sensor's name and the file suffixes it writes per frame.
pub type SensorFiles = Vec<(String, Vec<String>)>;

/// True when frame `frame` of the run in `dir` is complete: every file of every sensor and,
/// when the run writes a bag, the frame's part of it.
pub fn frame_complete(dir: &Path, sensors: &SensorFiles, frame: u32, bag: bool) -> bool {
    (!bag || bag::write::part_path(dir, frame).is_file())
        && sensors.iter().all(|(name, suffixes)| {
            suffixes.iter().all(|suffix| output::product_path(dir, name, frame, suffix).is_file())
        })
}

/// A sensor as the manifest lists it: name, kind, mount, parameters (its keys), what they imply
/// and the files it writes.
pub fn sensor_json(s: &SensorSpec) -> serde_json::Value {
    let mut v = json!({
        "name": s.name, "kind": s.config.kind(), "mount": pose_json(&s.mount),
        "parameters": s.config.keys(), "derived": s.config.derived(), "files": s.outputs(),
        "ground_truth": s.ground_truth,
    });
    let series = s.config.series();
    if !series.is_empty() {
        v["series"] = json!(series);
    }
    v
}

fn manifest_json(
    cfg: &RunConfig,
    entries: &[crate::scene::Entry],
    frames: u32,
    seed: u64,
    bag: bool,
    caster: &Caster,
    engine: &Engine,
) -> serde_json::Value {
    let sensors: Vec<_> = cfg.sensors.iter().map(sensor_json).collect();
    let frame_list: Vec<_> = (0..frames)
        .map(|i| {
            let rig = cfg.trajectory.pose_at(cfg.frame_time(i));
            let poses: serde_json::Map<_, _> =
                cfg.sensors.iter().map(|s| (s.name.clone(), pose_json(&rig.compose(&s.mount)))).collect();
            json!({ "index": i, "time_s": cfg.frame_time(i), "rig_pose": pose_json(&rig), "sensor_poses": poses })
        })
        .collect();
    // Every scene entry is an instance: the meshes' and objects' in file order, then the
    // nodes an animation moves.
    let instances: Vec<_> = entries
        .iter()
        .enumerate()
        .map(|(i, e)| json!({ "id": crate::scene::instance_id(i as u32), "name": e.name, "class": e.class, "motion": e.motion }))
        .collect();
    json!({
        "tool": "rangesim", "version": env!("CARGO_PKG_VERSION"),
        "scene": cfg.name, "scene_file": cfg.path, "scene_hash": cfg.scene_hash,
        "seed": seed, "frame_count": frames, "rate_hz": cfg.rate_hz, "bag": bag,
        "classes": cfg.classes.list(), "instances": instances,
        "backend": caster.backend_name(), "passes": engine.name(), "adapter": engine.adapter(),
        "conventions": {
            "world": "right-handed, z up (REP 103)",
            "sensor_body": "x forward, y left, z up",
            "camera_images": "optical frame: z forward, x right, y down; pixel centres at +0.5",
            "invalid_values": "REP 118: NaN no return, +inf beyond max range, -inf nearer than min range; 16-bit PNGs use 0"
        },
        "sensors": sensors, "frames": frame_list,
    })
}

/// How an instance moves, in the manifest's words.
fn write_run_files(dir: &Path, doc: &mut serde_json::Value, cfg: &RunConfig, frames: u32) -> Result<()> {
    manifest::write_json(&dir.join("manifest.json"), doc)?;
    let poses: Vec<_> = (0..frames)
        .map(|i| {
            let p = cfg.trajectory.pose_at(cfg.frame_time(i));
            let t = p.translation;
            (cfg.frame_time(i), [t.x, t.y, t.z], p.quat_xyzw())
        })
        .collect();
    manifest::write_tum_poses(&dir.join("poses.txt"), &poses)
}
