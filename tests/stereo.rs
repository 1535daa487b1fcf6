//! The stereo pair against geometry derived by hand: depth and its noise σ_z = z²/(f·b)·σ_d on
//! a textured wall, a plain wall (invalid when passive, valid under the dot projector), the
//! left-right check's occlusion band beside a box, a glass pane before a wall, and the two
//! paths against each other.

mod common;

use common::*;
use glam::Vec3;
use rangesim::pose::Pose;
use rangesim::scene::{Material, Scene};
use rangesim::sensor::stereo::{StereoConfig, StereoFrame};

/// A wall facing the sensor (which looks along +x) at distance `x`, 40 m square.
fn wall(x: f32) -> [[Vec3; 3]; 2] {
    quad(Vec3::new(x, 0.0, 0.0), Vec3::new(0.0, 20.0, 0.0), Vec3::new(0.0, 0.0, 20.0))
}

/// A matte material of reflectivity `rho` with procedural value noise of cell `scale_m`.
fn noisy(name: &str, rho: f32, scale_m: f32) -> Material {
    let mut m = material(name, rho);
    m.texture = rangesim::scene::texture::SurfaceTexture::Noise { scale_m, contrast: 0.5 };
    m
}

/// Clear glass: transmission `t`, a faint reflectivity.
fn glass(t: f32) -> Material {
    Material { transmission: t, ..material("glass", 0.02) }
}

/// The generic pair at a quarter of its resolution: 320 × 180, fx 228.5 px, f·b 27.4 px·m.
fn generic_small() -> StereoConfig {
    StereoConfig::generic().scaled(320, 180)
}

/// The D435 at half its resolution: 424 × 240, fx 223.4 px, f·b 11.2 px·m.
fn d435_small() -> StereoConfig {
    StereoConfig::realsense_d435().scaled(424, 240)
}

fn render(w: &World, cfg: &StereoConfig, seed: u64) -> StereoFrame {
    render_stereo(w, cfg, Pose::IDENTITY, seed)
}

/// The pixels at least `margin` from every image border.
fn interior(cfg: &StereoConfig, margin: u32) -> impl Iterator<Item = usize> + '_ {
    let (w, h) = (cfg.intrinsics.width, cfg.intrinsics.height);
    (0..w * h)
        .filter(move |i| {
            let (x, y) = (i % w, i / w);
            x >= margin && y >= margin && x + margin < w && y + margin < h
        })
        .map(|i| i as usize)
}

/// A textured wall at the depths where the true disparity is 24.25, 12.25 and 8.25 px (the same
/// sub-pixel phase, so the sub-pixel fit's bias is the same), its texture cell scaled with the
/// depth to 1.5 px: every depth then shows the matcher the same image statistics, so σ_d is the
/// same at each, and σ_z = z²/(f·b)·σ_d grows as z².
#[test]
fn textured_wall_depth_noise_grows_as_z_squared() {
    let cfg = generic_small();
    let fb = cfg.fb();
    for backend in PATHS {
        let mut sigma_d = Vec::new();
        for d_true in [24.25f64, 12.25, 8.25] {
            let z = fb / d_true;
            let scale = (1.5 * z / cfg.intrinsics.fx) as f32;
            let w = world(wall(z as f32).to_vec(), vec![0, 0], vec![noisy("wall", 0.6, scale)], backend);
            let f = render(&w, &cfg, 3);
            let px: Vec<usize> = interior(&cfg, 40).collect();
            let valid: Vec<usize> = px.iter().copied().filter(|&i| f.valid[i]).collect();
            let share = valid.len() as f64 / px.len() as f64;
            let dd: Vec<f64> = valid.iter().map(|&i| f.disparity[i] as f64 - d_true).collect();
            let dz: Vec<f64> = valid.iter().map(|&i| f.depth[i] as f64 - z).collect();
            let (s_d, s_z) = (std_dev(&dd), std_dev(&dz));
            let predicted = cfg.sigma_depth(z, s_d);
            eprintln!(
                "{backend:?} z {z:.3} m (d {d_true} px): {:.1}% valid, disparity bias {:+.4} px, σ_d {s_d:.4} px, \
                 σ_z {:.2} mm vs z²/(f·b)·σ_d {:.2} mm",
                100.0 * share,
                mean(&dd),
                1e3 * s_z,
                1e3 * predicted
            );
            assert!(share > 0.95, "{backend:?} z {z}: {:.1}% valid", 100.0 * share);
            assert!(mean(&dd).abs() < 0.1, "{backend:?} z {z}: disparity bias {}", mean(&dd));
            assert!(s_d > 0.01 && s_d < 0.3, "{backend:?} z {z}: σ_d {s_d} px");
            assert!((s_z / predicted - 1.0).abs() < 0.05, "{backend:?} z {z}: σ_z {s_z} vs {predicted}");
            sigma_d.push(s_d);
        }
        let (lo, hi) = sigma_d.iter().fold((f64::MAX, 0.0f64), |(lo, hi), &s| (lo.min(s), hi.max(s)));
        assert!(hi / lo < 1.25, "{backend:?}: σ_d differs between depths: {sigma_d:?}");
    }
}

