//! `render --bag`: the ROS 2 bag of a rig with every sensor kind, read back with the `mcap`
//! crate and decoded from CDR. Every topic with its type and count, stamps and sequences, the
//! static frames, the messages against the files of the same run, and a resumed run ending with
//! the same bag, byte for byte, as one that was never interrupted.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rangesim::bag::{self, msgs, EPOCH_UNIX_S};
use rangesim::cast::Backend;
use rangesim::output::exr;
use rangesim::output::pointcloud::read::decode_ply;
use rangesim::render::{self, RenderOptions};

const FRAMES: u32 = 3;
const SONARS: u32 = 4;
const IRS: u32 = 3;

/// A small rig in the room with one sensor of every kind that has topics.
fn scene(dir: &Path, sensor_name: &str) -> PathBuf {
    let room = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/room.glb");
    let text = format!(
        r#"
name = "bagroom"
[[mesh]]
path = "{room}"
up = "y"
[[sensor]]
name = "{sensor_name}"
kind = "camera"
translation = [0.8, 0.8, 1.2]
rotation_deg = [0.0, 0.0, 30.0]
width = 48
height = 32
hfov_deg = 90.0
cx = 23.0
[[sensor]]
name = "top"
kind = "lidar"
preset = "vlp16"
translation = [0.8, 0.8, 1.5]
[[sensor]]
name = "planar"
kind = "lidar"
preset = "sick_lms200"
translation = [0.8, 0.8, 0.3]
returns = "dual"
[[sensor]]
name = "sonar"
kind = "sonar"
preset = "polaroid6500"
translation = [0.8, 0.8, 0.5]
ring = {{ count = {SONARS}, radius_m = 0.2 }}
rays = 256
[[sensor]]
name = "kinect"
kind = "structured_light"
translation = [0.8, 0.8, 1.0]
rotation_deg = [0.0, 0.0, 30.0]
width = 64
height = 48
fx = 58.0
[[sensor]]
name = "striper"
kind = "light_striper"
translation = [1.5, 1.5, 0.8]
rotation_deg = [0.0, 20.0, 0.0]
width = 64
height = 48
[[sensor]]
name = "ir"
kind = "ir_proximity"
translation = [0.8, 0.8, 0.4]
ring = {{ count = {IRS}, radius_m = 0.1 }}
[[sensor]]
name = "tof"
kind = "tof"
translation = [0.8, 0.8, 1.1]
rotation_deg = [0.0, 0.0, 30.0]
width = 32
height = 24
[[sensor]]
name = "pair"
kind = "stereo"
preset = "realsense_d435"
translation = [0.8, 0.8, 1.2]
rotation_deg = [0.0, 0.0, 30.0]
width = 96
height = 54
[trajectory]
rate_hz = 10.0
[[trajectory.keyframe]]
t = 0.0
translation = [0.0, 0.0, 0.0]
[[trajectory.keyframe]]
t = 1.0
translation = [0.5, 0.0, 0.0]
rotation_deg = [0.0, 0.0, 10.0]
[run]
frames = {FRAMES}
seed = 3
"#,
        room = room.display()
    );
    let path = dir.join("bagroom.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn render(scene: &Path, out: &Path) -> render::RenderSummary {
    let cfg = rangesim::config::load(scene).unwrap();
    let opts = RenderOptions { bag: true, ..RenderOptions::new(out, Backend::Cpu) };
    render::render(&cfg, &opts).unwrap()
}

/// A message read back: its topic, schema name, sequence, log time and bytes.
struct Read {
    topic: String,
    kind: String,
    sequence: u32,
    log_time: u64,
    data: Vec<u8>,
}

fn read_bag(run: &Path) -> Vec<Read> {
    let bytes = std::fs::read(run.join("bag/bag_0.mcap")).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            let schema = m.channel.schema.as_ref().expect("every channel has a schema");
            assert_eq!(schema.encoding, "ros2msg");
            assert_eq!(m.channel.message_encoding, "cdr");
            assert!(m.channel.metadata.contains_key("offered_qos_profiles"));
            Read {
                topic: m.channel.topic.clone(),
                kind: schema.name.clone(),
                sequence: m.sequence,
                log_time: m.log_time,
                data: m.data.into_owned(),
            }
        })
        .collect()
}

