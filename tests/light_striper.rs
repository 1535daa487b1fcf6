//! Light striper over `scenes/step_and_hole.toml`: the profile's heights on the floor (0), the
//! 10 cm step (+0.1 m) and in the 10 cm pit (−0.1 m) match the geometry, and the stripe row of
//! each column is where the camera sees the light plane meet that surface.

mod common;

use common::*;
use glam::DVec3;
use rangesim::sensor::light_striper::{LightStriper, LightStriperConfig};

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
            if !p.point[3].is_finite() {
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
            assert!((p.row[0] as f64 - row).abs() < 1.0, "{backend:?} column {c}: row {} vs {row}", p.row[0]);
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

fn render(
    w: &World,
    pose: rangesim::pose::Pose,
    striper: &LightStriperConfig,
) -> rangesim::sensor::light_striper::StripeFrame {
    let ls = LightStriper::new(w.engine, striper.clone()).expect("striper");
    let traj = rangesim::pose::Trajectory::default();
    let mut ctx = frame_ctx(w, pose, &traj);
    ctx.seed = 1;
    ls.render(&ctx).expect("render")
}

/// Every light-striper pass against its twin on `scenes/step_and_hole.toml`. The rays and
/// shadow rays are the shader's arithmetic: exact. The image goes through `exp` and the noise
/// draw's `log` and `cos`, which lavapipe and Rust's libm round a few ULP apart (≤ 6e-8 on
/// values up to ~1; allowed 1e-7 + 1e-6·|x|). The
/// extraction (a scan, a 5-row centroid, the ray–plane intersection) is exact.
#[test]
fn light_striper_twins_match_wgsl() {
    let (scene, pose, striper) = step_and_hole();
    let (w, check) = checked_world_of(scene);
    let f = render(&w, pose, &striper);
    assert!(f.profile.iter().filter(|p| p.point[3].is_finite()).count() > 200, "the stripe is seen");
    report_twins(check);
    assert_twins(
        check,
        &[
            ("rangesim.light_striper.rays", 0.0, 0.0, 0),
            ("rangesim.projector.camera_layer", 0.0, 0.0, 0),
            ("rangesim.projector.shadow_rays", 0.0, 0.0, 0),
            ("rangesim.projector.shadow_layer", 0.0, 0.0, 0),
            ("rangesim.light_striper.image", 1e-7, 1e-6, 0),
            ("rangesim.light_striper.extract", 0.0, 0.0, 0),
        ],
    );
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
    let worst_image = g.image.iter().zip(&c.image).map(|(a, b)| (a - b).abs()).fold(0f32, f32::max);
    assert!(worst_image <= 2e-5, "image differs by {worst_image}");
    for (col, (a, b)) in g.profile.iter().zip(&c.profile).enumerate() {
        assert_eq!(a.point[3].is_finite(), b.point[3].is_finite(), "column {col}: stripe on one path only");
        assert!((a.row[1] - b.row[1]).abs() <= 2e-5, "column {col}: peak {} vs {}", a.row[1], b.row[1]);
        if a.point[3].is_finite() {
            for k in 0..4 {
                assert!((a.point[k] - b.point[k]).abs() <= 2e-5, "column {col}: point {:?} vs {:?}", a.point, b.point);
            }
            assert!((a.row[0] - b.row[0]).abs() <= 2e-4, "column {col}: row {} vs {}", a.row[0], b.row[0]);
        }
    }
}

/// A floor (ρ = 0.8) and, 0.7 m ahead of the striper of `scenes/step_and_hole.toml` (camera
/// at 0.8 m pitched 20° down, projector 10 cm above it, light plane 40° below the horizon), a
/// vertical glass pane (T = 0.9, ρ = 0.08) across the whole view. The light plane meets the
/// floor 1.10 m ahead and the pane at 0.335 m height; both the sheet and the camera's view of
/// the floor pass the pane. With the default layers every column's stripe lies on the floor
/// (height within 5 mm of 0) and its peak, ambient subtracted, is T² = 0.81 of the bare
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
            .filter(|p| p.point[3].is_finite())
            .map(|p| {
                let w = pose.transform_point(DVec3::new(p.point[0] as f64, p.point[1] as f64, p.point[2] as f64));
                (w.z, p.row[1] as f64 - striper.ambient)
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
