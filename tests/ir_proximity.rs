//! IR proximity physics against numbers worked out by hand from the datasheet curves: walls
//! facing the sensor at datasheet distances (white and gray: the reading does not depend on
//! reflectivity), the fold-back ambiguity near contact, dropout on a dark wall and on a slanted
//! mirror, the noise's spread, and the free-running measurement period on a moving rig; each on
//! both paths (WGSL passes and cast, native twins and cast). The twins against the WGSL pass by
//! pass, the two paths against each other, and bad parameters.

mod common;

use common::*;
use glam::{DVec3, Vec3};
use rangesim::cast::Backend;
use rangesim::pose::{Pose, Trajectory};
use rangesim::scene::{Material, Scene};
use rangesim::sensor::ir_proximity::{IrProximity, IrProximityConfig, Reading};
use rangesim::sensor::shared::transducers::Ring;

/// A material of reflectivity `rho`, specularity `s` and specular exponent `m`.
fn ir_material(name: &str, rho: f32, s: f32, m: f32) -> Material {
    Material { name: name.into(), reflectivity: rho, specularity: s, specular_exponent: m, ..Material::default() }
}

/// A 1 × 1 m wall through `p` with unit normal `n` in the xy plane.
fn wall(p: DVec3, n: DVec3) -> Vec<[Vec3; 3]> {
    let along = DVec3::new(-n.y, n.x, 0.0) * 0.5;
    quad(p.as_vec3(), along.as_vec3(), Vec3::new(0.0, 0.0, 0.5)).to_vec()
}

/// A wall facing a transducer at the origin (beam along +x) at `d` m.
fn facing_wall(d: f64, m: Material, backend: Backend) -> World {
    world(wall(DVec3::new(d, 0.0, 0.0), DVec3::NEG_X), vec![0, 0], vec![m], backend)
}

/// `cfg` without noise and with phase 0.
fn quiet(mut cfg: IrProximityConfig) -> IrProximityConfig {
    cfg.noise_v = 0.0;
    cfg.phase_s = Some(0.0);
    cfg
}

/// Measures `w` once at time `t` with the rig on `trajectory` (mount at the rig origin).
fn measure_at(
    w: &World,
    cfg: &IrProximityConfig,
    trajectory: &Trajectory,
    t: f64,
    frame: u32,
    seed: u64,
) -> Vec<Reading> {
    let ir = IrProximity::new(w.engine, cfg.clone()).expect("IR sensor");
    let mut ctx = frame_ctx(w, trajectory.pose_at(t), trajectory);
    ctx.time_s = t;
    ctx.frame = frame;
    ctx.seed = seed;
    ir.measure(&ctx).expect("measure")
}

/// One reading of a still transducer at the origin.
fn measure(w: &World, cfg: &IrProximityConfig) -> Reading {
    measure_at(w, cfg, &still(Pose::IDENTITY), 0.0, 0, 1)[0]
}

/// A white (ρ 0.9) and a gray (ρ 0.18) wall facing the sensor at datasheet distances read the
/// datasheet's voltage within 0.01 V and, inverted, the distance within 1 %: every ray of the
/// cone meets the wall at the same depth along the axis, so z_eff is the wall's distance
/// whatever the reflectivity. The signal is that of the axis ray's spot, b beside the
/// receiver: S = ρ/0.9·max_range²·cos_r/R² with R² = d² + b², cos_r = d/R, within 2 % (the
/// cone's spots lie up to tan 2°·d off the axis); for the gray wall at the far end it is
/// ≈ 0.2 > min_signal 0.1.
/// GP2Y0A21YK: 10 cm 2.28 V, 20 cm 1.31, 30 cm 0.92, 50 cm 0.59, 80 cm 0.39.
/// GP2Y0A02YK: 20 cm 2.53 V, 50 cm 1.23, 100 cm 0.65, 150 cm 0.44 (148 cm is 0.44 V too: the
/// user reads the middle of that flat stretch, 149 cm, 0.7 % short).
#[test]
fn walls_at_datasheet_distances() {
    let cases = [
        (
            IrProximityConfig::sharp_gp2y0a21yk(),
            vec![(0.10, 2.28), (0.20, 1.31), (0.30, 0.92), (0.50, 0.59), (0.80, 0.39)],
        ),
        (IrProximityConfig::sharp_gp2y0a02yk(), vec![(0.20, 2.53), (0.50, 1.23), (1.00, 0.65), (1.50, 0.44)]),
    ];
    for backend in PATHS {
        for (cfg, points) in &cases {
            let cfg = quiet(cfg.clone());
            for &(d, v) in points {
                for rho in [0.9, 0.18] {
                    let w = facing_wall(d, ir_material("wall", rho, 0.0, 20.0), backend);
                    let r = measure(&w, &cfg);
                    let what = format!("{backend:?} {} ρ {rho} at {d} m", cfg.preset);
                    assert!((r.voltage_v - v).abs() <= 0.01, "{what}: {} V vs {v}", r.voltage_v);
                    assert!((r.distance_m - d).abs() <= 0.01 * d, "{what}: distance {}", r.distance_m);
                    assert!((r.true_depth_m - d).abs() < 1e-5, "{what}: true depth {}", r.true_depth_m);
                    let (b, m) = (cfg.baseline_m, cfg.max_range_m);
                    let s = rho as f64 / 0.9 * m * m * d / (d * d + b * b).powf(1.5);
                    assert!((r.signal / s - 1.0).abs() < 0.02, "{what}: signal {} vs {s}", r.signal);
                }
            }
        }
    }
}

