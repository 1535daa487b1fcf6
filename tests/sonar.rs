//! Sonar physics against geometry worked out by hand: normal incidence, foreshortening,
//! specular miss and the longer bounced reading, roughness, crosstalk and its cure by
//! staggered firing, the dead zone, determinism; each on both paths (WGSL passes and cast,
//! native twins and cast). The twins against the WGSL pass by pass, and the two paths' pings
//! of the room against each other.

mod common;

use common::*;
use glam::{DVec3, Vec3};
use rangesim::cast::Backend;
use rangesim::pose::Pose;
use rangesim::scene::Material;
use rangesim::sensor::sonar::{Firing, SonarConfig};

/// An acoustic material: reflectivity 0.9, roughness `r`.
fn acoustic(name: &str, roughness: f32) -> Material {
    Material { name: name.into(), acoustic_reflectivity: 0.9, acoustic_roughness: roughness, ..Material::default() }
}

/// A wall through `p` with unit normal `n` (in the xy plane), 2·`half` wide, 6 m tall.
fn wall(p: DVec3, n: DVec3, half: f64) -> Vec<[Vec3; 3]> {
    let along = DVec3::new(-n.y, n.x, 0.0) * half;
    quad(p.as_vec3(), along.as_vec3(), Vec3::new(0.0, 0.0, 3.0)).to_vec()
}

fn polaroid() -> SonarConfig {
    SonarConfig::polaroid6500()
}

const BACKENDS: [Backend; 2] = PATHS;

/// A smooth wall facing the transducer at 2 m reads 2 m within the 1 cm resolution.
#[test]
fn wall_at_normal_incidence() {
    for backend in BACKENDS {
        let w =
            world(wall(DVec3::new(2.0, 0.0, 0.0), DVec3::NEG_X, 3.0), vec![0, 0], vec![acoustic("wall", 0.1)], backend);
        let p = ping_sonar(&w, &polaroid(), Pose::IDENTITY, 1);
        assert!((p.readings[0] - 2.0).abs() <= 0.0101, "{backend:?}: reading {}", p.readings[0]);
        assert!((p.axis_distance[0] - 2.0).abs() < 1e-5);
        assert_eq!(p.echo_count[0], 1, "one wall, one echo");
    }
}

/// Foreshortening: a wall 2 m away along the axis, turned by 8° (inside the 12.75° first
/// null), has its nearest point 2·cos 8° = 1.9805 m away, 8° off the axis; the reading is that
/// (1.98 m in 1 cm bins), not the 2 m along the axis.
#[test]
fn foreshortening_reads_the_nearest_point_in_the_cone() {
    let a = 8f64.to_radians();
    let n = DVec3::new(-a.cos(), a.sin(), 0.0);
    for backend in BACKENDS {
        // The foot of the perpendicular, 1.9805 m away in the direction 8° off the axis.
        let foot = DVec3::new(a.cos(), -a.sin(), 0.0) * (2.0 * a.cos());
        let w = world(wall(foot, n, 4.0), vec![0, 0], vec![acoustic("wall", 0.1)], backend);
        let p = ping_sonar(&w, &polaroid(), Pose::IDENTITY, 1);
        let nearest = 2.0 * a.cos();
        let along_axis = p.axis_distance[0];
        assert!((along_axis - nearest / a.cos()).abs() < 1e-4, "axis distance {along_axis}");
        assert!(
            p.readings[0] <= nearest + 1e-9 && p.readings[0] >= nearest - 0.0101,
            "{backend:?}: reading {} vs {nearest}",
            p.readings[0]
        );
        assert!(p.readings[0] < along_axis - 0.015, "foreshortened: {} < {along_axis}", p.readings[0]);
    }
}

