//! Light striper: over `scenes/step_and_hole.toml` the profile's heights on the floor (0), the
//! 10 cm step (+0.1 m) and in the 10 cm pit (−0.1 m) match the geometry, and the stripe row of
//! each column is where the camera sees the light plane meet that surface; over
//! `scenes/box_and_pit.toml` three red stripes give the verdict the geometry says; a grid's
//! crossings lie where three planes meet; a red line on a red wall scores the contrast its
//! albedo gives; both paths agree, pass by pass; bad patterns are refused.

mod common;

use common::*;
use glam::DVec3;
use rangesim::sensor::light_striper::verdict::{Class, Verdict};
use rangesim::sensor::light_striper::{LightStriper, LightStriperConfig, Pattern, StripeFrame};

#[test]
fn profile_of_floor_step_and_hole() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/step_and_hole.toml");
    let cfg = rangesim::config::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let spec = &cfg.sensors[0];
    let pose = spec.mount;
    let mut striper = LightStriperConfig::default();
    striper.baseline_m = 0.1;
    striper.stripe_pitch_deg = 20.0;
    for backend in PATHS {
        let w = world_of(rangesim::render::load_scene(&cfg).expect("scene"), backend);
        let ls = LightStriper::new(w.engine, striper.clone()).expect("striper");
        let traj = rangesim::pose::Trajectory::default();
        let f = ls.render(&frame_ctx(&w, pose, &traj)).expect("render");
        let (mut floor, mut step, mut pit) = (0, 0, 0);
        let n_world = pose.rotation * striper.plane_normal_body();
        let projector = pose.transform_point(DVec3::new(0.0, 0.0, 0.1));
        for (c, p) in f.profile.iter().enumerate() {
            if !p.seen() {
                continue;
            }
            let world = pose.transform_point(DVec3::new(p.point[0] as f64, p.point[1] as f64, p.point[2] as f64));
            // The point lies on the light plane by construction; its height tells the surface.
            assert!((n_world.dot(world - projector)).abs() < 1e-4, "column {c}: off the light plane");
            let y = world.y;
            let expect = if (-0.33..-0.17).contains(&y) {
                step += 1;
                0.1
            } else if (0.17..0.33).contains(&y) {
                pit += 1;
                -0.1
            } else if y.abs() > 0.4 {
                floor += 1;
                0.0
            } else {
                continue;
            };
            assert!(
                (world.z - expect).abs() < 0.005,
                "{backend:?} column {c}: height {} vs {expect} at y {y}",
                world.z
            );
            // The row where that surface meets the plane, seen by the camera: project the
            // intersection of the plane, the surface z = expect and the column's vertical plane.
            let cam = pose.translation;
            let fx = striper.intrinsics.fx;
            let xo = (c as f64 + 0.5 - striper.intrinsics.width as f64 / 2.0) / fx;
            // The point on the light plane, on the surface z = expect, in this column's
            // vertical plane through the camera centre: three linear equations.
            let axis = |v: DVec3| pose.rotation * v;
            let (ax, ay, az) = (axis(DVec3::NEG_Y), axis(DVec3::NEG_Z), axis(DVec3::X));
            let col_normal = ay.cross(ax * xo + az);
            let m = glam::DMat3::from_cols(n_world, DVec3::Z, col_normal).transpose();
            let rhs = DVec3::new(n_world.dot(projector), expect, col_normal.dot(cam));
            let q = m.inverse() * rhs - cam;
            let s_opt = q.dot(ay) / q.dot(az);
            let row = s_opt * fx + striper.intrinsics.height as f64 / 2.0;
            assert!((p.pixel[1] as f64 - row).abs() < 1.0, "{backend:?} column {c}: row {} vs {row}", p.pixel[1]);
        }
        assert!(floor > 100 && step > 10 && pit > 5, "{backend:?}: floor {floor}, step {step}, pit {pit} columns");
    }
}

/// The step-and-hole scene, its striper's pose and a striper configured as the scene's.
fn step_and_hole() -> (rangesim::scene::Scene, rangesim::pose::Pose, LightStriperConfig) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/step_and_hole.toml");
    let cfg = rangesim::config::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let pose = cfg.trajectory.pose_at(0.0).compose(&cfg.sensors[0].mount);
    let mut striper = LightStriperConfig::default();
    striper.baseline_m = 0.1;
    striper.stripe_pitch_deg = 20.0;
    (rangesim::render::load_scene(&cfg).expect("scene"), pose, striper)
}

