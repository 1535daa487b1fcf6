//! Golden images: 64×48 camera renders of each shipped scene from its first sensor's pose at
//! frame 0, compared with `golden/camera/<scene>_<plane>.exr` under tolerance, and each
//! sensor's goldens of the room. The WGSL path (every pass and the cast on the device)
//! records/compares the goldens; the native path (every pass a Rust twin, the CPU cast
//! backend) must match the same files.
//! Regenerate with `RANGESIM_UPDATE_GOLDEN=1 cargo test --test golden` and look at the PNGs.

mod common;

use std::path::Path;

use common::*;
use rangesim::cast::Backend;
use rangesim::output::golden::{self, Tolerance};
use rangesim::product::ImageF32;
use rangesim::sensor::camera::{CameraConfig, CameraFrame};

fn render_small(scene: &str, backend: Backend) -> (CameraConfig, CameraFrame) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes").join(format!("{scene}.toml"));
    let cfg = rangesim::config::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let pose = cfg.trajectory.pose_at(cfg.frame_time(0)).compose(&cfg.sensors[0].mount);
    let w = world_of(rangesim::render::load_scene(&cfg).expect("scene"), backend);
    let mut cam = CameraConfig::from_hfov(64, 48, 90.0);
    cam.max_range_m = 150.0;
    let frame = render_camera(&w, &cam, pose);
    (cam, frame)
}

fn planes(cam: &CameraConfig, f: CameraFrame) -> Vec<(&'static str, ImageF32, Tolerance)> {
    let img = |data| ImageF32 { width: cam.intrinsics.width, height: cam.intrinsics.height, channels: 1, data };
    // About 2 % of the 3072 pixels may flip at silhouettes between float implementations.
    let outliers = 60;
    vec![
        ("depth", img(f.depth), Tolerance { abs: 1e-4, rel: 1e-4, max_outliers: outliers }),
        ("range", img(f.range), Tolerance { abs: 1e-4, rel: 1e-4, max_outliers: outliers }),
        ("intensity", img(f.intensity), Tolerance { abs: 1e-5, rel: 1e-3, max_outliers: outliers }),
    ]
}

/// Checks `image` against golden `name`: the WGSL path may record it (with
/// `RANGESIM_UPDATE_GOLDEN=1`), the native path must match what is recorded.
fn record(failures: &mut Vec<String>, backend: Backend, name: &str, image: &ImageF32, tol: &Tolerance) {
    let r = match backend {
        Backend::Gpu => golden::check(name, image, tol),
        _ => golden::verify(name, image, tol),
    };
    if let Err(e) = r {
        failures.push(format!("{backend:?}: {e}"));
    }
}