/// Specular miss: a smooth wall at 60° incidence sends the ping away: no echo at all. With a
/// second wall across the mirror path 1.5 m on, the ping comes back the way it went: the
/// reading is 2 + 1.5 = 3.5 m, longer than the true 2 m (the classic specular error). A rough
/// wall at 60° does echo.
#[test]
fn specular_miss_bounce_and_roughness() {
    let n_a = DVec3::new(-0.5, 3f64.sqrt() / 2.0, 0.0);
    let p_a = DVec3::new(2.0, 0.0, 0.0);
    let mirror = DVec3::new(0.5, 3f64.sqrt() / 2.0, 0.0);
    let p_b = p_a + mirror * 1.5;
    for backend in BACKENDS {
        let smooth = world(wall(p_a, n_a, 1.0), vec![0, 0], vec![acoustic("smooth", 0.02)], backend);
        let p = ping_sonar(&smooth, &polaroid(), Pose::IDENTITY, 1);
        assert!(
            p.readings[0].is_infinite(),
            "{backend:?}: smooth wall at 60° should give no echo, got {}",
            p.readings[0]
        );
        let tris = [wall(p_a, n_a, 1.0), wall(p_b, -mirror, 1.5)].concat();
        let corner = world(tris, vec![0, 0, 0, 0], vec![acoustic("smooth", 0.02)], backend);
        let p = ping_sonar(&corner, &polaroid(), Pose::IDENTITY, 1);
        assert!((p.axis_distance[0] - 2.0).abs() < 1e-4);
        assert!((p.readings[0] - 3.5).abs() < 0.05, "{backend:?}: bounced reading {} vs 3.5", p.readings[0]);
        let rough = world(wall(p_a, n_a, 1.0), vec![0, 0], vec![acoustic("rough", 0.8)], backend);
        let p = ping_sonar(&rough, &polaroid(), Pose::IDENTITY, 1);
        assert!(p.readings[0].is_finite() && p.readings[0] < 2.05, "{backend:?}: rough wall reading {}", p.readings[0]);
    }
}

/// Crosstalk: A at the origin faces a smooth wall at 2 m; B, 0.8 m to its left, looks at A's
/// wall point (21.8° incidence: its own ping is reflected away). Fired together, B hears A's
/// ping mirrored off the wall half-way between them: a false reading of
/// √(2² + 0.4²) = 2.04 m. Fired 0.1 s apart (longer than the 62 ms listening window) B hears
/// nothing and A still reads its wall.
#[test]
fn crosstalk_and_staggered_firing() {
    for backend in BACKENDS {
        let w = world(
            wall(DVec3::new(2.0, 0.0, 0.0), DVec3::NEG_X, 4.0),
            vec![0, 0],
            vec![acoustic("wall", 0.02)],
            backend,
        );
        let yaw_b = (-0.8f64).atan2(2.0);
        let mut cfg = polaroid();
        cfg.transducers.array = Some(vec![Pose::IDENTITY, Pose::from_rpy([0.0, 0.8, 0.0], [0.0, 0.0, yaw_b])]);
        cfg.rays = 16384;
        let together = ping_sonar(&w, &cfg, Pose::IDENTITY, 1);
        assert!((together.readings[0] - 2.0).abs() <= 0.0101, "{backend:?}: A: {}", together.readings[0]);
        let false_range = (4.0f64 + 0.16).sqrt();
        assert!(
            (together.readings[1] - false_range).abs() < 0.03,
            "{backend:?}: B hears A: {} vs {false_range}",
            together.readings[1]
        );
        assert!(together.readings[1] < together.axis_distance[1] - 0.05, "the false reading is short of B's wall");
        cfg.firing = Firing::Groups;
        cfg.groups = 2;
        cfg.group_delay_s = 0.1;
        let apart = ping_sonar(&w, &cfg, Pose::IDENTITY, 1);
        assert!((apart.readings[0] - 2.0).abs() <= 0.0101, "{backend:?}: A apart: {}", apart.readings[0]);
        assert!(apart.readings[1].is_infinite(), "{backend:?}: staggered: B hears nothing, got {}", apart.readings[1]);
    }
}

/// Dead zone: an obstacle at 0.2 m (inside the 0.41 m blanking) gives no reading at 0.2 m.
#[test]
fn dead_zone_hides_near_obstacles() {
    for backend in BACKENDS {
        let w =
            world(wall(DVec3::new(0.2, 0.0, 0.0), DVec3::NEG_X, 2.0), vec![0, 0], vec![acoustic("wall", 0.1)], backend);
        let p = ping_sonar(&w, &polaroid(), Pose::IDENTITY, 1);
        assert!(!(p.readings[0] < 0.41), "{backend:?}: reading {} inside the dead zone", p.readings[0]);
        assert!((p.axis_distance[0] - 0.2).abs() < 1e-5);
    }
}

/// The same seed gives the same envelope; readings do not depend on which rays the seed picks
/// by more than a bin.
#[test]
fn pings_are_deterministic() {
    for backend in BACKENDS {
        let w =
            world(wall(DVec3::new(3.0, 0.0, 0.0), DVec3::NEG_X, 3.0), vec![0, 0], vec![acoustic("wall", 0.3)], backend);
        let a = ping_sonar(&w, &polaroid(), Pose::IDENTITY, 5);
        let b = ping_sonar(&w, &polaroid(), Pose::IDENTITY, 5);
        let c = ping_sonar(&w, &polaroid(), Pose::IDENTITY, 6);
        assert_eq!(a.envelope, b.envelope, "{backend:?}");
        assert_ne!(a.envelope, c.envelope, "{backend:?}");
        assert!((a.readings[0] - c.readings[0]).abs() <= 0.0101, "{backend:?}");
    }
}