/// A plain wall has no texture: a passive pair finds nothing to match (every window's
/// correlation is noise, under `ncc_min`, or its texture under `texture_min`).
#[test]
fn plain_wall_is_invalid_without_the_projector() {
    let mut cfg = d435_small();
    cfg.projector = false;
    for backend in PATHS {
        let w = world(wall(1.0).to_vec(), vec![0, 0], vec![material("wall", 0.8)], backend);
        let f = render(&w, &cfg, 1);
        let valid = f.valid.iter().filter(|v| **v).count();
        eprintln!("{backend:?}: {valid} of {} pixels valid on a plain wall", f.valid.len());
        assert!(valid * 1000 < f.valid.len(), "{backend:?}: {valid} valid pixels on a plain wall");
    }
}

/// The same wall under the D435's dot projector: the dots are the texture, and the depth is
/// the wall's within the 1/16 px disparity step (z²/(f·b)/16 = 5.6 mm at 1 m).
#[test]
fn plain_wall_is_valid_under_the_projector() {
    let cfg = d435_small();
    assert!(cfg.projector, "the D435 preset has its projector on");
    for backend in PATHS {
        let w = world(wall(1.0).to_vec(), vec![0, 0], vec![material("wall", 0.8)], backend);
        let f = render(&w, &cfg, 1);
        let px: Vec<usize> = interior(&cfg, 40).collect();
        let valid: Vec<usize> = px.iter().copied().filter(|&i| f.valid[i]).collect();
        let share = valid.len() as f64 / px.len() as f64;
        let dz: Vec<f64> = valid.iter().map(|&i| f.depth[i] as f64 - 1.0).collect();
        eprintln!(
            "{backend:?}: {:.1}% valid, mean error {:+.2} mm, σ_z {:.2} mm",
            100.0 * share,
            1e3 * mean(&dz),
            1e3 * std_dev(&dz)
        );
        assert!(share > 0.9, "{backend:?}: {:.1}% valid under the projector", 100.0 * share);
        assert!(mean(&dz).abs() < 0.01, "{backend:?}: mean depth error {} m", mean(&dz));
    }
}

