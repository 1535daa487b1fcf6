//! Lidar physics against numbers derived by hand: phase wrap and two-frequency unwrapping,
//! mixed measurements at a step edge, dual returns through glass, cos θ / r² radiometry,
//! motion distortion, determinism, each on both paths (every pass in WGSL, every pass native).
//! The twins against the WGSL passes dispatch by dispatch in the room, and the room's scans on
//! the two paths against each other.

mod common;

use common::*;
use glam::{DVec3, Vec3};
use rangesim::cast::Backend;
use rangesim::pose::{Pose, Trajectory};
use rangesim::scene::Material;
use rangesim::sensor::lidar::{LidarConfig, PatternSpec, Ranging, Returns, Scan};

const C: f64 = 299_792_458.0;

/// A wall facing −x at distance `x` (a 200 m square).
fn wall(x: f32) -> [[Vec3; 3]; 2] {
    quad(Vec3::new(x, 0.0, 0.0), Vec3::new(0.0, 100.0, 0.0), Vec3::new(0.0, 0.0, 100.0))
}

/// A noise-free planar scanner of `fov_deg` in `step_deg` steps, 100 m.
fn planar(fov_deg: f64, step_deg: f64) -> LidarConfig {
    let mut c = LidarConfig::new(PatternSpec::Planar { fov_deg, step_deg }, 10.0, 100.0);
    c.range_noise_m = 0.0;
    c.range_resolution_m = 0.0;
    c.phase_noise_rad = 0.0;
    c.min_range_m = 0.0;
    c
}

fn mat(name: &str, rho: f32) -> Material {
    material(name, rho)
}

/// Index of the beam nearest azimuth `az_deg`.
fn beam_at(scan: &Scan, az_deg: f64) -> usize {
    let az = az_deg.to_radians() as f32;
    (0..scan.beams.len())
        .min_by(|&a, &b| {
            (scan.pattern.beams[a].azimuth - az).abs().total_cmp(&(scan.pattern.beams[b].azimuth - az).abs())
        })
        .expect("beams")
}

/// Phase shift at f = 10 MHz: R_a = c/(2f) = 14.9896 m, so a wall at 20 m reads
/// 20 − 14.9896 = 5.0104 m; with a second frequency of 9 MHz (R_a = 16.655 m) the wraps are
/// resolved and it reads 20 m.
#[test]
fn phase_wraps_and_two_frequencies_unwrap() {
    for backend in PATHS {
        let w = world(wall(20.0).to_vec(), vec![0, 0], vec![mat("wall", 0.5)], backend);
        let mut cfg = planar(2.0, 1.0);
        cfg.ranging = Ranging::Phase;
        cfg.modulation_hz = 10e6;
        let scan = scan_lidar(&w, &cfg, &still(Pose::IDENTITY), Pose::IDENTITY, 1);
        let centre = beam_at(&scan, 0.0);
        let want = 20.0 - C / (2.0 * 10e6);
        assert!(
            (scan.beams[centre].range[0] as f64 - want).abs() < 1e-3,
            "{backend:?}: wrapped {} vs {want}",
            scan.beams[centre].range[0]
        );
        cfg.modulation2_hz = Some(9e6);
        let scan = scan_lidar(&w, &cfg, &still(Pose::IDENTITY), Pose::IDENTITY, 1);
        let got = scan.beams[centre].range[0];
        assert!((got as f64 - 20.0).abs() < 1e-3, "{backend:?}: unwrapped {got}");
    }
}

/// With phase noise σ₀ at the threshold the spread of the range is σ₀·(c/4πf)·√(threshold/A);
/// a weaker return is noisier.
#[test]
fn phase_noise_grows_as_amplitude_falls() {
    for backend in PATHS {
        phase_noise_on(backend);
    }
}