/// Any number of rays samples the cone (1 is the axis alone; 5 and 7 leave the cast's
/// 8-ray tiles part-filled, across 3 transducers): a white wall at 30 cm reads 0.92 V and
/// 30 cm on each transducer with each.
#[test]
fn any_ray_count_reads_the_wall() {
    for backend in PATHS {
        let w = facing_wall(0.3, ir_material("white", 0.9, 0.0, 20.0), backend);
        for rays in [1, 5, 7] {
            let mut cfg = quiet(IrProximityConfig::sharp_gp2y0a21yk());
            cfg.rays = rays;
            cfg.transducers.array = Some(vec![Pose::IDENTITY; 3]);
            for r in measure_at(&w, &cfg, &still(Pose::IDENTITY), 0.0, 0, 1) {
                assert!((r.voltage_v - 0.92).abs() < 1e-4, "{backend:?} {rays} rays: {r:?}");
                assert!((r.distance_m - 0.3).abs() < 1e-4, "{backend:?} {rays} rays: {r:?}");
            }
        }
    }
}

/// Fold-back: a wall at 4 cm, nearer than the GP2Y0A21YK's 6 cm peak, gives
/// V = 3.11·4/6 = 2.0733 V on the fold-back branch; the far branch has that voltage between
/// 10 cm (2.28 V) and 12 cm (2.03 V), at 10 + 2·(2.28 − 2.0733)/0.25 = 11.653 cm, which is the
/// distance the user reads.
#[test]
fn wall_inside_the_peak_reads_farther() {
    for backend in PATHS {
        let w = facing_wall(0.04, ir_material("white", 0.9, 0.0, 20.0), backend);
        let r = measure(&w, &quiet(IrProximityConfig::sharp_gp2y0a21yk()));
        assert!((r.voltage_v - 2.07333).abs() < 1e-4, "{backend:?}: {} V", r.voltage_v);
        assert!((r.distance_m - 0.116533).abs() < 2e-4, "{backend:?}: distance {}", r.distance_m);
        assert!((r.true_depth_m - 0.04).abs() < 1e-6);
    }
}

/// Dropout: a dark wall (ρ 0.02) at 60 cm gives S = ρ/0.9·0.8²·d/(d² + b²)^1.5 (b = 2 cm,
/// see [`walls_at_datasheet_distances`]) = 0.0394 < 0.1: no reading, the output 0.25 V and the
/// distance +inf. At 15 cm, S = 0.616 reads V(15 cm) = (1.76 + 1.57)/2 = 1.665 V, 15 cm.
#[test]
fn dark_wall_drops_out_far_and_reads_near() {
    let cfg = quiet(IrProximityConfig::sharp_gp2y0a21yk());
    for backend in PATHS {
        let far = measure(&facing_wall(0.6, ir_material("dark", 0.02, 0.0, 20.0), backend), &cfg);
        assert!((far.signal - 0.0395).abs() < 0.001, "{backend:?}: signal {}", far.signal);
        assert_eq!(far.voltage_v, 0.25, "{backend:?}");
        assert_eq!(far.distance_m, f64::INFINITY);
        assert!(far.depth_m.is_nan());
        assert!((far.true_depth_m - 0.6).abs() < 1e-5, "the axis still meets the wall");
        let near = measure(&facing_wall(0.15, ir_material("dark", 0.02, 0.0, 20.0), backend), &cfg);
        assert!((near.signal - 0.616).abs() < 0.01, "{backend:?}: signal {}", near.signal);
        assert!((near.voltage_v - 1.665).abs() < 1e-4, "{backend:?}: {} V", near.voltage_v);
        assert!((near.distance_m - 0.15).abs() < 1e-4, "{backend:?}: distance {}", near.distance_m);
    }
}