/// The three-reading filter averages the current and the last two readings.
#[test]
fn average_of_three_readings() {
    for backend in BACKENDS {
        let near =
            world(wall(DVec3::new(2.0, 0.0, 0.0), DVec3::NEG_X, 3.0), vec![0, 0], vec![acoustic("wall", 0.1)], backend);
        let mut cfg = polaroid();
        cfg.average3 = true;
        let mut sonar = rangesim::sensor::sonar::Sonar::new(near.engine, cfg).expect("sonar");
        let traj = rangesim::pose::Trajectory::default();
        let poses = [0.0, 0.5, 1.0];
        let mut last = None;
        for x in poses {
            let ctx = frame_ctx(&near, Pose::from_rpy([-x, 0.0, 0.0], [0.0; 3]), &traj);
            last = Some(sonar.ping(&ctx).expect("ping"));
        }
        let p = last.expect("pinged");
        // Raw readings 2.0, 2.5, 3.0 (m): the filter gives their mean, 2.5.
        assert!((p.readings[0] - 3.0).abs() <= 0.0101, "{backend:?}: reading {}", p.readings[0]);
        assert!((p.filtered[0] - 2.5).abs() <= 0.011, "{backend:?}: filtered {}", p.filtered[0]);
    }
}

/// Bad input: each names the file, the key and what is allowed.
#[test]
fn bad_sonar_parameters() {
    let cases = [
        ("rays = 0", "sensor[0].rays", "1 to 65536"),
        ("radius_m = -0.01", "sensor[0].radius_m", "0.0001"),
        ("frequency_hz = 0", "sensor[0].frequency_hz", "1000"),
        ("ring = { count = 0 }", "sensor[0].ring.count", "1 to 256"),
        ("max_bounces = 0", "sensor[0].max_bounces", "1 to 8"),
        ("preset = \"sonar9000\"", "sensor[0].preset", "polaroid6500"),
        ("max_range_m = 0.2", "sensor[0].max_range_m", "dead zone"),
        ("threshold = -1", "sensor[0].threshold", "> 0"),
        ("groups = 2", "sensor[0].groups", "firing"),
        ("blanking_s = 0.002\ndead_zone_m = 0.3", "sensor[0].dead_zone_m", "not both"),
        ("ring = { count = 4 }\narray = [{ translation = [0, 0, 0] }]", "sensor[0].array", "not both"),
        ("array = [{ translaton = [0, 0, 0] }]", "sensor[0].array[0].translaton", "translation"),
    ];
    assert_bad_sensor_keys("sonar", &cases);
}