fn phase_noise_on(backend: Backend) {
    let spread = |rho: f32| {
        let w = world(wall(10.0).to_vec(), vec![0, 0], vec![mat("wall", rho)], backend);
        let mut cfg = planar(20.0, 0.05);
        cfg.ranging = Ranging::Phase;
        cfg.phase_noise_rad = 0.05;
        let scan = scan_lidar(&w, &cfg, &still(Pose::IDENTITY), Pose::IDENTITY, 3);
        // Residual after removing the geometric 10 / cos(az).
        let res: Vec<f64> = scan
            .pattern
            .beams
            .iter()
            .zip(&scan.beams)
            .map(|(b, o)| o.range[0] as f64 - 10.0 / (b.azimuth as f64).cos())
            .collect();
        let m = res.iter().sum::<f64>() / res.len() as f64;
        (res.iter().map(|r| (r - m).powi(2)).sum::<f64>() / res.len() as f64).sqrt()
    };
    let bright = spread(0.9);
    let dark = spread(0.1);
    // σ ∝ 1/√A: amplitude ratio 9 → noise ratio 3 (within sampling error of 400 beams).
    assert!(
        (dark / bright - 3.0).abs() < 0.6,
        "{backend:?}: noise ratio {} (bright {bright}, dark {dark})",
        dark / bright
    );
    let sigma0 = 0.05 * C / (4.0 * std::f64::consts::PI * 10e6);
    let threshold = 0.1 / (0.4f64 * 100.0).powi(2);
    let expected_bright = sigma0 * (threshold / (0.9 / 100.0)).sqrt();
    assert!((bright / expected_bright - 1.0).abs() < 0.25, "{backend:?}: bright σ {bright} vs {expected_bright}");
}

/// A near panel at 5 m covering y < 0 in front of a far wall at 10 m. Beams whose footprint
/// straddles the edge: phase shift reports a range between the surfaces; pulsed dual reports
/// both; beams away from the edge see one surface only.
#[test]
fn step_edge_mixed_measurements() {
    let near = quad(Vec3::new(5.0, -5.0, 0.0), Vec3::new(0.0, 5.0, 0.0), Vec3::new(0.0, 0.0, 5.0));
    let tris = [near, wall(10.0)].concat();
    for backend in PATHS {
        let w = world(tris.clone(), vec![0, 0, 0, 0], vec![mat("white", 0.8)], backend);
        let mut cfg = planar(4.0, 0.02);
        cfg.subrays = 16;
        cfg.divergence_mrad = 10.0;
        cfg.ranging = Ranging::Phase;
        let scan = scan_lidar(&w, &cfg, &still(Pose::IDENTITY), Pose::IDENTITY, 1);
        let between = scan.beams.iter().filter(|o| o.range[0] > 5.05 && o.range[0] < 9.9).count();
        assert!(between >= 2, "{backend:?}: {between} mixed phase readings");
        for (b, o) in scan.pattern.beams.iter().zip(&scan.beams) {
            let az = (b.azimuth as f64).to_degrees();
            if az.abs() > 0.5 {
                let want = if az < 0.0 { 5.0 } else { 10.0 } / (b.azimuth as f64).cos();
                assert!((o.range[0] as f64 - want).abs() < 0.01, "{backend:?} az {az}: {} vs {want}", o.range[0]);
            }
        }
        cfg.ranging = Ranging::Pulsed;
        cfg.returns = Returns::Dual;
        let scan = scan_lidar(&w, &cfg, &still(Pose::IDENTITY), Pose::IDENTITY, 1);
        let doubles: Vec<_> = scan.beams.iter().filter(|o| o.count == 2).collect();
        assert!(!doubles.is_empty(), "{backend:?}: no dual returns at the edge");
        for o in &doubles {
            let (a, b) = (o.range[0].min(o.range[1]), o.range[0].max(o.range[1]));
            assert!((a - 5.0).abs() < 0.01 && (b - 10.0).abs() < 0.01, "{backend:?}: dual {a} {b}");
        }
    }
}

/// Echoes closer than the pulse separates (0.3 m < 0.75 m) merge into one return whose range
/// lies between the two surfaces.
#[test]
fn close_echoes_merge() {
    let near = quad(Vec3::new(5.0, -5.0, 0.0), Vec3::new(0.0, 5.0, 0.0), Vec3::new(0.0, 0.0, 5.0));
    for backend in PATHS {
        let w = world([near, wall(5.3)].concat(), vec![0, 0, 0, 0], vec![mat("white", 0.8)], backend);
        let mut cfg = planar(4.0, 0.02);
        cfg.subrays = 16;
        cfg.divergence_mrad = 10.0;
        cfg.returns = Returns::Dual;
        let scan = scan_lidar(&w, &cfg, &still(Pose::IDENTITY), Pose::IDENTITY, 1);
        assert!(scan.beams.iter().all(|o| o.count == 1), "{backend:?}: merged echoes must give one return");
        let merged = scan.beams.iter().filter(|o| o.range[0] > 5.02 && o.range[0] < 5.28).count();
        assert!(merged >= 2, "{backend:?}: {merged} merged readings between the surfaces");
    }
}

