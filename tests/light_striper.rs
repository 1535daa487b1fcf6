//! Light striper over `scenes/step_and_hole.toml`: the profile's heights on the floor (0), the
//! 10 cm step (+0.1 m) and in the 10 cm pit (−0.1 m) match the geometry, and the stripe row of
//! each column is where the camera sees the light plane meet that surface.

mod common;

use common::*;
use glam::DVec3;
use rangesim::cast::Backend;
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
    for backend in [Backend::Gpu, Backend::Cpu] {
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
            let fx = striper.fx;
            let xo = (c as f64 + 0.5 - striper.width as f64 / 2.0) / fx;
            // The point on the light plane, on the surface z = expect, in this column's
            // vertical plane through the camera centre: three linear equations.
            let axis = |v: DVec3| pose.rotation * v;
            let (ax, ay, az) = (axis(DVec3::NEG_Y), axis(DVec3::NEG_Z), axis(DVec3::X));
            let col_normal = ay.cross(ax * xo + az);
            let m = glam::DMat3::from_cols(n_world, DVec3::Z, col_normal).transpose();
            let rhs = DVec3::new(n_world.dot(projector), expect, col_normal.dot(cam));
            let q = m.inverse() * rhs - cam;
            let s_opt = q.dot(ay) / q.dot(az);
            let row = s_opt * fx + striper.height as f64 / 2.0;
            assert!((p.row[0] as f64 - row).abs() < 1.0, "{backend:?} column {c}: row {} vs {row}", p.row[0]);
        }
        assert!(floor > 100 && step > 10 && pit > 5, "{backend:?}: floor {floor}, step {step}, pit {pit} columns");
    }
}