/// The scene of `scenes/room.toml` and its sonar's world pose at t = 0 (a ring 0.5 m above the
/// floor near the south-west corner).
fn room() -> (rangesim::scene::Scene, Pose) {
    let cfg =
        rangesim::config::load(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/room.toml").as_path())
            .expect("room");
    let spec = cfg.sensors.iter().find(|s| s.name == "sonar").expect("the room's sonar");
    let pose = cfg.trajectory.pose_at(0.0).compose(&spec.mount);
    (rangesim::render::load_scene(&cfg).expect("scene"), pose)
}

/// The room's sonar: a Polaroid 16-ring of radius 0.2 m, fired together (crosstalk), 3
/// bounces, `rays` rays per transducer.
fn room_ring(rays: u32) -> SonarConfig {
    let mut cfg = polaroid();
    cfg.transducers.ring =
        Some(rangesim::sensor::sonar::Ring { count: 16, radius_m: 0.2, height_m: 0.0, start_deg: 0.0 });
    cfg.rays = rays;
    cfg
}

/// Every sonar pass against its WGSL, dispatch by dispatch, on the room's 16-ring (every
/// receiver hears every emitter, three bounces). Exact (0, 0, 0): both prefix-sum passes (so
/// the compacted echoes sit in the same slots), the compacted scatter (visibility rays and
/// echoes), the fixed-point envelope (bins) and the reflected paths. The rays and the echo
/// energies that `count_echoes` keeps use the shader's written-out sin/cos/acos/exp on both
/// sides and agree to 1 ULP (|Δ| ≤ 1e-6 + 1e-5·|x|, no outliers): some 5 % of the transverse
/// direction components and of the energies still differ in the last bit on lavapipe. The
/// per-path counts in that pass are small integers (denormal bit patterns), which the
/// tolerance never accepts when they differ: they are exact. 256 rays per transducer keep the
/// 1-ULP words within what the check keeps (4096 per binding).
#[test]
fn sonar_twins_match_wgsl() {
    let (scene, pose) = room();
    let (w, check) = checked_world_of(scene);
    let p = ping_sonar(&w, &room_ring(256), pose, 1);
    assert!(p.readings.iter().filter(|r| r.is_finite()).count() >= 8, "the ring hears the room: {:?}", p.readings);
    assert_twins(
        check,
        &[
            ("rangesim.sonar.rays", 1e-6, 1e-5, 0),
            ("rangesim.sonar.count", 1e-6, 1e-5, 0),
            ("rangesim.sonar.scan", 0.0, 0.0, 0),
            ("rangesim.sonar.totals", 0.0, 0.0, 0),
            ("rangesim.sonar.scatter", 0.0, 0.0, 0),
            ("rangesim.sonar.bin", 0.0, 0.0, 0),
            ("rangesim.sonar.reflect", 0.0, 0.0, 0),
        ],
    );
}

/// The room's 16-ring (4096 rays, three bounces, fired together) on both paths: the same
/// readings and echo counts, bit for bit. The envelopes are fixed point; they may differ by a
/// few units where the WGSL and the native cast put a hit a few ULP apart (a visibility ray
/// grazing an edge: 0.05 threshold at worst in this room), so they are compared to 0.1
/// threshold per bin and 0.1 % of the total energy.
#[test]
fn sonar_paths_agree_in_room() {
    let (scene, pose) = room();
    let pings: Vec<_> =
        BACKENDS.iter().map(|&b| ping_sonar(&world_of(scene.clone(), b), &room_ring(4096), pose, 1)).collect();
    let (g, c) = (&pings[0], &pings[1]);
    assert!(g.readings.iter().filter(|r| r.is_finite()).count() >= 8, "the ring hears the room: {:?}", g.readings);
    assert_eq!(g.readings, c.readings, "readings");
    assert_eq!(g.filtered, c.filtered, "filtered readings");
    assert_eq!(g.echo_count, c.echo_count, "echo counts");
    assert_eq!(g.labels, c.labels, "the surfaces the readings came from");
    let worst = g.envelope.iter().zip(&c.envelope).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
    let (tg, tc) = (g.envelope.iter().sum::<f32>(), c.envelope.iter().sum::<f32>());
    assert!(worst <= 0.1, "envelope bins differ by up to {worst} thresholds");
    assert!((tg - tc).abs() <= 1e-3 * tg, "total echo energy {tg} vs {tc}");
}

/// A reading names the surface it came from: two smooth walls, one ahead at 1.5 m (object 0,
/// class 50) and one on the left at 3 m (object 1, class 70); facing the first the reading is
/// 1.5 m and labelled (50, 1); turned 90° to face the other it is 3 m and (70, 2); facing away,
/// no echo and (0, 0). Both paths.
#[test]
fn readings_name_the_surface_they_came_from() {
    for backend in BACKENDS {
        let mut tris = wall(DVec3::new(1.5, 0.0, 0.0), DVec3::NEG_X, 1.0);
        tris.extend(wall(DVec3::new(0.0, 3.0, 0.0), DVec3::NEG_Y, 1.5));
        let mut scene = rangesim::scene::Scene {
            triangles: tris,
            material: vec![0; 4],
            object: vec![0, 0, 1, 1],
            materials: vec![acoustic("wall", 0.1)],
            ..Default::default()
        };
        scene.labels.object_class = vec![50, 70];
        let w = world_of(scene, backend);
        for (yaw_deg, reading, label) in [(0.0f64, 1.5, (50, 1)), (90.0, 3.0, (70, 2)), (180.0, f64::INFINITY, (0, 0))]
        {
            let pose = Pose::from_rpy([0.0; 3], [0.0, 0.0, yaw_deg.to_radians()]);
            let p = ping_sonar(&w, &polaroid(), pose, 1);
            let r = p.readings[0];
            assert!((r - reading).abs() <= 0.0101 || r == reading, "{backend:?} yaw {yaw_deg}°: reading {r}");
            assert_eq!(p.labels[0], label, "{backend:?} yaw {yaw_deg}°: reading {r}");
        }
    }
}