/// A box face at 1 m before a textured wall at 2 m. The right camera sits to the image right, so
/// the wall just left of the box is hidden from it behind the box: a band f·b·(1/1 − 1/2) =
/// 13.7 px wide. With the correlation thresholds at their defaults the band's windows match
/// nothing well and are rejected anyway; with them off (every pixel takes its best match, right
/// or wrong) only the left-right check rejects the band. Right of the box there is no band.
#[test]
fn left_right_check_rejects_the_occluded_band() {
    let cfg = generic_small();
    let band = cfg.fb() * (1.0 - 0.5);
    for backend in PATHS {
        // The face spans optical x −0.15..0.15 m at 1 m: columns 160 ∓ 34.3.
        let face = quad(Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 0.15, 0.0), Vec3::new(0.0, 0.0, 0.3));
        let tris = [face, wall(2.0)].concat();
        let scale = (1.5 / cfg.intrinsics.fx) as f32;
        let w = world(tris, vec![0, 0, 1, 1], vec![noisy("box", 0.6, scale), noisy("wall", 0.6, 2.0 * scale)], backend);
        let run = |lr_max: f64, thresholds: bool| {
            let mut c = cfg.clone();
            c.lr_max_px = lr_max;
            if !thresholds {
                (c.ncc_min, c.ncc_margin, c.texture_min) = (-1.0, 0.0, 0.0);
            }
            render(&w, &c, 5)
        };
        let (f, checked, unchecked) = (run(1.0, true), run(1.0, false), run(1e3, false));
        let left_edge = (160.0 - cfg.intrinsics.fx * 0.15).round() as usize;
        let right_edge = (160.0 + cfg.intrinsics.fx * 0.15).round() as usize;
        let rows = 70..110usize;
        let count = |frame: &StereoFrame, cols: std::ops::Range<usize>, valid: bool| {
            rows.clone()
                .flat_map(|y| cols.clone().map(move |x| y * 320 + x))
                .filter(|&i| frame.valid[i] == valid)
                .count()
        };
        let band_cols = left_edge - band.floor() as usize + 1..left_edge - 1;
        let band_px = band_cols.len() * rows.len();
        let rejected = count(&f, band_cols.clone(), false);
        let rejected_by_check = count(&checked, band_cols.clone(), false);
        let rejected_unchecked = count(&unchecked, band_cols.clone(), false);
        let beyond = right_edge + 6..right_edge + 26;
        let beyond_px = beyond.len() * rows.len();
        let valid_beyond = count(&f, beyond.clone(), true);
        let valid_beyond_checked = count(&checked, beyond.clone(), true);
        eprintln!(
            "{backend:?}: band {band:.1} px, {band_px} pixels: {rejected} rejected by default, \
             {rejected_by_check} by the check alone, {rejected_unchecked} with neither; right of the box \
             {valid_beyond} and {valid_beyond_checked} of {beyond_px} valid",
        );
        assert!(rejected as f64 >= 0.9 * band_px as f64, "{backend:?}: {rejected} of {band_px} rejected");
        assert!(rejected_by_check as f64 >= 0.9 * band_px as f64, "{backend:?}: the check rejects {rejected_by_check}");
        // Without either only a best match at the end of the search range is rejected.
        assert!(rejected_unchecked * 4 < band_px, "{backend:?}: {rejected_unchecked} rejected without any check");
        assert!(valid_beyond as f64 >= 0.9 * beyond_px as f64, "{backend:?}: right of the box");
        assert!(valid_beyond_checked as f64 >= 0.9 * beyond_px as f64, "{backend:?}: right of the box, check alone");
    }
}

/// A glass pane (T = 0.9) at 1.5 m before a textured wall at 2.5 m, filling the view. Near-IR
/// and visible light pass the pane: the pair reads the wall, and the image is T times as bright
/// as without the pane (passive: the ambient light crosses the pane once, toward the camera).
/// With `layers = 1` the rays stop at the plain pane, which is textureless: nothing is valid.
#[test]
fn passive_pair_sees_through_glass() {
    let cfg = generic_small();
    let scale = (1.5 * 2.5 / cfg.intrinsics.fx) as f32;
    for backend in PATHS {
        let pane = quad(Vec3::new(1.5, 0.0, 0.0), Vec3::new(0.0, 10.0, 0.0), Vec3::new(0.0, 0.0, 10.0));
        let with =
            world([pane, wall(2.5)].concat(), vec![0, 0, 1, 1], vec![glass(0.9), noisy("wall", 0.6, scale)], backend);
        let without = world(wall(2.5).to_vec(), vec![0, 0], vec![noisy("wall", 0.6, scale)], backend);
        let f = render(&with, &cfg, 2);
        let clear = render(&without, &cfg, 2);
        let px: Vec<usize> = interior(&cfg, 40).collect();
        let depths: Vec<f64> = px.iter().filter(|&&i| f.valid[i]).map(|&i| f.depth[i] as f64).collect();
        let share = depths.len() as f64 / px.len() as f64;
        let on_wall = depths.iter().filter(|&&z| (z - 2.5).abs() < 0.05).count() as f64 / depths.len() as f64;
        let bright = |fr: &StereoFrame| mean(&px.iter().map(|&i| fr.left[i] as f64).collect::<Vec<_>>());
        let ratio = bright(&f) / bright(&clear);
        eprintln!(
            "{backend:?}: {:.1}% valid, {:.2}% of them on the wall, brightness ratio {ratio:.4}",
            100.0 * share,
            100.0 * on_wall
        );
        assert!(share > 0.9, "{backend:?}: {:.1}% valid behind the pane", 100.0 * share);
        assert!(on_wall > 0.99, "{backend:?}: {:.2}% read the wall", 100.0 * on_wall);
        // The pane's own ambient reflection (0.5 × 0.02) is not added: the ratio is T.
        assert!((ratio - 0.9).abs() < 0.01, "{backend:?}: brightness ratio {ratio}");
        let mut one = cfg.clone();
        one.layers = 1;
        let stopped = render(&with, &one, 2);
        let valid = px.iter().filter(|&&i| stopped.valid[i]).count();
        eprintln!("{backend:?}: {valid} of {} valid with layers = 1", px.len());
        assert!(valid * 100 < px.len(), "{backend:?}: {valid} valid with layers = 1");
    }
}