/// A wall through (0.3, 0, 0) turned 30° about z. The emitter's axis, 1 cm to the right
/// (y = −b/2), meets it at 0.3 − 0.01·tan 30° = 0.29423 m. A mirror-like one (specularity 1,
/// exponent 1000) reflects the beam 60° away from the receiver: its lobe there is
/// cos(≈60°)^1000 ≈ 0, so no reading. A matte one (specularity 0) sends ρ·cos 30°/0.294² of
/// light (S ≈ 6.4): it reads, the spot's depths spread ±tan 2°·tan 30°, about ±1.2 %, around
/// the axis depth, so the distance is the 29.4 cm along the axis within 3 %.
#[test]
fn slanted_mirror_drops_out_slanted_matte_reads() {
    let a = 30f64.to_radians();
    let n = DVec3::new(-a.cos(), a.sin(), 0.0);
    let cfg = quiet(IrProximityConfig::sharp_gp2y0a21yk());
    for backend in PATHS {
        let tris = || wall(DVec3::new(0.3, 0.0, 0.0), n);
        let mirror = measure(&world(tris(), vec![0, 0], vec![ir_material("mirror", 0.9, 1.0, 1000.0)], backend), &cfg);
        assert!(mirror.signal < 1e-6, "{backend:?}: mirror signal {}", mirror.signal);
        assert_eq!((mirror.voltage_v, mirror.distance_m), (0.25, f64::INFINITY), "{backend:?}");
        let matte = measure(&world(tris(), vec![0, 0], vec![ir_material("matte", 0.9, 0.0, 20.0)], backend), &cfg);
        let axis = 0.3 - 0.01 * a.tan();
        assert!((matte.true_depth_m - axis).abs() < 1e-5, "{backend:?}: true depth {}", matte.true_depth_m);
        assert!(matte.signal > 5.5 && matte.signal < 7.0, "{backend:?}: matte signal {}", matte.signal);
        assert!((matte.distance_m / axis - 1.0).abs() < 0.03, "{backend:?}: matte distance {}", matte.distance_m);
    }
}

/// A mirror facing the sensor at 25 cm: its light comes from the emitter's image, at depth
/// z + (p − r)·x = 0.25 + 0.25 = 0.5 m, so the reading is V(50 cm) = 0.59 V and 50 cm. The
/// lobe (exponent 1000, about 0.045 rad wide) around the mirror direction reaches the
/// receiver, 2 cm beside the emitter, from the rays tilted toward it.
#[test]
fn facing_mirror_reads_twice_its_distance() {
    let cfg = quiet(IrProximityConfig::sharp_gp2y0a21yk());
    for backend in PATHS {
        let r = measure(&facing_wall(0.25, ir_material("mirror", 0.9, 1.0, 1000.0), backend), &cfg);
        assert!(r.signal > cfg.min_signal, "{backend:?}: signal {}", r.signal);
        assert!((r.depth_m - 0.5).abs() < 0.005, "{backend:?}: triangulated depth {}", r.depth_m);
        assert!((r.distance_m - 0.5).abs() < 0.01, "{backend:?}: distance {}", r.distance_m);
    }
}