fn render(w: &World, pose: rangesim::pose::Pose, striper: &LightStriperConfig) -> StripeFrame {
    judged(w, pose, striper).0
}

/// A frame of `striper` at `pose` (seed 1) and its verdict.
fn judged(w: &World, pose: rangesim::pose::Pose, striper: &LightStriperConfig) -> (StripeFrame, Verdict) {
    let ls = LightStriper::new(w.engine, striper.clone()).expect("striper");
    let traj = rangesim::pose::Trajectory::default();
    let mut ctx = frame_ctx(w, pose, &traj);
    ctx.seed = 1;
    let f = ls.render(&ctx).expect("render");
    let v = ls.judge(&f, &pose, 1).expect("verdict");
    (f, v)
}

/// `scenes/box_and_pit.toml`, its striper's pose and a striper configured as the scene's (the
/// scene's parsed keys are checked to be these).
fn box_and_pit() -> (rangesim::scene::Scene, rangesim::pose::Pose, LightStriperConfig) {
    use rangesim::sensor::plugin::SensorConfig;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/box_and_pit.toml");
    let cfg = rangesim::config::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let pose = cfg.trajectory.pose_at(0.0).compose(&cfg.sensors[0].mount);
    let striper = LightStriperConfig {
        intrinsics: rangesim::product::Intrinsics::from_hfov(320, 240, 70.0),
        baseline_m: 0.1,
        pattern: Pattern::Lines,
        stripes: 3,
        stripe_pitch_deg: 16.0,
        stripe_spacing_deg: 7.0,
        depth_m: [0.6, 2.0],
        color: Some([1.0, 0.0, 0.0]),
        ambient: 0.2,
        ..LightStriperConfig::default()
    };
    assert_eq!(cfg.sensors[0].config.keys(), striper.keys(), "the test's striper is the scene's");
    (rangesim::render::load_scene(&cfg).expect("scene"), pose, striper)
}

/// The passes whose twins are exact: the shader's arithmetic, or a scan given the same image.
const EXACT: [(&str, f32, f32, usize); 5] = [
    ("rangesim.light_striper.rays", 0.0, 0.0, 0),
    ("rangesim.projector.camera_layer", 0.0, 0.0, 0),
    ("rangesim.projector.shadow_rays", 0.0, 0.0, 0),
    ("rangesim.projector.shadow_layer", 0.0, 0.0, 0),
    ("rangesim.light_striper.extract", 0.0, 0.0, 0),
];

/// Every light-striper pass against its twin on `scenes/step_and_hole.toml`. The rays and
/// shadow rays are the shader's arithmetic: exact. The image goes through `exp` and the noise
/// draw's `log` and `cos`, which lavapipe and Rust's libm round a few ULP apart (≤ 6e-8 on
/// values up to ~1; allowed 1e-7 + 1e-6·|x|). The
/// extraction (a scan in the band, a centroid, the ray–plane intersection) is exact.
#[test]
fn light_striper_twins_match_wgsl() {
    let (scene, pose, striper) = step_and_hole();
    let (w, check) = checked_world_of(scene);
    let f = render(&w, pose, &striper);
    assert!(f.profile.iter().filter(|p| p.seen()).count() > 200, "the stripe is seen");
    report_twins(check);
    assert_twins(check, &[EXACT.as_slice(), &[("rangesim.light_striper.image", 1e-7, 1e-6, 0)]].concat());
}

/// The same pass by pass for a red grid of three stripes and three crossing sheets over
/// `scenes/box_and_pit.toml`: the RGB image a few ULP apart as the monochrome one is, and its
/// colour score, which divides the channels' sum by Σc + ε (ε = 9 σ_read = 0.027), so an
/// absolute 1e-7 becomes up to 4e-6 (allowed 1e-5); the extraction and the crossings exact
/// given the same image.
#[test]
fn light_striper_grid_twins_match_wgsl() {
    let (scene, pose, mut striper) = box_and_pit();
    striper.pattern = Pattern::Grid;
    striper.columns = 3;
    striper.check_sheets().expect("a valid grid");
    let (w, check) = checked_world_of(scene);
    let f = render(&w, pose, &striper);
    assert!(f.crossings.iter().filter(|p| p.seen()).count() >= 6, "crossings are found");
    report_twins(check);
    let cross = ("rangesim.light_striper.cross", 0.0, 0.0, 0);
    assert_twins(check, &[EXACT.as_slice(), &[("rangesim.light_striper.image", 1e-5, 1e-5, 0), cross]].concat());
}