/// A glass pane (ρ 0.08, T 0.9) at 3 m in front of a wall (ρ 0.5) at 8 m. On axis the pane
/// returns 0.08/3² = 8.9e-3 and the wall 0.5·0.9²/8² = 6.3e-3: dual mode reports both (the
/// strongest, the pane, first; the last, the wall, second); one layer sees only the pane.
#[test]
fn glass_gives_two_returns() {
    let pane = quad(Vec3::new(3.0, 0.0, 0.0), Vec3::new(0.0, 2.0, 0.0), Vec3::new(0.0, 0.0, 2.0));
    let glass = Material { name: "glass".into(), reflectivity: 0.08, transmission: 0.9, ..Material::default() };
    for backend in PATHS {
        let w = world([pane, wall(8.0)].concat(), vec![0, 0, 1, 1], vec![glass.clone(), mat("wall", 0.5)], backend);
        let mut cfg = planar(2.0, 1.0);
        cfg.returns = Returns::Dual;
        let scan = scan_lidar(&w, &cfg, &still(Pose::IDENTITY), Pose::IDENTITY, 1);
        let o = scan.beams[beam_at(&scan, 0.0)];
        assert_eq!(o.count, 2, "{backend:?}");
        assert!((o.range[0] - 3.0).abs() < 1e-4 && (o.range[1] - 8.0).abs() < 1e-4, "{backend:?}: {:?}", o.range);
        assert!((o.p0[3] as f64 - 0.08 / 9.0).abs() < 1e-6, "pane amplitude {}", o.p0[3]);
        assert!((o.p1[3] as f64 - 0.5 * 0.81 / 64.0).abs() < 1e-6, "wall amplitude {}", o.p1[3]);
        cfg.layers = 1;
        let scan = scan_lidar(&w, &cfg, &still(Pose::IDENTITY), Pose::IDENTITY, 1);
        let o = scan.beams[beam_at(&scan, 0.0)];
        assert_eq!(o.count, 1);
        assert!((o.range[0] - 3.0).abs() < 1e-4);
    }
}

/// Lambertian radiometry: amplitude ρ·cos θ / r². Turning the wall by 60° halves it; doubling
/// the distance quarters it.
#[test]
fn intensity_follows_cosine_over_r_squared() {
    for backend in PATHS {
        let amplitude = |dist: f64, tilt_deg: f64| {
            let t = tilt_deg.to_radians();
            let along = DVec3::new(-t.sin(), t.cos(), 0.0) * 50.0;
            let tris = quad(DVec3::new(dist, 0.0, 0.0).as_vec3(), along.as_vec3(), Vec3::new(0.0, 0.0, 50.0)).to_vec();
            let w = world(tris, vec![0, 0], vec![mat("lambert", 0.6)], backend);
            let scan = scan_lidar(&w, &planar(2.0, 1.0), &still(Pose::IDENTITY), Pose::IDENTITY, 1);
            let o = scan.beams[beam_at(&scan, 0.0)];
            assert!((o.range[0] as f64 - dist).abs() < 1e-4, "{backend:?}: range {}", o.range[0]);
            o.p0[3] as f64
        };
        let a0 = amplitude(4.0, 0.0);
        assert!((a0 - 0.6 / 16.0).abs() < 1e-6, "{backend:?}: {a0}");
        assert!((amplitude(4.0, 60.0) / a0 - 0.5).abs() < 1e-4, "{backend:?}");
        assert!((amplitude(8.0, 0.0) / a0 - 0.25).abs() < 1e-4, "{backend:?}");
        assert!((amplitude(8.0, 60.0) / a0 - 0.125).abs() < 1e-4, "{backend:?}");
    }
}