/// Noise: 64 transducers at one pose facing a white wall at 30 cm (V = 0.92 V), over 8 frames
/// and 2 seeds (1024 draws) with σ = 0.01 V: the sample mean is 0.92 within 4σ/√1024 =
/// 0.00125 V and the sample σ 0.01 within 4·σ/√(2·1024) = 0.0009 V.
#[test]
fn noise_has_the_configured_spread() {
    let mut cfg = IrProximityConfig::sharp_gp2y0a21yk();
    cfg.transducers.array = Some(vec![Pose::IDENTITY; 64]);
    for backend in PATHS {
        let w = facing_wall(0.3, ir_material("white", 0.9, 0.0, 20.0), backend);
        let traj = still(Pose::IDENTITY);
        let mut v = Vec::new();
        for seed in [1, 2] {
            for frame in 0..8 {
                v.extend(measure_at(&w, &cfg, &traj, 0.1 * frame as f64, frame, seed).iter().map(|r| r.voltage_v));
            }
        }
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        assert!((mean - 0.92).abs() < 0.00125, "{backend:?}: mean {mean}");
        assert!((sd - 0.01).abs() < 0.0009, "{backend:?}: σ {sd}");
    }
}

/// The free-running period: phase 0.01 s, T = 0.0383 s, the rig backing away from a wall at
/// x = 0.5 m at 0.2 m/s (x = −0.2·t). A frame at t = 0.1 reports the measurement completed at
/// 0.01 + 2·0.0383 = 0.0866 s, which saw the wall from the rig's pose at 0.0866 − 0.01915 =
/// 0.06745 s: depth 0.5 + 0.2·0.06745 = 0.51349 m (the frame's own pose would give 0.52). A
/// frame at t = 0.12 (before the next completion at 0.1249) reports the same measurement,
/// reading for reading; one at t = 0.13 reports the next, seen at 0.10575 s: 0.52115 m.
#[test]
fn frames_report_the_last_completed_measurement() {
    let mut cfg = quiet(IrProximityConfig::sharp_gp2y0a21yk());
    cfg.phase_s = Some(0.01);
    let traj = Trajectory::new(vec![(0.0, Pose::IDENTITY), (1.0, Pose::from_rpy([-0.2, 0.0, 0.0], [0.0; 3]))]);
    for backend in PATHS {
        let w = facing_wall(0.5, ir_material("white", 0.9, 0.0, 20.0), backend);
        let a = measure_at(&w, &cfg, &traj, 0.1, 1, 1)[0];
        assert!((a.measured_at_s - 0.0866).abs() < 1e-12, "{backend:?}: measured at {}", a.measured_at_s);
        assert!((a.true_depth_m - 0.51349).abs() < 1e-5, "{backend:?}: depth {}", a.true_depth_m);
        let b = measure_at(&w, &cfg, &traj, 0.12, 2, 1)[0];
        assert_eq!((b.voltage_v, b.true_depth_m, b.measured_at_s), (a.voltage_v, a.true_depth_m, a.measured_at_s));
        let c = measure_at(&w, &cfg, &traj, 0.13, 3, 1)[0];
        assert!((c.measured_at_s - 0.1249).abs() < 1e-12, "{backend:?}: measured at {}", c.measured_at_s);
        assert!((c.true_depth_m - 0.52115).abs() < 1e-5, "{backend:?}: depth {}", c.true_depth_m);
        assert!(c.voltage_v < a.voltage_v, "farther, lower");
    }
}

/// A ring of 8 GP2Y0A21YKs (radius 5 cm) in a 1.2 × 0.9 m box open on one side: white,
/// gray, dark and mirror walls at various slants, and a miss through the opening.
fn box_scene() -> (Scene, IrProximityConfig) {
    let tris: Vec<[Vec3; 3]> = [
        wall(DVec3::new(0.5, 0.0, 0.0), DVec3::new(-1.0, 0.2, 0.0).normalize()),
        wall(DVec3::new(0.0, 0.35, 0.0), DVec3::NEG_Y),
        wall(DVec3::new(-0.4, 0.1, 0.0), DVec3::new(1.0, -0.4, 0.0).normalize()),
        wall(DVec3::new(0.2, 0.25, 0.0), DVec3::new(-0.7, -0.7, 0.0).normalize()),
    ]
    .concat();
    let materials = vec![
        ir_material("white", 0.9, 0.0, 20.0),
        ir_material("gray", 0.18, 0.3, 50.0),
        ir_material("dark", 0.05, 0.0, 20.0),
        ir_material("mirror", 0.9, 0.95, 800.0),
    ];
    let material = (0..8).map(|i| i / 2).collect();
    let n = tris.len();
    let scene = Scene {
        triangles: tris,
        material,
        object: (0..n as u32).map(|i| i / 2).collect(),
        materials,
        ..Default::default()
    };
    let mut cfg = IrProximityConfig::sharp_gp2y0a21yk();
    cfg.transducers.ring = Some(Ring { count: 8, radius_m: 0.05, height_m: 0.0, start_deg: 10.0 });
    cfg.rays = 64;
    (scene, cfg)
}