/// Both paths give the same frame: the same columns have a stripe, and the image, the points,
/// rows and peaks agree to float rounding. The two casts (WGSL and native) differ by a few ULP
/// in t, and the image and the centroid inherit that: measured ≤ 7.2e-6 in the image, 5.3e-6 m
/// in the points, 6.1e-5 px in the rows; allowed 2e-5, 2e-5 m and 2e-4 px.
#[test]
fn light_striper_paths_agree() {
    let (scene, pose, striper) = step_and_hole();
    let frames: Vec<_> = PATHS.iter().map(|&b| render(&world_of(scene.clone(), b), pose, &striper)).collect();
    let (g, c) = (&frames[0], &frames[1]);
    let worst_image = g.image.iter().zip(&c.image).map(|(a, b)| (a[0] - b[0]).abs()).fold(0f32, f32::max);
    assert!(worst_image <= 2e-5, "image differs by {worst_image}");
    for (col, (a, b)) in g.profile.iter().zip(&c.profile).enumerate() {
        assert_eq!(a.seen(), b.seen(), "column {col}: stripe on one path only");
        assert!((a.pixel[2] - b.pixel[2]).abs() <= 2e-5, "column {col}: contrast {} vs {}", a.pixel[2], b.pixel[2]);
        if a.seen() {
            for k in 0..4 {
                assert!((a.point[k] - b.point[k]).abs() <= 2e-5, "column {col}: point {:?} vs {:?}", a.point, b.point);
            }
            assert!((a.pixel[1] - b.pixel[1]).abs() <= 2e-4, "column {col}: row {} vs {}", a.pixel[1], b.pixel[1]);
        }
    }
}

/// A floor (ρ = 0.8) and, 0.7 m ahead of the striper of `scenes/step_and_hole.toml` (camera
/// at 0.8 m pitched 20° down, projector 10 cm above it, light plane 40° below the horizon), a
/// vertical glass pane (T = 0.9, ρ = 0.08) across the whole view. The light plane meets the
/// floor 1.10 m ahead and the pane at 0.335 m height; both the sheet and the camera's view of
/// the floor pass the pane. With the default layers every column's stripe lies on the floor
/// (height within 5 mm of 0) and its contrast over the background is T² = 0.81 of the bare
/// floor's (averaged over the columns, within 3 %); with `layers = 1` the sheet stops at the
/// pane: the stripe, where bright enough, is at the pane's 0.335 m.
#[test]
fn stripe_seen_through_a_glass_pane() {
    let pose = rangesim::pose::Pose::from_rpy([0.0, 0.0, 0.8], [0.0, 20f64.to_radians(), 0.0]);
    let mut striper = LightStriperConfig::default();
    striper.baseline_m = 0.1;
    striper.stripe_pitch_deg = 20.0;
    let floor = quad(glam::Vec3::ZERO, glam::Vec3::new(5.0, 0.0, 0.0), glam::Vec3::new(0.0, 5.0, 0.0));
    let pane = quad(glam::Vec3::new(0.7, 0.0, 1.0), glam::Vec3::new(0.0, 3.0, 0.0), glam::Vec3::new(0.0, 0.0, 1.0));
    let glass = rangesim::scene::Material { transmission: 0.9, ..material("glass", 0.08) };
    let heights = |f: &rangesim::sensor::light_striper::StripeFrame| -> Vec<(f64, f64)> {
        f.profile
            .iter()
            .filter(|p| p.seen())
            .map(|p| {
                let w = pose.transform_point(DVec3::new(p.point[0] as f64, p.point[1] as f64, p.point[2] as f64));
                (w.z, p.pixel[2] as f64)
            })
            .collect()
    };
    for backend in PATHS {
        let bare = world(floor.to_vec(), vec![0, 0], vec![material("floor", 0.8)], backend);
        let glazed =
            world([floor, pane].concat(), vec![0, 0, 1, 1], vec![material("floor", 0.8), glass.clone()], backend);
        let (b, g) = (heights(&render(&bare, pose, &striper)), heights(&render(&glazed, pose, &striper)));
        let worst = g.iter().map(|p| p.0.abs()).fold(0.0, f64::max);
        let peak = |v: &[(f64, f64)]| v.iter().map(|p| p.1).sum::<f64>() / v.len() as f64;
        let ratio = peak(&g) / peak(&b);
        eprintln!(
            "{backend:?}: {} columns through the pane (bare {}), worst height {worst:.4} m, peak ratio {ratio:.4}",
            g.len(),
            b.len()
        );
        assert!(
            g.len() == striper.intrinsics.width as usize && b.len() == g.len(),
            "{backend:?}: {} and {} columns",
            g.len(),
            b.len()
        );
        assert!(worst < 0.005, "{backend:?}: a stripe point {worst} m off the floor");
        assert!((ratio / 0.81 - 1.0).abs() < 0.03, "{backend:?}: peak ratio {ratio} vs T² = 0.81");
        let mut first = striper.clone();
        first.layers = 1;
        let on_pane = heights(&render(&glazed, pose, &first));
        eprintln!(
            "{backend:?} layers = 1: {} columns, heights {:?}",
            on_pane.len(),
            on_pane.iter().take(3).collect::<Vec<_>>()
        );
        assert!(
            on_pane.len() > g.len() / 2,
            "{backend:?} layers = 1: the stripe on the pane in {} columns",
            on_pane.len()
        );
        assert!(on_pane.iter().all(|p| (p.0 - 0.335).abs() < 0.01), "{backend:?} layers = 1: not on the pane");
    }
}