fn check_scene(scene: &str) {
    let mut failures = Vec::new();
    for backend in [Backend::Gpu, Backend::Cpu] {
        let (cam, frame) = render_small(scene, backend);
        let valid = frame.depth.iter().filter(|d| d.is_finite()).count();
        assert!(valid > 3072 / 2, "{scene}: only {valid} valid pixels: the camera should see the scene");
        for (plane, image, tol) in planes(&cam, frame) {
            let name = format!("camera/{scene}_{plane}");
            record(&mut failures, backend, &name, &image, &tol);
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn room_camera() {
    check_scene("room");
}

#[test]
fn yard_camera() {
    check_scene("yard");
}

/// Lidar goldens of the room: the VLP-16 (`top`) and the SICK LMS 200 (`planar`, dual
/// returns) of `scenes/room.toml`, scanning while the rig moves (frame 0).
#[test]
fn room_lidars() {
    use rangesim::sensor::lidar::LidarConfig;
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/room.toml");
    let cfg = rangesim::config::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let mount =
        |name: &str| cfg.sensors.iter().find(|s| s.name == name).unwrap_or_else(|| panic!("sensor {name}")).mount;
    let mut sick = LidarConfig::sick_lms200();
    sick.returns = rangesim::sensor::lidar::Returns::Dual;
    let sensors = [("vlp16", LidarConfig::vlp16(), mount("top")), ("sick", sick, mount("planar"))];
    let mut failures = Vec::new();
    for backend in [Backend::Gpu, Backend::Cpu] {
        let w = world_of(rangesim::render::load_scene(&cfg).expect("scene"), backend);
        for (name, lidar, mount) in &sensors {
            let scan = scan_lidar(&w, lidar, &cfg.trajectory, *mount, cfg.seed);
            let finite = scan.beams.iter().filter(|o| o.range[0].is_finite()).count();
            assert!(finite * 10 > scan.beams.len() * 9, "{name}: only {finite} returns in a closed room");
            // One range quantum of slack: a value on a rounding boundary may round either way.
            let q = lidar.range_resolution_m as f32 + 1e-4;
            let outliers = scan.beams.len() / 100;
            let planes = [
                ("range", scan.image(0, false), Tolerance { abs: q, rel: 1e-4, max_outliers: outliers }),
                ("intensity", scan.image(0, true), Tolerance { abs: 1e-6, rel: 1e-3, max_outliers: outliers }),
            ];
            for (plane, image, tol) in planes {
                let golden_name = format!("lidar/room_{name}_{plane}");
                record(&mut failures, backend, &golden_name, &image, &tol);
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Sonar golden of the room: the 16-transducer ring of `scenes/room.toml` (all fired
/// together), its echo envelopes (transducers × bins) and readings.
#[test]
fn room_sonar_ring() {
    use rangesim::sensor::sonar::{Ring, SonarConfig};
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/room.toml");
    let cfg = rangesim::config::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let spec = cfg.sensors.iter().find(|s| s.name == "sonar").expect("sonar ring in room.toml");
    let pose = cfg.trajectory.pose_at(cfg.frame_time(0)).compose(&spec.mount);
    let mut sonar = SonarConfig::polaroid6500();
    sonar.transducers.ring = Some(Ring { count: 16, radius_m: 0.2, height_m: 0.0, start_deg: 0.0 });
    let mut failures = Vec::new();
    for backend in [Backend::Gpu, Backend::Cpu] {
        let w = world_of(rangesim::render::load_scene(&cfg).expect("scene"), backend);
        let ping = ping_sonar(&w, &sonar, pose, cfg.seed);
        let echoes = ping.readings.iter().filter(|r| r.is_finite()).count();
        assert!(echoes >= 8, "{backend:?}: only {echoes} of 16 transducers hear an echo in a closed room");
        let envelope = ImageF32 { width: ping.bins, height: 16, channels: 1, data: ping.envelope.clone() };
        let readings =
            ImageF32 { width: 16, height: 1, channels: 1, data: ping.readings.iter().map(|&r| r as f32).collect() };
        let planes = [
            ("envelope", envelope, Tolerance { abs: 0.05, rel: 0.02, max_outliers: 16 * ping.bins as usize / 50 }),
            // A reading may move by one bin where an echo sits on the threshold.
            ("readings", readings, Tolerance { abs: 0.0101, rel: 0.0, max_outliers: 1 }),
        ];
        for (plane, image, tol) in planes {
            let name = format!("sonar/room_ring16_{plane}");
            record(&mut failures, backend, &name, &image, &tol);
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Structured-light golden of the room: the Kinect (`kinect`) of `scenes/room.toml` at
/// 160 × 120 (intrinsics scaled): IR, depth and validity.
#[test]
fn room_structured_light() {
    use rangesim::sensor::structured_light::StructuredLightConfig;
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/room.toml");
    let cfg = rangesim::config::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let spec = cfg.sensors.iter().find(|s| s.name == "kinect").expect("kinect in room.toml");
    let pose = cfg.trajectory.pose_at(cfg.frame_time(0)).compose(&spec.mount);
    let sl = StructuredLightConfig::kinect_v1().scaled(160, 120);
    let mut failures = Vec::new();
    for backend in [Backend::Gpu, Backend::Cpu] {
        let w = world_of(rangesim::render::load_scene(&cfg).expect("scene"), backend);
        let f = render_sl(&w, &sl, pose, cfg.seed);
        let valid = f.valid.iter().filter(|v| **v).count();
        // At a quarter of the resolution the 9 × 9 window spans depth edges often: about a fifth
        // of the pixels match.
        assert!(valid > f.valid.len() / 10, "{backend:?}: only {valid} valid pixels");
        let img = |data: Vec<f32>| ImageF32 { width: 160, height: 120, channels: 1, data };
        let outliers = 160 * 120 / 50;
        let planes = [
            ("ir", img(f.ir.clone()), Tolerance { abs: 1e-3, rel: 1e-3, max_outliers: outliers }),
            // A disparity on a 1/8 px rounding boundary may land on the next level.
            ("depth", img(f.depth.clone()), Tolerance { abs: 1e-3, rel: 0.02, max_outliers: outliers }),
            (
                "valid",
                img(f.valid.iter().map(|&v| v as u8 as f32).collect()),
                Tolerance { abs: 0.0, rel: 0.0, max_outliers: outliers },
            ),
        ];
        for (plane, image, tol) in planes {
            let name = format!("structured_light/room_kinect_{plane}");
            record(&mut failures, backend, &name, &image, &tol);
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Time-of-flight golden of the room: a Kinect v2 (`kinect_v2`: three frequencies, 2 × 2
/// sub-rays, glass layers, 4 multipath samples) at 128 × 106 (intrinsics scaled) at the mount
/// of the room's Kinect: depth, amplitude and confidence.
#[test]
fn room_tof() {
    use rangesim::sensor::tof::TofConfig;
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/room.toml");
    let cfg = rangesim::config::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let spec = cfg.sensors.iter().find(|s| s.name == "kinect").expect("kinect in room.toml");
    let pose = cfg.trajectory.pose_at(cfg.frame_time(0)).compose(&spec.mount);
    let tof = TofConfig::kinect_v2().scaled(128, 106);
    let mut failures = Vec::new();
    for backend in [Backend::Gpu, Backend::Cpu] {
        let w = world_of(rangesim::render::load_scene(&cfg).expect("scene"), backend);
        let f = render_tof(&w, &tof, pose, cfg.seed);
        let valid = (0..f.status.len()).filter(|&i| f.valid(i)).count();
        assert!(valid > f.status.len() / 2, "{backend:?}: only {valid} valid pixels");
        let img = |data: Vec<f32>| ImageF32 { width: 128, height: 106, channels: 1, data };
        // Silhouette pixels may flip between the two casts; a pixel near a threshold may too.
        let outliers = 128 * 106 / 50;
        let planes = [
            ("depth", img(f.depth.clone()), Tolerance { abs: 1e-3, rel: 1e-3, max_outliers: outliers }),
            ("amplitude", img(f.amplitude.clone()), Tolerance { abs: 1.0, rel: 1e-3, max_outliers: outliers }),
            ("confidence", img(f.confidence.clone()), Tolerance { abs: 1e-3, rel: 0.0, max_outliers: outliers }),
        ];
        for (plane, image, tol) in planes {
            let name = format!("tof/room_kinect_v2_{plane}");
            record(&mut failures, backend, &name, &image, &tol);
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Stereo goldens of `scenes/depth_cameras.toml` (the room with noise textures): its D435
/// (`d435`, projector on) at 212 × 120 and its passive pair (`stereo`) at 320 × 180, at their
/// mounts: left image, depth and validity.
#[test]
fn depth_cameras_stereo() {
    use rangesim::sensor::stereo::StereoConfig;
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/depth_cameras.toml");
    let cfg = rangesim::config::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let mut failures = Vec::new();
    for backend in [Backend::Gpu, Backend::Cpu] {
        let w = world_of(rangesim::render::load_scene(&cfg).expect("scene"), backend);
        for (name, pair) in [
            ("d435", StereoConfig::realsense_d435().scaled(212, 120)),
            ("stereo", StereoConfig::generic().scaled(320, 180)),
        ] {
            let spec = cfg.sensors.iter().find(|s| s.name == name).expect("the stereo pairs of depth_cameras.toml");
            let pose = cfg.trajectory.pose_at(cfg.frame_time(0)).compose(&spec.mount);
            let f = render_stereo(&w, &pair, pose, cfg.seed);
            let valid = f.valid.iter().filter(|v| **v).count();
            assert!(valid > f.valid.len() / 4, "{backend:?} {name}: only {valid} valid pixels");
            let img = |data: Vec<f32>| ImageF32 {
                width: pair.intrinsics.width,
                height: pair.intrinsics.height,
                channels: 1,
                data,
            };
            // Near ties may flip a sub-pixel step, a threshold or the left-right check.
            let outliers = (pair.intrinsics.width * pair.intrinsics.height / 50) as usize;
            let planes = [
                ("left", img(f.left.clone()), Tolerance { abs: 1e-4, rel: 1e-3, max_outliers: outliers }),
                ("depth", img(f.depth.clone()), Tolerance { abs: 1e-3, rel: 0.01, max_outliers: outliers }),
                (
                    "valid",
                    img(f.valid.iter().map(|&v| v as u8 as f32).collect()),
                    Tolerance { abs: 0.0, rel: 0.0, max_outliers: outliers },
                ),
            ];
            for (plane, image, tol) in planes {
                record(&mut failures, backend, &format!("stereo/depth_cameras_{name}_{plane}"), &image, &tol);
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Light-striper goldens of `scenes/box_and_pit.toml` (three red stripes over a floor with a
/// box and a pit, an RGB camera finding them by colour), from the sensor's own files: the
/// camera image (`image.exr`, its luminance), each stripe's height above the RANSAC floor per
/// image column (`profile.csv`'s `height_m`, 3 × 320, NaN where no stripe), and the
/// `profile.png` plot, as its luminance (0–255).
#[test]
fn box_and_pit_light_striper() {
    use rangesim::product::table::Values;
    use rangesim::product::Product;
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/box_and_pit.toml");
    let cfg = rangesim::config::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let spec = &cfg.sensors[0];
    let pose = cfg.trajectory.pose_at(cfg.frame_time(0)).compose(&spec.mount);
    let mut failures = Vec::new();
    for backend in [Backend::Gpu, Backend::Cpu] {
        let w = world_of(rangesim::render::load_scene(&cfg).expect("scene"), backend);
        let mut sensor = spec.config.build(w.engine).expect("striper");
        let traj = rangesim::pose::Trajectory::default();
        let mut ctx = frame_ctx(&w, pose, &traj);
        ctx.seed = cfg.seed;
        let capture = sensor.capture(&ctx).expect("capture");
        let luma = |r: f32, g: f32, b: f32| 0.2126 * r + 0.7152 * g + 0.0722 * b;
        let mut planes = Vec::new();
        for p in capture.products {
            match p {
                Product::Exr { kind, image } if kind == "image" => {
                    let data = image.data.chunks_exact(3).map(|c| luma(c[0], c[1], c[2])).collect();
                    let tol =
                        Tolerance { abs: 1e-4, rel: 1e-3, max_outliers: (image.width * image.height / 100) as usize };
                    planes.push(("image", ImageF32 { channels: 1, data, ..image }, tol));
                }
                Product::Table { kind, table } if kind == "profile" => {
                    let height = table.columns.iter().find(|c| c.name == "height_m").expect("height_m");
                    let Values::Fixed(_, v) = &height.values else { panic!("height_m is real") };
                    let data: Vec<f32> = v[..3 * 320].iter().map(|&h| h as f32).collect();
                    let seen = data.iter().filter(|h| h.is_finite()).count();
                    assert!(seen > 3 * 320 * 9 / 10, "{backend:?}: the stripes in {seen} columns");
                    planes.push((
                        "heights",
                        ImageF32 { width: 320, height: 3, channels: 1, data },
                        Tolerance { abs: 1e-3, rel: 0.0, max_outliers: 10 },
                    ));
                }
                Product::PngRgb { kind, image } if kind == "profile" => {
                    let data =
                        image.data.chunks_exact(3).map(|c| luma(c[0] as f32, c[1] as f32, c[2] as f32)).collect();
                    let tol =
                        Tolerance { abs: 1.0, rel: 0.0, max_outliers: (image.width * image.height / 60) as usize };
                    planes.push((
                        "profile",
                        ImageF32 { width: image.width, height: image.height, channels: 1, data },
                        tol,
                    ));
                }
                _ => {}
            }
        }
        assert_eq!(planes.len(), 3, "{backend:?}: image.exr, profile.csv and profile.png");
        for (plane, image, tol) in planes {
            record(&mut failures, backend, &format!("light_striper/box_and_pit_{plane}"), &image, &tol);
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