/// The D435 before the same pane, its projector the only light (ambient 0): the dots cross the
/// pane out and back, so the image behind it is T² = 0.81 of the bare wall's, and the depth is
/// the wall's.
#[test]
fn active_pair_sees_through_glass_at_t_squared() {
    let mut cfg = d435_small();
    cfg.ambient = 0.0;
    cfg.read_noise = 0.0;
    cfg.shot_k = 0.0;
    for backend in PATHS {
        let pane = quad(Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 10.0, 0.0), Vec3::new(0.0, 0.0, 10.0));
        let with =
            world([pane, wall(2.0)].concat(), vec![0, 0, 1, 1], vec![glass(0.9), material("wall", 0.8)], backend);
        let without = world(wall(2.0).to_vec(), vec![0, 0], vec![material("wall", 0.8)], backend);
        let f = render(&with, &cfg, 4);
        let clear = render(&without, &cfg, 4);
        let px: Vec<usize> = interior(&cfg, 40).collect();
        let sum = |fr: &StereoFrame| px.iter().map(|&i| fr.left[i] as f64).sum::<f64>();
        let ratio = sum(&f) / sum(&clear);
        let depths: Vec<f64> = px.iter().filter(|&&i| f.valid[i]).map(|&i| f.depth[i] as f64).collect();
        let on_wall = depths.iter().filter(|&&z| (z - 2.0).abs() < 0.1).count();
        eprintln!("{backend:?}: image ratio {ratio:.4} (T² 0.81), {} valid, {on_wall} on the wall", depths.len());
        assert!((ratio - 0.81).abs() < 0.005, "{backend:?}: image ratio {ratio}");
        assert!(depths.len() as f64 > 0.8 * px.len() as f64, "{backend:?}: {} valid", depths.len());
        assert!(on_wall as f64 > 0.99 * depths.len() as f64, "{backend:?}: {on_wall} of {} on the wall", depths.len());
    }
}

/// The same frame on both paths: every pass in WGSL against its Rust twin on the same inputs,
/// in a scene with a textured wall, a box and a glass pane, under the projector.
#[test]
fn twins_agree() {
    let mut cfg = d435_small().scaled(212, 120);
    cfg.ambient = 0.3;
    let scale = (1.5 * 2.0 / cfg.intrinsics.fx) as f32;
    let face = quad(Vec3::new(1.2, 0.1, 0.0), Vec3::new(0.0, 0.2, 0.0), Vec3::new(0.0, 0.0, 0.2));
    let pane = quad(Vec3::new(0.8, -0.6, 0.0), Vec3::new(0.0, 0.5, 0.0), Vec3::new(0.0, 0.0, 1.0));
    let tris = [face, pane, wall(2.0)].concat();
    let scene = Scene {
        triangles: tris,
        material: vec![0, 0, 1, 1, 2, 2],
        object: vec![0, 0, 1, 1, 2, 2],
        materials: vec![material("box", 0.7), glass(0.9), noisy("wall", 0.6, scale)],
        ..Scene::default()
    };
    let (w, check) = checked_world_of(scene);
    let f = render(&w, &cfg, 7);
    report_twins(check);
    let valid = f.valid.iter().filter(|v| **v).count();
    assert!(valid > f.valid.len() / 2, "{valid} valid pixels");
    assert_twins(check, TWIN_TOLERANCES);
}