/// `layers` outside 1..3 is refused, naming the file, the key and the allowed range.
#[test]
fn bad_light_striper_layers() {
    assert_bad_sensor_keys(
        "light_striper",
        &[("layers = 0", "sensor[0].layers", "1 to 3"), ("layers = 4", "sensor[0].layers", "1 to 3")],
    );
}

/// The lecture's three pictures in one frame, on both paths: three red stripes over a floor
/// (ρ 0.7) with a 10 cm box at y 0.10..0.35 m and a 20 cm-deep pit at y −0.50..−0.10 m
/// (`scenes/box_and_pit.toml`, the camera 0.8 m up and tipped 30° down, so the body y is the
/// world's). The floor fitted by RANSAC is the true one (normal within 0.5°, 0.8 m below the
/// camera within 5 mm). Every stripe reads, left to right in the image: flat, an obstacle of
/// height 0.10 ± 0.01 m spanning the box's y within 2 cm, flat, the pit as `hole` (with any
/// `gap` where its near edge hides the pit's floor) spanning the pit within 2 cm, flat; each
/// flat segment within 1 cm of the floor.
#[test]
fn box_and_pit_verdict() {
    let (scene, pose, striper) = box_and_pit();
    for backend in PATHS {
        let (_, v) = judged(&world_of(scene.clone(), backend), pose, &striper);
        let floor = v.floor.expect("a floor plane");
        let true_normal = pose.rotation.inverse() * DVec3::Z;
        let tilt = floor.normal.angle_between(true_normal).to_degrees();
        assert!(tilt < 0.5 && (floor.offset_m + 0.8).abs() < 0.005, "{backend:?}: floor {floor:?}");
        for k in 0..3u32 {
            let segs: Vec<_> = v.segments.iter().filter(|s| s.stripe == k).collect();
            let text: Vec<String> = segs
                .iter()
                .map(|s| format!("{} {:.3}..{:.3} h {:.3}", s.class.name(), s.y_min_m, s.y_max_m, s.height_m))
                .collect();
            eprintln!("{backend:?} stripe {k}: {}", text.join(" | "));
            let classes: Vec<Class> = segs.iter().map(|s| s.class).collect();
            let pit: Vec<_> = segs.iter().filter(|s| matches!(s.class, Class::Hole | Class::Gap)).collect();
            let box_: Vec<_> = segs.iter().filter(|s| s.class == Class::Obstacle).collect();
            assert_eq!(box_.len(), 1, "{backend:?} stripe {k}: one obstacle, got {classes:?}");
            let b = box_[0];
            assert!((b.height_m - 0.10).abs() <= 0.01, "{backend:?} stripe {k}: box height {}", b.height_m);
            assert!(
                (b.y_min_m - 0.10).abs() <= 0.02 && (b.y_max_m - 0.35).abs() <= 0.02,
                "{backend:?} stripe {k}: box at {}..{}",
                b.y_min_m,
                b.y_max_m
            );
            assert!(pit.iter().any(|s| s.class == Class::Hole), "{backend:?} stripe {k}: no hole in {classes:?}");
            let (lo, hi) = pit
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), s| (lo.min(s.y_min_m), hi.max(s.y_max_m)));
            assert!(
                (lo + 0.50).abs() <= 0.02 && (hi + 0.10).abs() <= 0.02,
                "{backend:?} stripe {k}: pit at {lo}..{hi}"
            );
            for s in pit.iter().filter(|s| s.class == Class::Hole) {
                assert!(s.height_m < -0.1, "{backend:?} stripe {k}: hole at {} m", s.height_m);
            }
            let order: Vec<Class> =
                classes.iter().map(|c| if *c == Class::Gap { Class::Hole } else { *c }).fold(Vec::new(), |mut o, c| {
                    if o.last() != Some(&c) {
                        o.push(c);
                    }
                    o
                });
            assert_eq!(
                order,
                [Class::Flat, Class::Obstacle, Class::Flat, Class::Hole, Class::Flat],
                "{backend:?} stripe {k}: {classes:?}"
            );
            for s in segs.iter().filter(|s| s.class == Class::Flat) {
                assert!(s.height_m.abs() < 0.01, "{backend:?} stripe {k}: flat at {} m", s.height_m);
            }
        }
    }
}