/// A dark target beyond the reach of the detection threshold drops out; a bright one at the
/// same range does not.
#[test]
fn weak_returns_drop_out() {
    let mut cfg = planar(2.0, 1.0);
    cfg.max_range_m = 100.0;
    for backend in PATHS {
        // Threshold 0.1/40² = 6.25e-5: at 60 m ρ 0.1 gives 2.8e-5 (lost), ρ 0.9 gives 2.5e-4.
        let seen = |rho: f32| {
            let w = world(wall(60.0).to_vec(), vec![0, 0], vec![mat("t", rho)], backend);
            let scan = scan_lidar(&w, &cfg, &still(Pose::IDENTITY), Pose::IDENTITY, 1);
            scan.beams[beam_at(&scan, 0.0)]
        };
        let dark = seen(0.1);
        assert!(dark.count == 0 && dark.range[0].is_nan(), "{backend:?}: {dark:?}");
        assert!((seen(0.9).range[0] - 60.0).abs() < 1e-3, "{backend:?}");
    }
}

/// A rig driving at 10 m/s toward a wall 20 m ahead while a single-laser head turns at 10 Hz:
/// each beam leaves from where the rig is at its own firing time, so a point's x in the
/// sensor frame is 20 − 10·t.
#[test]
fn motion_distortion_follows_firing_time() {
    for backend in PATHS {
        let w = world(wall(20.0).to_vec(), vec![0, 0], vec![mat("wall", 0.5)], backend);
        let mut cfg = planar(1.0, 1.0);
        cfg.pattern = PatternSpec::Rotating { elevations_deg: vec![0.0], offsets_s: vec![0.0], step_deg: 1.0 };
        let traj = Trajectory::new(vec![(0.0, Pose::IDENTITY), (1.0, Pose::from_rpy([10.0, 0.0, 0.0], [0.0; 3]))]);
        let scan = scan_lidar(&w, &cfg, &traj, Pose::IDENTITY, 1);
        let pts = &scan.points;
        let ahead: Vec<_> = pts.iter().filter(|p| p.x > 0.0 && p.y.abs() < p.x).collect();
        assert!(ahead.len() > 60, "{backend:?}: {} points on the wall", ahead.len());
        for p in &ahead {
            let want = 20.0 - 10.0 * p.time as f64;
            assert!((p.x as f64 - want).abs() < 2e-3, "{backend:?}: x {} at t {} vs {want}", p.x, p.time);
        }
        let span =
            ahead.iter().map(|p| p.time).fold(0.0f32, f32::max) - ahead.iter().map(|p| p.time).fold(1.0f32, f32::min);
        assert!(span > 0.05, "{backend:?}: the wall spans most of a turn: {span} s");
    }
}

/// The same seed gives the same scan; another seed gives other range noise.
#[test]
fn noise_is_deterministic_per_seed() {
    for backend in PATHS {
        let w = world(wall(10.0).to_vec(), vec![0, 0], vec![mat("wall", 0.5)], backend);
        let mut cfg = planar(20.0, 0.5);
        cfg.range_noise_m = 0.02;
        let a = scan_lidar(&w, &cfg, &still(Pose::IDENTITY), Pose::IDENTITY, 7);
        let b = scan_lidar(&w, &cfg, &still(Pose::IDENTITY), Pose::IDENTITY, 7);
        let c = scan_lidar(&w, &cfg, &still(Pose::IDENTITY), Pose::IDENTITY, 8);
        let r = |s: &Scan| s.beams.iter().map(|o| o.range[0].to_bits()).collect::<Vec<_>>();
        assert_eq!(r(&a), r(&b), "{backend:?}");
        assert_ne!(r(&a), r(&c), "{backend:?}");
        // σ = 2 cm around the geometric range.
        let res: Vec<f64> = a
            .pattern
            .beams
            .iter()
            .zip(&a.beams)
            .map(|(bm, o)| o.range[0] as f64 - 10.0 / (bm.azimuth as f64).cos())
            .collect();
        let sd = (res.iter().map(|x| x * x).sum::<f64>() / res.len() as f64).sqrt();
        assert!((sd - 0.02).abs() < 0.006, "{backend:?}: σ {sd}");
    }
}