/// Per pass: (label, abs, rel, outlier words per dispatch). Each twin runs on the WGSL pass's
/// own inputs, so differences do not carry from pass to pass; the images differ by the float
/// rounding of the noise (the platform's log and cos against Rust's).
const TWIN_TOLERANCES: &[(&str, f32, f32, usize)] = &[
    ("rangesim.stereo.rays", 0.0, 0.0, 0),
    ("rangesim.projector.camera_layer", 0.0, 0.0, 0),
    ("rangesim.projector.shadow_rays", 0.0, 0.0, 0),
    ("rangesim.projector.shadow_layer", 0.0, 0.0, 0),
    ("rangesim.stereo.image", 1e-7, 1e-6, 0),
    ("rangesim.block_match.norms", 0.0, 0.0, 0),
    ("rangesim.block_match.correlate", 0.0, 0.0, 0),
    ("rangesim.block_match.match", 0.0, 0.0, 0),
    ("rangesim.stereo.lr_check", 0.0, 0.0, 0),
];

/// The presets' geometry: the D435's fx from its 87° field of view, f·b, and the disparity range
/// the depth range asks for.
#[test]
fn presets_have_the_datasheet_geometry() {
    let d = StereoConfig::realsense_d435();
    assert_eq!((d.intrinsics.width, d.intrinsics.height, d.baseline_m), (848, 480, 0.05));
    assert!(
        (d.intrinsics.fx - 424.0 / (43.5f64).to_radians().tan()).abs() < 1e-9 && (d.intrinsics.fx - 446.8).abs() < 0.1
    );
    assert!((d.fb() - 22.34).abs() < 0.01, "f·b {}", d.fb());
    // 0.2 m → 111.7 px, rounded up and 2 px wider; 10 m → 2.2 px, down and 2 px lower.
    assert_eq!((d.disparity_min_px, d.disparity_max_px), (0, 114));
    let g = StereoConfig::generic();
    assert_eq!((g.intrinsics.width, g.intrinsics.height, g.baseline_m, g.projector), (1280, 720, 0.12, false));
    assert!((g.intrinsics.fx - 914.0).abs() < 0.05, "fx {}", g.intrinsics.fx);
    assert_eq!((g.disparity_min_px, g.disparity_max_px), (3, 222));
    // The depth noise of a 0.1 px disparity error at 2 m: 4/(f·b)·0.1.
    assert!((d.sigma_depth(2.0, 0.1) - 4.0 / d.fb() * 0.1).abs() < 1e-12);
}

/// Bad input: each names the file, the key and what is allowed.
#[test]
fn bad_stereo_parameters() {
    let cases = [
        ("preset = \"zed\"", "sensor[0].preset", "generic, realsense_d435"),
        ("baseline_m = 0", "sensor[0].baseline_m", "> 0 and ≤ 10"),
        ("window = 8", "sensor[0].window", "odd size from 3 to 31"),
        ("min_depth_m = 0.1", "sensor[0].disparity_max_px", "wider than 256"),
        ("disparity_min_px = -4", "sensor[0].disparity_min_px", "below 0"),
        ("disparity_min_px = 10\ndisparity_max_px = 10", "sensor[0].disparity_max_px", "empty"),
        ("width = 160\nheight = 90\ndisparity_max_px = 200", "sensor[0].disparity_max_px", "narrower than the image"),
        ("min_depth_m = 3\nmax_depth_m = 2", "sensor[0].max_depth_m", "min_depth_m"),
        ("layers = 0", "sensor[0].layers", "1 to 3"),
        ("projector = 1", "sensor[0].projector", "bool"),
        ("texture_min = -1", "sensor[0].texture_min", "0 to"),
        ("fx = 500\nhfov_deg = 60", "sensor[0].fx", "not both"),
    ];
    assert_bad_sensor_keys("stereo", &cases);
}