/// A grid of three stripes and three crossing sheets on a flat floor (the box-and-pit striper
/// 0.8 m above a bare floor): every one of the nine crossings is found, and its 3-D point is
/// within 1 cm of the floor and within 1 cm of the point where the floor, the stripe's plane and
/// the crossing sheet's plane meet (three planes, one point).
#[test]
fn grid_crossings_on_a_flat_floor() {
    let (_, pose, mut striper) = box_and_pit();
    striper.pattern = Pattern::Grid;
    striper.columns = 3;
    striper.column_spacing_deg = 12.0;
    striper.check_sheets().expect("a valid grid");
    let floor = quad(glam::Vec3::new(-1.0, -3.0, 0.0), glam::Vec3::new(6.0, 0.0, 0.0), glam::Vec3::new(0.0, 6.0, 0.0));
    let normals = striper.sheet_normals_body();
    let projector = pose.transform_point(DVec3::new(0.0, 0.0, striper.baseline_m));
    for backend in PATHS {
        let w = world(floor.to_vec(), vec![0, 0], vec![material("floor", 0.7)], backend);
        let (f, _) = judged(&w, pose, &striper);
        for (i, p) in f.crossings.iter().enumerate() {
            let (k, j) = (i / 3, 3 + i % 3);
            assert!(p.seen(), "{backend:?}: crossing of stripe {k} and column {} not found", j - 3);
            let at = pose.transform_point(DVec3::new(p.point[0] as f64, p.point[1] as f64, p.point[2] as f64));
            let (nk, nj) = (pose.rotation * normals[k], pose.rotation * normals[j]);
            let m = glam::DMat3::from_cols(nk, nj, DVec3::Z).transpose();
            let truth = m.inverse() * DVec3::new(nk.dot(projector), nj.dot(projector), 0.0);
            eprintln!("{backend:?} crossing {k},{}: {at:.4} (truth {truth:.4})", j - 3);
            assert!(at.z.abs() < 0.01, "{backend:?}: crossing {k},{} {} m off the floor", j - 3, at.z);
            assert!(at.distance(truth) < 0.01, "{backend:?}: crossing {k},{} at {at} vs {truth}", j - 3);
        }
    }
}