/// VLP-16: 1800 columns 0.2° apart (the head turns 0.2° per column at 10 Hz) and ranges
/// quantised to 2 mm.
#[test]
fn vlp16_pattern_and_quantisation() {
    let box_room = [wall(5.0), wall(-5.0)].concat();
    for backend in PATHS {
        let w = world(box_room.clone(), vec![0; 4], vec![mat("wall", 0.5)], backend);
        let mut cfg = LidarConfig::vlp16();
        cfg.range_noise_m = 0.0;
        let scan = scan_lidar(&w, &cfg, &still(Pose::IDENTITY), Pose::IDENTITY, 1);
        assert_eq!((scan.pattern.rings, scan.pattern.columns), (16, 1800));
        let ring0: Vec<_> = scan.pattern.beams.iter().filter(|b| b.ring == 0).collect();
        for pair in ring0.windows(2) {
            let d = (pair[1].azimuth - pair[0].azimuth).to_degrees();
            assert!((d - 0.2).abs() < 1e-3, "azimuth step {d}");
        }
        let finite = scan.beams.iter().filter(|o| o.range[0].is_finite()).count();
        assert!(finite > 10_000, "{backend:?}: {finite} returns from the walls");
        for o in scan.beams.iter().filter(|o| o.range[0].is_finite()) {
            let q = o.range[0] / 0.002;
            assert!((q - q.round()).abs() < 1e-3, "{backend:?}: range {} is not a multiple of 2 mm", o.range[0]);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The twins against the WGSL passes, and the two paths against each other, in the room
// ---------------------------------------------------------------------------------------------

/// The room (scenes/room.toml), its trajectory and the mount of its VLP-16 ("top").
fn room() -> (rangesim::config::RunConfig, rangesim::scene::Scene, Pose) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/room.toml");
    let cfg = rangesim::config::load(&path).expect("room");
    let scene = rangesim::render::load_scene(&cfg).expect("scene");
    let mount = cfg.sensors.iter().find(|s| s.name == "top").expect("the room's VLP-16").mount;
    (cfg, scene, mount)
}

/// The room's VLP-16 made to exercise every branch: 4 sub-rays over a 30 mrad footprint (step
/// edges mix surfaces), 3 layers (the 1 cm glass partition has two faces, then the wall behind
/// it), dual returns or phase ranging with two frequencies, 1 mm quantisation, range noise.
/// Scanning from t = 0.4 s, while the rig moves and turns (motion distortion). The head
/// steps `step_deg` a column (the VLP-16's own 0.2° or coarser, for a smaller scan).
fn room_vlp(ranging: Ranging, step_deg: f64) -> LidarConfig {
    let mut c = LidarConfig::vlp16();
    if let PatternSpec::Rotating { step_deg: s, .. } = &mut c.pattern {
        *s = step_deg;
    }
    c.subrays = 4;
    c.divergence_mrad = 30.0;
    c.layers = 3;
    c.range_resolution_m = 0.001;
    c.ranging = ranging;
    if ranging == Ranging::Phase {
        c.returns = Returns::Strongest;
        c.modulation_hz = 20e6;
        c.modulation2_hz = Some(17e6);
        c.phase_noise_rad = 0.01;
    } else {
        c.returns = Returns::Dual;
    }
    c
}

/// Scans the room on `w` with `cfg` from the rig's pose at 0.4 s, seed 5.
fn scan_room(w: &World, cfg: &LidarConfig, traj: &Trajectory, mount: Pose) -> Scan {
    let lidar = rangesim::sensor::lidar::Lidar::new(w.engine, cfg.clone()).expect("lidar");
    let mut ctx = frame_ctx(w, Pose::IDENTITY, traj);
    ctx.time_s = 0.4;
    ctx.frame = 4;
    ctx.mount = mount;
    ctx.seed = 5;
    lidar.scan(&ctx).expect("scan")
}

/// The lidar's twins against its WGSL passes on the same inputs, pass by pass, in the room
/// with the VLP-16 of [`room_vlp`], pulsed (dual returns through the glass) and phase shift
/// (two-frequency unwrapping). The head steps 5° so that a dispatch's differing words stay
/// within what the check keeps (4096). Tolerances, all |Δ| ≤ 1e-7 + 2e-6·|x|, and why:
/// - `rays` (rays, state): ray directions and footprint weights go through `cos`, `sin` and
///   `exp`, whose lavapipe approximations differ from the platform's by a few ULP (3 of the 4
///   footprint weights are 1–2 ULP apart, ~5% of the direction components 1 ULP).
/// - `accumulate` (rays, state, echoes): amplitudes go through `pow` and `exp`, the continued
///   origin through a multiply-add that lavapipe may fuse. The ranges are exact sums.
/// - `returns` (outs): the noise draw goes through `log` and `cos`, the phasors through
///   `cos`, `sin` and `atan2` — except where the quantisation to 1 mm rounds ranges a few ULP
///   apart to neighbouring millimetres: up to 4 words (a range and its point's x, y, z) a
///   dispatch (one such beam in the phase scan).
#[test]
fn lidar_twins_match_wgsl() {
    let (cfg, scene, mount) = room();
    let (w, check) = checked_world_of(scene);
    for ranging in [Ranging::Pulsed, Ranging::Phase] {
        let scan = scan_room(&w, &room_vlp(ranging, 5.0), &cfg.trajectory, mount);
        let seen = scan.beams.iter().filter(|o| o.count > 0).count();
        assert!(seen > scan.beams.len() / 2, "{ranging:?}: {seen} of {} beams return", scan.beams.len());
        if ranging == Ranging::Pulsed {
            let duals = scan.beams.iter().filter(|o| o.count == 2).count();
            assert!(duals > 20, "{duals} dual returns: the glass and the edges give two");
        }
    }
    assert_twins(
        check,
        &[
            ("rangesim.lidar.rays", 1e-7, 2e-6, 0),
            ("rangesim.lidar.accumulate", 1e-7, 2e-6, 0),
            ("rangesim.lidar.returns", 1e-7, 2e-6, 4),
        ],
    );
}

/// The same scans on both paths: every beam returns the same number of points at ranges equal
/// within 1 mm quantisation plus float rounding (|Δ| ≤ 1.1 mm) and intensities within 1e-4
/// relative, except where a sub-ray grazing an edge hits the other triangle or slips past it
/// (the two casts differ by a few ULP): at most 1 beam in 500.
#[test]
fn lidar_paths_agree_in_room() {
    let (cfg, scene, mount) = room();
    let worlds: Vec<World> = PATHS.iter().map(|&b| world_of(scene.clone(), b)).collect();
    for ranging in [Ranging::Pulsed, Ranging::Phase] {
        let lc = room_vlp(ranging, 0.2);
        let scans: Vec<Scan> = worlds.iter().map(|w| scan_room(w, &lc, &cfg.trajectory, mount)).collect();
        let (g, c) = (&scans[0], &scans[1]);
        let n = g.beams.len();
        let same = |a: f32, b: f32, abs: f32, rel: f32| {
            a.to_bits() == b.to_bits()
                || (a.is_nan() && b.is_nan())
                || (a - b).abs() <= abs + rel * a.abs().max(b.abs())
        };
        let differ = g
            .beams
            .iter()
            .zip(&c.beams)
            .filter(|(a, b)| {
                a.count != b.count
                    || (0..a.count as usize).any(|r| {
                        let (pa, pb) = if r == 0 { (a.p0, b.p0) } else { (a.p1, b.p1) };
                        !same(a.range[r], b.range[r], 1.1e-3, 0.0)
                            || !same(pa[3], pb[3], 0.0, 1e-4)
                            || (0..3).any(|k| !same(pa[k], pb[k], 1.1e-3, 0.0))
                    })
            })
            .count();
        assert!(differ <= n / 500, "{ranging:?}: {differ} of {n} beams differ between the paths");
        // The surfaces the returns came from: the same class and instance on both paths.
        let label = |w: &World, o: &rangesim::sensor::lidar::layout::GpuLidarOut, r: usize| w.buffers.label(o.prim[r]);
        let relabelled = g
            .beams
            .iter()
            .zip(&c.beams)
            .filter(|(a, b)| {
                (0..a.count.min(b.count) as usize).any(|r| label(&worlds[0], a, r) != label(&worlds[1], b, r))
            })
            .count();
        let labelled = g.beams.iter().filter(|o| o.count > 0 && label(&worlds[0], o, 0) != 0).count();
        assert!(labelled > n / 2, "{ranging:?}: {labelled} of {n} beams return from a labelled surface");
        assert!(relabelled <= n / 500, "{ranging:?}: {relabelled} of {n} beams differ in label between the paths");
        let points = |s: &Scan| s.points.len();
        assert!(points(g) > n / 2 && points(g).abs_diff(points(c)) <= n / 500, "{ranging:?}: point counts");
    }
}