/// Every IR proximity pass against its twin on [`box_scene`]. The rays' directions go
/// through `cos`, `sin` and `sqrt` of the spiral, which lavapipe and Rust's libm round an ULP
/// or so apart: measured 56 of 4096 words, ≤ 1.9e-9; allowed 1.2e-7 (2 ULP of a unit
/// vector's largest component). The shadow rays are the same arithmetic on the same inputs:
/// exact. The readings go through `pow` (the mirror lobe), the power sums and the noise draw's
/// `log` and `cos`: measured 9 of 32 words, ≤ 1.2e-7 on values up to ~10 (signals); allowed
/// 2e-7 + 1e-6·|x|.
#[test]
fn ir_proximity_twins_match_wgsl() {
    let (scene, cfg) = box_scene();
    let (w, check) = checked_world_of(scene);
    let traj = still(Pose::IDENTITY);
    let readings = measure_at(&w, &cfg, &traj, 0.0, 0, 3);
    assert!(readings.iter().filter(|r| r.distance_m.is_finite()).count() >= 3, "{readings:#?}");
    assert!(readings.iter().any(|r| r.true_depth_m.is_infinite()), "one looks out of the opening");
    report_twins(check);
    assert_twins(
        check,
        &[
            ("rangesim.ir_proximity.rays", 1.2e-7, 0.0, 0),
            ("rangesim.ir_proximity.shadow_rays", 0.0, 0.0, 0),
            ("rangesim.ir_proximity.measure", 2e-7, 1e-6, 0),
        ],
    );
}

/// Both paths read the box alike: the same transducers read, voltages within 1e-4 V,
/// distances within 1e-4 m, true depths within 1e-5 m, signals within 1e-4 relative. The two
/// casts (WGSL and native) differ by a few ULP in t, which the sums and the curve inherit.
#[test]
fn ir_proximity_paths_agree() {
    let (scene, mut cfg) = box_scene();
    cfg.noise_v = 0.0;
    let traj = still(Pose::IDENTITY);
    let runs: Vec<Vec<Reading>> =
        PATHS.iter().map(|&b| measure_at(&world_of(scene.clone(), b), &cfg, &traj, 0.05, 1, 3)).collect();
    for (j, (g, c)) in runs[0].iter().zip(&runs[1]).enumerate() {
        assert_eq!(g.distance_m.is_finite(), c.distance_m.is_finite(), "transducer {j}: {g:?} vs {c:?}");
        assert!((g.voltage_v - c.voltage_v).abs() <= 1e-4, "transducer {j}: {} vs {} V", g.voltage_v, c.voltage_v);
        if g.distance_m.is_finite() {
            assert!(
                (g.distance_m - c.distance_m).abs() <= 1e-4,
                "transducer {j}: {} vs {}",
                g.distance_m,
                c.distance_m
            );
        }
        assert!(
            g.true_depth_m == c.true_depth_m || (g.true_depth_m - c.true_depth_m).abs() <= 1e-5,
            "transducer {j}: true depth {} vs {}",
            g.true_depth_m,
            c.true_depth_m
        );
        assert!(
            (g.signal - c.signal).abs() <= 1e-4 * g.signal.max(1e-3),
            "transducer {j}: {} vs {}",
            g.signal,
            c.signal
        );
        assert_eq!(g.measured_at_s, c.measured_at_s);
    }
}