/// A red line (650 nm, `color = [1, 0, 0]`) across a wall 1 m ahead, white (albedo 0.8 in each
/// channel) or red (0.8, 0.1, 0.1), under white ambient light A = 0.3. The colour score of a
/// pixel c = ρ ∘ (A + l S) (S the sheet's light there) is (c_r − (c_g + c_b)/2) / (Σc + ε): on
/// the white wall the background scores 0 and the stripe's peak stands C_w = 0.8 S / (0.8 (3A +
/// S) + ε) above it; on the red wall the background already scores (0.8 − 0.1) A / (A + ε) and
/// the peak stands C_r = (0.8 (A + S) − 0.1 A) / (0.8 (A + S) + 0.2 A + ε) − that above it. With
/// S measured per column from the white wall's contrast, the red wall's contrast is C_r within
/// 5 % on average (measured 0.125 against 0.124 predicted, white's 0.199), so with a threshold
/// between the two (0.16) the red line is found in far fewer columns (measured 0 against 315).
#[test]
fn red_line_on_a_red_wall_is_found_less_often() {
    let pose = rangesim::pose::Pose::from_rpy([0.0, 0.0, 0.5], [0.0, 0.0, 0.0]);
    let striper = LightStriperConfig {
        stripe_pitch_deg: 8.0,
        color: Some([1.0, 0.0, 0.0]),
        ambient: 0.3,
        gain: 0.3,
        read_noise: 0.002,
        threshold: 0.16,
        depth_m: [0.5, 2.0],
        ..LightStriperConfig::default()
    };
    striper.check_sheets().expect("valid");
    let wall = quad(glam::Vec3::new(1.0, -3.0, -1.0), glam::Vec3::new(0.0, 6.0, 0.0), glam::Vec3::new(0.0, 0.0, 3.0));
    let coloured = |c: [f32; 3]| rangesim::scene::Material { color: c, ..material("wall", 0.8) };
    let (a, eps) = (0.3f64, 9.0 * 0.002 + 1e-6);
    for backend in PATHS {
        let frame = |c| render(&world(wall.to_vec(), vec![0, 0], vec![coloured(c)], backend), pose, &striper);
        let (white, red) = (frame([0.8; 3]), frame([0.8, 0.1, 0.1]));
        let found = |f: &StripeFrame| f.profile.iter().filter(|p| p.seen()).count();
        let (mut predicted, mut measured, mut on_white) = (0.0, 0.0, 0.0);
        let mut columns = 0;
        for (w, r) in white.profile.iter().zip(&red.profile) {
            let cw = w.pixel[2] as f64;
            if !(cw > 0.05 && r.pixel[2].is_finite()) {
                continue;
            }
            // Invert C_w = 0.8 S / (0.8 (3A + S) + ε) for S.
            let s = cw * (2.4 * a + eps) / (0.8 * (1.0 - cw));
            let bg = 0.7 * a / (a + eps);
            predicted += (0.8 * (a + s) - 0.1 * a) / (0.8 * (a + s) + 0.2 * a + eps) - bg;
            measured += r.pixel[2] as f64;
            on_white += cw;
            columns += 1;
        }
        let (fw, fr) = (found(&white), found(&red));
        eprintln!(
            "{backend:?}: found white {fw}, red {fr} of {} columns; contrast white {:.4}, red {:.4} vs predicted {:.4} over {columns}",
            striper.intrinsics.width,
            on_white / columns as f64,
            measured / columns as f64,
            predicted / columns as f64
        );
        assert!(columns > 200, "{backend:?}: the white wall's stripe in {columns} columns");
        assert!((measured / predicted - 1.0).abs() < 0.05, "{backend:?}: red contrast {measured} vs {predicted}");
        assert!(fw > 250 && fr * 3 < fw, "{backend:?}: found {fw} on white, {fr} on red");
    }
}

/// Patterns that cannot work are refused, naming the file, the key and what is allowed.
#[test]
fn bad_light_striper_patterns() {
    assert_bad_sensor_keys(
        "light_striper",
        &[
            ("pattern = \"lines\"\nstripes = 0", "sensor[0].stripes", "1 to 16"),
            ("pattern = \"lines\"\nstripe_spacing_deg = 1", "sensor[0].stripe_spacing_deg", "fold over each other"),
            (
                "pattern = \"lines\"\nstripes = 16\nstripe_spacing_deg = 20",
                "sensor[0].stripe_spacing_deg",
                "beyond ±89°",
            ),
            ("pattern = \"dots\"", "sensor[0].pattern", "`grid`"),
            ("stripes = 3", "sensor[0].stripes", "has one stripe"),
            ("stripe_spacing_deg = 5", "sensor[0].stripe_spacing_deg", "only with"),
            ("pattern = \"lines\"\ncolumns = 3", "sensor[0].columns", "only with `pattern = \"grid\"`"),
            ("color = [0.5, 0.5, 0.5]", "sensor[0].color", "grey"),
            ("color = [1.0, 0.0]", "sensor[0].color", "3"),
            ("depth_m = [2.0, 1.0]", "sensor[0].depth_m", "less than far"),
        ],
    );
}