fn on<'a>(msgs: &'a [Read], topic: &str, frame: u32) -> Vec<&'a Read> {
    msgs.iter().filter(|m| m.topic == topic && m.sequence == frame).collect()
}

fn one<M: msgs::RosMsg>(msgs: &[Read], topic: &str, frame: u32) -> M {
    let found = on(msgs, topic, frame);
    assert_eq!(found.len(), 1, "{topic} frame {frame}");
    bag::decode(&found[0].data).unwrap()
}

fn floats(data: &[u8]) -> Vec<u32> {
    data.chunks_exact(4).map(|b| u32::from_le_bytes(b.try_into().unwrap())).collect()
}

fn png16(path: &Path) -> Vec<u16> {
    image::open(path).unwrap().into_luma16().into_raw()
}

#[test]
fn bag_of_every_sensor_kind_matches_the_files() {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene(dir.path(), "front");
    let out = dir.path().join("out");
    let summary = render(&scene, &out);
    let run = out.join("bagroom");
    let messages = read_bag(&run);

    // Topics, types and counts.
    let mut counts: BTreeMap<(String, String), u32> = BTreeMap::new();
    for m in &messages {
        *counts.entry((m.topic.clone(), m.kind.clone())).or_default() += 1;
    }
    let f = FRAMES;
    let want: BTreeMap<(String, String), u32> = [
        ("/tf_static", "tf2_msgs/msg/TFMessage", 1),
        ("/tf", "tf2_msgs/msg/TFMessage", f),
        ("/ground_truth/odom", "nav_msgs/msg/Odometry", f),
        ("/front/depth/image", "sensor_msgs/msg/Image", f),
        ("/front/depth/camera_info", "sensor_msgs/msg/CameraInfo", f),
        ("/front/intensity/image", "sensor_msgs/msg/Image", f),
        ("/top/points", "sensor_msgs/msg/PointCloud2", f),
        ("/planar/points", "sensor_msgs/msg/PointCloud2", f),
        ("/planar/scan", "sensor_msgs/msg/LaserScan", f),
        ("/sonar/range", "sensor_msgs/msg/Range", f * SONARS),
        ("/kinect/depth/image_raw", "sensor_msgs/msg/Image", f),
        ("/kinect/depth/camera_info", "sensor_msgs/msg/CameraInfo", f),
        ("/kinect/ir/image_raw", "sensor_msgs/msg/Image", f),
        ("/kinect/points", "sensor_msgs/msg/PointCloud2", f),
        ("/striper/profile", "sensor_msgs/msg/PointCloud2", f),
        ("/ir/range", "sensor_msgs/msg/Range", f * IRS),
        ("/tof/depth/image_raw", "sensor_msgs/msg/Image", f),
        ("/tof/depth/camera_info", "sensor_msgs/msg/CameraInfo", f),
        ("/tof/ir/image_raw", "sensor_msgs/msg/Image", f),
        ("/tof/points", "sensor_msgs/msg/PointCloud2", f),
        ("/pair/left/image_raw", "sensor_msgs/msg/Image", f),
        ("/pair/left/camera_info", "sensor_msgs/msg/CameraInfo", f),
        ("/pair/right/image_raw", "sensor_msgs/msg/Image", f),
        ("/pair/right/camera_info", "sensor_msgs/msg/CameraInfo", f),
        ("/pair/depth/image_raw", "sensor_msgs/msg/Image", f),
        ("/pair/depth/camera_info", "sensor_msgs/msg/CameraInfo", f),
        ("/pair/points", "sensor_msgs/msg/PointCloud2", f),
    ]
    .into_iter()
    .map(|(t, k, n)| ((t.to_string(), k.to_string()), n))
    .collect();
    assert_eq!(counts, want);
    let listed: u64 = summary.bag.as_ref().unwrap().topics.iter().map(|t| t.count).sum();
    assert_eq!(listed, messages.len() as u64);

    // Sequence = frame, log time = stamp = epoch + frame time (the sonar fires all at once).
    for m in &messages {
        let t = EPOCH_UNIX_S * 1_000_000_000 + m.sequence as u64 * 100_000_000;
        assert_eq!(m.log_time, t, "{} frame {}", m.topic, m.sequence);
    }
    let range: msgs::Range = bag::decode(&on(&messages, "/sonar/range", 1)[0].data).unwrap();
    assert_eq!(range.header.stamp.nanos(), EPOCH_UNIX_S * 1_000_000_000 + 100_000_000);

    // Static frames: every mount under base_link, then each sensor's own frames.
    let tf: msgs::TfMessage = one(&messages, "/tf_static", 0);
    let pairs: Vec<(String, String)> =
        tf.transforms.iter().map(|t| (t.header.frame_id.clone(), t.child_frame_id.clone())).collect();
    for name in ["front", "top", "planar", "sonar", "kinect", "striper", "ir", "tof", "pair"] {
        assert!(pairs.contains(&("base_link".into(), name.into())), "{name} in {pairs:?}");
    }
    assert!(pairs.contains(&("front".into(), "front_optical".into())));
    assert!(pairs.contains(&("kinect".into(), "kinect_optical".into())));
    assert!(pairs.contains(&("tof".into(), "tof_optical".into())));
    assert!(pairs.contains(&("pair".into(), "pair_left_optical".into())));
    // The right camera 50 mm along the left's image right: body −y.
    let right = tf.transforms.iter().find(|t| t.child_frame_id == "pair_right_optical").unwrap();
    assert_eq!(right.header.frame_id, "pair");
    let r = &right.transform.translation;
    assert!(r.x.abs() < 1e-12 && (r.y + 0.05).abs() < 1e-12 && r.z.abs() < 1e-12, "{r:?}");
    for i in 0..SONARS {
        assert!(pairs.contains(&("sonar".into(), format!("sonar_{i}"))));
    }
    for i in 0..IRS {
        assert!(pairs.contains(&("ir".into(), format!("ir_{i}"))));
    }
    let top = tf.transforms.iter().find(|t| t.child_frame_id == "top").unwrap();
    assert_eq!([top.transform.translation.x, top.transform.translation.z], [0.8, 1.5]);

    // The rig: world → base_link as poses.txt has it.
    let poses = std::fs::read_to_string(run.join("poses.txt")).unwrap();
    let line: Vec<f64> = poses.lines().nth(3).unwrap().split(' ').map(|v| v.parse().unwrap()).collect();
    let tf: msgs::TfMessage = one(&messages, "/tf", 2);
    let t = &tf.transforms[0];
    assert_eq!((t.header.frame_id.as_str(), t.child_frame_id.as_str()), ("world", "base_link"));
    assert!((t.transform.translation.x - line[1]).abs() < 1e-6 && (t.transform.rotation.z - line[6]).abs() < 1e-6);
    let odom: msgs::Odometry = one(&messages, "/ground_truth/odom", 1);
    // 0.5 m/s forward (heading 1° at t = 0.1 s) and 10°/s.
    assert!((odom.twist.linear.x - 0.5 * 1f64.to_radians().cos()).abs() < 1e-6, "{:?}", odom.twist);
    assert!((odom.twist.angular.z - 10f64.to_radians()).abs() < 1e-6, "{:?}", odom.twist);

    for frame in 0..FRAMES {
        let file = |sensor: &str, suffix: &str| rangesim::output::product_path(&run, sensor, frame, suffix);
        // Camera: the EXRs' pixels, bit for bit (NaN and ±inf included), in the optical frame.
        for (topic, suffix) in [("/front/depth/image", "depth.exr"), ("/front/intensity/image", "intensity.exr")] {
            let img: msgs::Image = one(&messages, topic, frame);
            let want = exr::read(&file("front", suffix)).unwrap();
            assert_eq!((img.width, img.height, img.step, img.encoding.as_str()), (48, 32, 192, "32FC1"));
            assert_eq!(img.header.frame_id, "front_optical");
            assert_eq!(floats(&img.data), want.data.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), "{topic}");
        }
        let info: msgs::CameraInfo = one(&messages, "/front/depth/camera_info", frame);
        let fx = 24.0; // 48 px over 90°
        assert!((info.k[0] - fx).abs() < 1e-9 && (info.k[2] - 22.5).abs() < 1e-12 && (info.k[5] - 15.5).abs() < 1e-12);
        assert_eq!((info.distortion_model.as_str(), info.d.len(), info.p[10]), ("plumb_bob", 5, 1.0));

        // Lidar: the PLY's points, in order, with every field.
        for sensor in ["top", "planar"] {
            let cloud: msgs::PointCloud2 = one(&messages, &format!("/{sensor}/points"), frame);
            let ply = decode_ply(Path::new("ply"), &std::fs::read(file(sensor, ".ply")).unwrap()).unwrap();
            assert!(!ply.is_empty());
            assert_eq!((cloud.width as usize, cloud.point_step, cloud.height), (ply.len(), 44, 1));
            let names: Vec<&str> = cloud.fields.iter().map(|f| f.name.as_str()).collect();
            let fields = ["x", "y", "z", "intensity", "ring", "return", "time", "label", "instance", "vx", "vy", "vz"];
            assert_eq!(names, [&fields[..], &["radial_velocity"]].concat());
            for (p, b) in ply.iter().zip(cloud.data.chunks_exact(44)) {
                let f32_at = |o: usize| f32::from_le_bytes(b[o..o + 4].try_into().unwrap()).to_bits();
                let u16_at = |o: usize| u16::from_le_bytes([b[o], b[o + 1]]);
                let floats = [0, 4, 8, 12, 20, 28, 32, 36, 40].map(f32_at);
                let [vx, vy, vz] = p.velocity;
                let want = [p.x, p.y, p.z, p.intensity, p.time, vx, vy, vz, p.radial_velocity].map(f32::to_bits);
                assert_eq!(floats, want);
                assert_eq!((u16_at(16), b[18], u16_at(24), u16_at(26)), (p.ring, p.ret, p.label, p.instance));
            }
        }
        // Planar scan: range.exr with "no return" as +inf (REP 117), 0.5° steps over 180°.
        let scan: msgs::LaserScan = one(&messages, "/planar/scan", frame);
        let want = exr::read(&file("planar", "range.exr")).unwrap();
        let rep117: Vec<u32> =
            want.data.iter().map(|&r| if r.is_nan() { f32::INFINITY } else { r }.to_bits()).collect();
        assert_eq!(scan.ranges.iter().map(|r| r.to_bits()).collect::<Vec<_>>(), rep117);
        assert_eq!(scan.ranges.len(), 361);
        assert!((scan.angle_min + std::f32::consts::FRAC_PI_2).abs() < 1e-6);
        assert!((scan.angle_max - std::f32::consts::FRAC_PI_2).abs() < 1e-5);
        assert!((scan.angle_increment - 0.5f32.to_radians()).abs() < 1e-7);
        let intensity = exr::read(&file("planar", "intensity.exr")).unwrap();
        assert_eq!(scan.intensities, intensity.data);

        // Sonar: one Range per transducer, in its frame, reading the range.exr value.
        let want = exr::read(&file("sonar", "range.exr")).unwrap();
        let ranges = on(&messages, "/sonar/range", frame);
        assert_eq!(ranges.len(), SONARS as usize);
        for (i, m) in ranges.iter().enumerate() {
            let r: msgs::Range = bag::decode(&m.data).unwrap();
            assert_eq!(r.header.frame_id, format!("sonar_{i}"));
            // The 2.38 ms blanking at 343.4 m/s, and the preset's 10.7 m.
            assert_eq!((r.radiation_type, r.max_range), (msgs::ULTRASOUND, 10.7));
            assert!((r.min_range - 0.4087).abs() < 1e-4, "{}", r.min_range);
            assert!((r.field_of_view.to_degrees() - 25.4).abs() < 0.2, "{}", r.field_of_view.to_degrees());
            assert_eq!(r.range.to_bits(), want.data[i].to_bits());
        }

        // Kinect: the 16-bit PNGs as the drivers publish them, and the valid pixels' cloud.
        for (topic, suffix, encoding) in
            [("/kinect/depth/image_raw", "depth_mm.png", "16UC1"), ("/kinect/ir/image_raw", "ir.png", "mono16")]
        {
            let img: msgs::Image = one(&messages, topic, frame);
            assert_eq!(
                (img.encoding.as_str(), img.step, img.header.frame_id.as_str()),
                (encoding, 128, "kinect_optical")
            );
            let px: Vec<u16> = img.data.chunks_exact(2).map(|b| u16::from_le_bytes([b[0], b[1]])).collect();
            assert_eq!(px, png16(&file("kinect", suffix)), "{topic}");
        }
        let depth = exr::read(&file("kinect", "depth.exr")).unwrap();
        let cloud: msgs::PointCloud2 = one(&messages, "/kinect/points", frame);
        let valid: Vec<(usize, f32)> = depth.data.iter().copied().enumerate().filter(|(_, z)| z.is_finite()).collect();
        assert!(!valid.is_empty());
        assert_eq!(cloud.width as usize, valid.len());
        let (i, z) = valid[valid.len() / 2];
        let b = &cloud.data[valid.len() / 2 * 12..][..12];
        let at = |o: usize| f32::from_le_bytes(b[o..o + 4].try_into().unwrap());
        let (u, v) = ((i % 64) as f32 + 0.5, (i / 64) as f32 + 0.5);
        assert_eq!(at(8), z);
        assert!((at(0) - (u - 32.0) / 58.0 * z).abs() < 1e-5 && (at(4) - (v - 24.0) / 58.0 * z).abs() < 1e-5);

        // Stereo pair: both images and the depth as their PNGs, the rectified pair's camera
        // infos (the right's projection Tx = −fx·b), the valid depth's cloud.
        for (topic, suffix, encoding, frame_id) in [
            ("/pair/left/image_raw", "left.png", "mono16", "pair_left_optical"),
            ("/pair/right/image_raw", "right.png", "mono16", "pair_right_optical"),
            ("/pair/depth/image_raw", "depth_mm.png", "16UC1", "pair_left_optical"),
        ] {
            let img: msgs::Image = one(&messages, topic, frame);
            assert_eq!((img.encoding.as_str(), img.step, img.header.frame_id.as_str()), (encoding, 192, frame_id));
            let px: Vec<u16> = img.data.chunks_exact(2).map(|b| u16::from_le_bytes([b[0], b[1]])).collect();
            assert_eq!(px, png16(&file("pair", suffix)), "{topic}");
        }
        let pair = rangesim::sensor::stereo::StereoConfig::realsense_d435().scaled(96, 54);
        let left: msgs::CameraInfo = one(&messages, "/pair/left/camera_info", frame);
        let right: msgs::CameraInfo = one(&messages, "/pair/right/camera_info", frame);
        assert_eq!((left.k[0], left.k[2], left.p[3]), (pair.intrinsics.fx, pair.intrinsics.cx - 0.5, 0.0));
        assert!((right.p[3] + pair.intrinsics.fx * 0.05).abs() < 1e-12, "Tx {}", right.p[3]);
        assert_eq!((right.k, right.header.frame_id.as_str()), (left.k, "pair_right_optical"));
        let depth = exr::read(&file("pair", "depth.exr")).unwrap();
        let cloud: msgs::PointCloud2 = one(&messages, "/pair/points", frame);
        let valid = depth.data.iter().filter(|z| z.is_finite()).count();
        assert!(valid > 0);
        assert_eq!(cloud.width as usize, valid);

        // Light striper: the profile's points with their stripe, segment and class (the CSV's
        // x y z to its printed precision, and its stripe, segment and class).
        let cloud: msgs::PointCloud2 = one(&messages, "/striper/profile", frame);
        let names: Vec<&str> = cloud.fields.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["x", "y", "z", "stripe", "segment", "class"]);
        assert_eq!(cloud.point_step, 18);
        let csv = std::fs::read_to_string(file("striper", "profile.csv")).unwrap();
        let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
        let at = |name: &str| header.iter().position(|h| *h == name).unwrap();
        let classes = ["flat", "obstacle", "hole", "gap", "unknown"];
        let rows: Vec<(Vec<f32>, [u16; 3])> = csv
            .lines()
            .skip(1)
            .filter_map(|l| {
                let v: Vec<&str> = l.split(',').collect();
                (!v[at("x_m")].is_empty()).then(|| {
                    let tags = [
                        v[at("stripe")].parse().unwrap(),
                        v[at("segment")].parse().unwrap(),
                        classes.iter().position(|c| *c == v[at("class")]).unwrap() as u16,
                    ];
                    (v[at("x_m")..=at("z_m")].iter().map(|x| x.parse().unwrap()).collect(), tags)
                })
            })
            .collect();
        assert!(!rows.is_empty());
        assert_eq!(cloud.width as usize, rows.len());
        for ((row, tags), b) in rows.iter().zip(cloud.data.chunks_exact(18)) {
            for (k, want) in row.iter().enumerate() {
                let got = f32::from_le_bytes(b[4 * k..4 * k + 4].try_into().unwrap());
                assert!((got - want).abs() < 1e-4, "{got} vs {want}");
            }
            let got: Vec<u16> = (0..3).map(|k| u16::from_le_bytes([b[12 + 2 * k], b[13 + 2 * k]])).collect();
            assert_eq!(got, tags, "stripe, segment and class");
        }

        // IR proximity: one Range per transducer (INFRARED), in its frame, reading the CSV's
        // distance (to its printed precision; `inf` out of range or without a reading).
        let csv = std::fs::read_to_string(file("ir", "readings.csv")).unwrap();
        let distances: Vec<f32> = csv.lines().skip(1).map(|l| l.split(',').nth(2).unwrap().parse().unwrap()).collect();
        let ranges = on(&messages, "/ir/range", frame);
        assert_eq!((ranges.len(), distances.len()), (IRS as usize, IRS as usize));
        for (i, m) in ranges.iter().enumerate() {
            let r: msgs::Range = bag::decode(&m.data).unwrap();
            assert_eq!(r.header.frame_id, format!("ir_{i}"));
            assert_eq!((r.radiation_type, r.min_range, r.max_range), (msgs::INFRARED, 0.1, 0.8));
            assert!((r.field_of_view.to_degrees() - 4.0).abs() < 1e-5, "{}", r.field_of_view.to_degrees());
            let want = distances[i];
            assert!(r.range == want || (r.range - want).abs() < 1e-4, "{} vs {want}", r.range);
        }
    }
    let yaml = std::fs::read_to_string(run.join("bag/metadata.yaml")).unwrap();
    assert!(yaml.contains(&format!("message_count: {}\n", messages.len())), "{yaml}");
}