/// Bad input: each names the file, the key and what is allowed.
#[test]
fn bad_ir_parameters() {
    let cases = [
        ("preset = \"gp2d12\"", "sensor[0].preset", "sharp_gp2y0a21yk or sharp_gp2y0a02yk"),
        ("curve = [[0.1, 2.0]]", "sensor[0].curve", "2 to 255"),
        ("curve = [[0.1, 2.0], [0.1, 1.0]]", "sensor[0].curve", "beyond the previous"),
        ("curve = [[0.0, 2.0], [0.1, 1.0]]", "sensor[0].curve", "> 0"),
        ("curve = [[0.1, 2.0], [0.2, 6.0]]", "sensor[0].curve", "0 to 5.5"),
        ("curve = [[0.1, 2.0], [0.2, 1.0], [0.3, 1.2]]", "sensor[0].curve", "must not rise"),
        ("curve = [[0.1, 2.0, 3.0]]", "sensor[0].curve", "invalid length 3"),
        ("ring = { count = 4 }\narray = [{ translation = [0, 0, 0] }]", "sensor[0].array", "not both"),
        ("ring = { count = 300 }", "sensor[0].ring.count", "1 to 256"),
        ("rays = 0", "sensor[0].rays", "1 to 4096"),
        ("beam_half_angle_deg = 45", "sensor[0].beam_half_angle_deg", "0 to 30"),
        ("no_return_v = 0.5", "sensor[0].no_return_v", "below the curve's last voltage"),
        ("fold_back_v = 3.2", "sensor[0].fold_back_v", "below the curve's peak voltage"),
        ("min_range_m = 0.01\nmax_range_m = 0.05", "sensor[0].max_range_m", "beyond the curve's peak"),
        ("phase_s = 0.05", "sensor[0].phase_s", "phase_s < period_s"),
        ("period_s = 0", "sensor[0].period_s", "0.0001 to 10"),
    ];
    assert_bad_sensor_keys("ir_proximity", &cases);
}

/// A scene's `curve` replaces the preset's points (and keeps the fold-back point at 0 m), and
/// the preset sets the range.
#[test]
fn curve_and_preset_from_the_scene_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    std::fs::write(dir.path().join("plane.obj"), "v -1 0 -1\nv 1 0 -1\nv 1 0 1\nf 1 2 3\n").expect("obj");
    let scene = dir.path().join("scene.toml");
    let text = "[[mesh]]\npath = \"plane.obj\"\n[[sensor]]\nkind = \"ir_proximity\"\npreset = \"sharp_gp2y0a02yk\"\n\
                curve = [[0.2, 2.5], [1, 0.6], [1.5, 0.45]]\n";
    std::fs::write(&scene, text).expect("toml");
    let cfg = rangesim::config::load(&scene).unwrap_or_else(|e| panic!("{e}"));
    let (p, d) = (cfg.sensors[0].config.keys(), cfg.sensors[0].config.derived());
    assert_eq!(p["preset"], "sharp_gp2y0a02yk");
    assert_eq!(p["max_range_m"], 1.5);
    assert_eq!(p["baseline_m"], 0.0198);
    assert_eq!(p["curve"], serde_json::json!([[0.2, 2.5], [1.0, 0.6], [1.5, 0.45]]));
    assert_eq!(d["curve_m_v"], serde_json::json!([[0.0, 0.0], [0.2, 2.5], [1.0, 0.6], [1.5, 0.45]]));
}

/// A reading carries the class and instance of the surface on its beam axis: two walls side
/// by side (objects 0 and 1 of classes 50 and 51), the transducer turned to face each in turn
/// (the beam axis ±0.3 m off the seam at 0.5 m), then facing nothing (0, 0); on both paths.
#[test]
fn readings_name_the_surface_on_the_axis() {
    for backend in PATHS {
        let mut tris = wall(DVec3::new(0.5, 0.5, 0.0), DVec3::NEG_X);
        tris.extend(wall(DVec3::new(0.5, -0.5, 0.0), DVec3::NEG_X));
        let mut scene = rangesim::scene::Scene {
            triangles: tris,
            material: vec![0; 4],
            object: vec![0, 0, 1, 1],
            materials: vec![ir_material("white", 0.9, 0.0, 20.0)],
            ..Default::default()
        };
        scene.labels.object_class = vec![50, 51];
        let w = world_of(scene, backend);
        let cfg = quiet(IrProximityConfig::sharp_gp2y0a21yk());
        for (yaw_deg, want) in [(31.0f64, (50, 1)), (-31.0, (51, 2)), (180.0, (0, 0))] {
            let traj = still(Pose::from_rpy([0.0; 3], [0.0, 0.0, yaw_deg.to_radians()]));
            let r = measure_at(&w, &cfg, &traj, 0.0, 0, 1)[0];
            assert_eq!((r.class, r.instance), want, "{backend:?} yaw {yaw_deg}°: {r:?}");
        }
    }
}