#[test]
fn resumed_bag_equals_an_uninterrupted_one() {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene(dir.path(), "front");
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    render(&scene, &a);
    let whole = std::fs::read(a.join("bagroom/bag/bag_0.mcap")).unwrap();
    let whole_yaml = std::fs::read(a.join("bagroom/bag/metadata.yaml")).unwrap();

    // An interrupted run: frames 0 and 1 complete, frame 2 half-written (one file and no part),
    // and the bag never assembled.
    render(&scene, &b);
    let run = b.join("bagroom");
    std::fs::remove_dir_all(run.join("bag")).unwrap();
    std::fs::remove_file(bag::write::part_path(&run, 2)).unwrap();
    std::fs::remove_file(rangesim::output::product_path(&run, "top", 2, ".ply")).unwrap();
    // And frame 1's files all there but its part missing (a run before without --bag).
    std::fs::remove_file(bag::write::part_path(&run, 1)).unwrap();
    let s = render(&scene, &b);
    assert_eq!((s.rendered, s.skipped), (2, 1));
    assert_eq!(std::fs::read(run.join("bag/bag_0.mcap")).unwrap(), whole, "same bag, byte for byte");
    assert_eq!(std::fs::read(run.join("bag/metadata.yaml")).unwrap(), whole_yaml);
    let frames: Vec<u32> = read_bag(&run).iter().filter(|m| m.topic == "/tf").map(|m| m.sequence).collect();
    assert_eq!(frames, [0, 1, 2], "every frame exactly once");

    // Rerun with everything complete: skipped, and the bag rebuilt to the same bytes.
    let s = render(&scene, &b);
    assert_eq!((s.rendered, s.skipped), (0, FRAMES));
    assert_eq!(std::fs::read(run.join("bag/bag_0.mcap")).unwrap(), whole);
    let leftovers: Vec<_> = std::fs::read_dir(&run)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn sensor_names_must_be_ros_names_with_a_bag() {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene(dir.path(), "front-cam");
    let cfg = rangesim::config::load(&scene).unwrap();
    let out = dir.path().join("out");
    let opts = RenderOptions { bag: true, ..RenderOptions::new(&out, Backend::Cpu) };
    let e = render::render(&cfg, &opts).unwrap_err().to_string();
    assert!(e.contains("bagroom.toml") && e.contains("sensor[0].name") && e.contains("front-cam"), "{e}");
    assert!(!out.exists(), "nothing written");
}
