"""The room's bag opened with `rosbags`, a rosbag2 reader that needs no ROS install: every
message of every topic decoded with the definitions embedded in the bag, the topics with their
types and counts, and values checked against the run's files and against each other.

`RANGESIM_BIN` names the binary (`./dev test` passes the one `cargo test` built).
"""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader

from bag_info import info

ROOT = Path(__file__).resolve().parents[2]
FRAMES = 3
SONARS = 16
IRS = 8
EPOCH_NS = 1_704_067_200 * 10**9

# The room rig (scenes/room.toml): camera "front", lidars "top" (VLP-16) and "planar"
# (LMS200), a 16-transducer sonar ring, a Kinect, a ring of 8 infrared proximity sensors "ir"
# and wheel odometry "odom" (which publishes /tf: world -> odom -> base_link).
TOPICS = {
    "/tf_static": ("tf2_msgs/msg/TFMessage", 1),
    "/tf": ("tf2_msgs/msg/TFMessage", FRAMES),
    "/ground_truth/odom": ("nav_msgs/msg/Odometry", FRAMES),
    "/front/depth/image": ("sensor_msgs/msg/Image", FRAMES),
    "/front/depth/camera_info": ("sensor_msgs/msg/CameraInfo", FRAMES),
    "/front/intensity/image": ("sensor_msgs/msg/Image", FRAMES),
    "/top/points": ("sensor_msgs/msg/PointCloud2", FRAMES),
    "/planar/points": ("sensor_msgs/msg/PointCloud2", FRAMES),
    "/planar/scan": ("sensor_msgs/msg/LaserScan", FRAMES),
    "/sonar/range": ("sensor_msgs/msg/Range", FRAMES * SONARS),
    "/kinect/depth/image_raw": ("sensor_msgs/msg/Image", FRAMES),
    "/kinect/depth/camera_info": ("sensor_msgs/msg/CameraInfo", FRAMES),
    "/kinect/ir/image_raw": ("sensor_msgs/msg/Image", FRAMES),
    "/kinect/points": ("sensor_msgs/msg/PointCloud2", FRAMES),
    "/ir/range": ("sensor_msgs/msg/Range", FRAMES * IRS),
    "/odom": ("nav_msgs/msg/Odometry", FRAMES),
}

# The PLY record rangesim writes (src/output/pointcloud/): packed, little-endian.
PLY_RECORD = np.dtype(
    [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("intensity", "<f4"), ("ring", "<u2"), ("time", "<f4"), ("return", "u1"),
     ("label", "<u2"), ("instance", "<u2"), ("vx", "<f4"), ("vy", "<f4"), ("vz", "<f4"), ("radial_velocity", "<f4")]
)
DATATYPES = {2: "u1", 4: "<u2", 7: "<f4"}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("out")
    binary = os.environ.get("RANGESIM_BIN", str(ROOT / "target/debug/rangesim"))
    subprocess.run(
        [binary, "--quiet", "render", str(ROOT / "scenes/room.toml"), "--out", str(out), "--backend", "cpu", "--bag"],
        check=True,
    )
    return out / "room"


@pytest.fixture(scope="module")
def decoded(run):
    """Every message of the bag, decoded: topic → [(log time, message)]."""
    by_topic = {}
    with AnyReader([run / "bag"]) as reader:
        assert reader.connections, "no topics"
        for conn in reader.connections:
            assert conn.msgdef.data, f"{conn.topic} carries no definition"
        for conn, t, raw in reader.messages():
            by_topic.setdefault(conn.topic, []).append((t, reader.deserialize(raw, conn.msgtype)))
    return by_topic


def cloud_array(msg):
    """A PointCloud2's points as a structured array built from its own field list."""
    dtype = np.dtype(
        {
            "names": [f.name for f in msg.fields],
            "formats": [DATATYPES[f.datatype] for f in msg.fields],
            "offsets": [f.offset for f in msg.fields],
            "itemsize": msg.point_step,
        }
    )
    assert msg.row_step == msg.width * msg.point_step
    return np.frombuffer(msg.data.tobytes(), dtype=dtype, count=msg.width)


def read_ply(path):
    data = path.read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode()
    count = int(next(l.split()[2] for l in header.splitlines() if l.startswith("element vertex")))
    return np.frombuffer(data[end:], dtype=PLY_RECORD, count=count)


def test_topics_types_and_counts(run, decoded):
    with Reader(run / "bag") as r:
        found = {c.topic: (c.msgtype, c.msgcount) for c in r.connections}
        assert all(c.ext.serialization_format == "cdr" for c in r.connections)
        assert r.message_count == sum(n for _, n in TOPICS.values())
        static = next(c for c in r.connections if c.topic == "/tf_static")
        assert static.ext.offered_qos_profiles[0].durability.name == "TRANSIENT_LOCAL"
    assert found == TOPICS
    assert {t: len(m) for t, m in decoded.items()} == {t: n for t, (_, n) in TOPICS.items()}
    print("\n" + info(run / "bag"))


def test_stamps_on_the_documented_epoch(decoded):
    for topic, messages in decoded.items():
        for t, msg in messages:
            stamp = msg.transforms[0].header.stamp if topic.startswith("/tf") else msg.header.stamp
            assert stamp.sec * 10**9 + stamp.nanosec == t, topic
            assert (t - EPOCH_NS) % 100_000_000 == 0 and 0 <= t - EPOCH_NS < FRAMES * 10**8, topic


def test_frames(decoded):
    static = decoded["/tf_static"][0][1].transforms
    pairs = {(t.header.frame_id, t.child_frame_id) for t in static}
    for name in ["front", "top", "planar", "sonar", "kinect"]:
        assert ("base_link", name) in pairs
    assert ("front", "front_optical") in pairs and ("kinect", "kinect_optical") in pairs
    assert {(f"sonar", f"sonar_{i}") for i in range(SONARS)} <= pairs
    for _, tf in decoded["/tf"]:
        assert [(t.header.frame_id, t.child_frame_id) for t in tf.transforms] == [("world", "odom"), ("odom", "base_link")]
    frames = {m.header.frame_id for _, m in decoded["/sonar/range"]}
    assert frames == {f"sonar_{i}" for i in range(SONARS)}
    assert {m.header.frame_id for _, m in decoded["/ir/range"]} == {f"ir_{i}" for i in range(IRS)}
    assert {(f"ir", f"ir_{i}") for i in range(IRS)} <= pairs


def quat_mul(a, b):
    """Hamilton product of quaternions (x, y, z, w)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def rotate(q, v):
    """v rotated by the unit quaternion q (x, y, z, w)."""
    p = quat_mul(quat_mul(q, [*v, 0.0]), [-q[0], -q[1], -q[2], q[3]])
    return p[:3]


def test_odometry_chain_is_the_ground_truth(decoded):
    """world -> odom -> base_link on /tf composes to /ground_truth/odom's pose, frame by frame;
    /odom is the odom -> base_link transform, with a covariance."""
    for (_, tf), (_, truth), (_, odom) in zip(decoded["/tf"], decoded["/ground_truth/odom"], decoded["/odom"]):
        a, b = (t.transform for t in tf.transforms)
        qa = [a.rotation.x, a.rotation.y, a.rotation.z, a.rotation.w]
        qb = [b.rotation.x, b.rotation.y, b.rotation.z, b.rotation.w]
        ta = np.array([a.translation.x, a.translation.y, a.translation.z])
        tb = np.array([b.translation.x, b.translation.y, b.translation.z])
        t = ta + rotate(qa, tb)
        q = quat_mul(qa, qb)
        p = truth.pose.pose
        np.testing.assert_allclose(t, [p.position.x, p.position.y, p.position.z], atol=1e-9)
        want = np.array([p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w])
        assert abs(abs(np.dot(q, want)) - 1.0) < 1e-9
        assert (odom.header.frame_id, odom.child_frame_id) == ("odom", "base_link")
        o = odom.pose.pose.position
        np.testing.assert_allclose([o.x, o.y, o.z], tb, atol=1e-12)
        assert odom.pose.covariance[14] == 1e6


def test_lidar_clouds_are_the_ply_points(run, decoded):
    for sensor in ["top", "planar"]:
        for frame, (_, msg) in enumerate(decoded[f"/{sensor}/points"]):
            assert msg.header.frame_id == sensor
            cloud = cloud_array(msg)
            ply = read_ply(run / sensor / f"{frame:06}.ply")
            assert len(cloud) == len(ply) > 0
            for field in PLY_RECORD.names:
                np.testing.assert_array_equal(cloud[field], ply[field], err_msg=f"{sensor} {frame} {field}")
    # The VLP-16: 16 rings, a 0.1 s turn.
    rings = cloud_array(decoded["/top/points"][0][1])["ring"]
    assert set(np.unique(rings)) == set(range(16))


def test_semantic_kitti_labels(run):
    """The `.label` files as SemanticKITTI's documented format reads them (numpy.fromfile of
    uint32; class = label & 0xFFFF, instance = label >> 16, as semantic-kitti-api's laserscan.py
    does): one per point of the `.bin`, equal to the PLY's label and instance, every class one
    the manifest lists, and the room's surfaces among them."""
    manifest = json.loads((run / "manifest.json").read_text())
    ids = {c["id"]: c["name"] for c in manifest["classes"]}
    for sensor in ["top", "planar"]:
        for frame in range(FRAMES):
            raw = np.fromfile(run / sensor / f"{frame:06}.label", dtype=np.uint32)
            scan = np.fromfile(run / sensor / f"{frame:06}.bin", dtype=np.float32).reshape(-1, 4)
            ply = read_ply(run / sensor / f"{frame:06}.ply")
            assert len(raw) == len(scan) == len(ply) > 0
            np.testing.assert_array_equal(raw & 0xFFFF, ply["label"])
            np.testing.assert_array_equal(raw >> 16, ply["instance"])
            assert set(np.unique(raw & 0xFFFF)) <= set(ids), f"{sensor} {frame}: classes outside the manifest"
            assert (raw >> 16).min() >= 1, f"{sensor} {frame}: every return hit a scene entry"
    names = {ids[c] for c in np.unique(np.fromfile(run / "top/000000.label", dtype=np.uint32) & 0xFFFF)}
    # The VLP-16 at 1.5 m sees the walls and the ceiling (its lowest ring, −15°, meets the floor
    # only beyond 5.6 m, outside the room).
    assert {"wall", "ceiling"} <= names, names


def test_camera_images_and_info(decoded):
    for _, msg in decoded["/front/depth/image"]:
        depth = np.frombuffer(msg.data.tobytes(), "<f4").reshape(msg.height, msg.width)
        assert (msg.encoding, msg.width, msg.height, msg.header.frame_id) == ("32FC1", 640, 480, "front_optical")
        finite = depth[np.isfinite(depth)]
        assert finite.size > 0.9 * depth.size and 0.3 < finite.min() and finite.max() < 20.0
    info = decoded["/front/depth/camera_info"][0][1]
    # 640 px over 90°: fx = 320; the principal point half a pixel less than rangesim's 320, 240.
    np.testing.assert_allclose(info.k, [320, 0, 319.5, 0, 320, 239.5, 0, 0, 1], atol=1e-9)
    assert info.distortion_model == "plumb_bob" and list(info.d) == [0.0] * 5


def test_kinect_points_lie_on_its_depth_image(decoded):
    for (_, img), (_, info), (_, pts) in zip(
        decoded["/kinect/depth/image_raw"], decoded["/kinect/depth/camera_info"], decoded["/kinect/points"]
    ):
        assert (img.encoding, img.header.frame_id, pts.header.frame_id) == ("16UC1", "kinect_optical", "kinect_optical")
        mm = np.frombuffer(img.data.tobytes(), "<u2").reshape(img.height, img.width)
        cloud = cloud_array(pts)
        assert 0 < len(cloud) <= np.count_nonzero(mm)
        # Project each point with the camera info: it lands on a valid pixel of the same depth.
        fx, cx, fy, cy = info.k[0], info.k[2], info.k[4], info.k[5]
        u = np.rint(cloud["x"] / cloud["z"] * fx + cx).astype(int)
        v = np.rint(cloud["y"] / cloud["z"] * fy + cy).astype(int)
        np.testing.assert_allclose(mm[v, u] / 1000.0, cloud["z"], atol=0.0006)


def test_planar_scan_matches_its_cloud(decoded):
    for (_, scan), (_, pts) in zip(decoded["/planar/scan"], decoded["/planar/points"]):
        ranges = np.asarray(scan.ranges)
        assert len(ranges) == 361 and not np.isnan(ranges).any(), "REP 117: no NaN for 'no return'"
        first = cloud_array(pts)
        first = first[first["return"] == 0]
        assert np.count_nonzero(np.isfinite(ranges)) == len(first)
        # Ranges are the first returns' distances (the beam's angle gives the direction).
        np.testing.assert_allclose(
            np.sort(ranges[np.isfinite(ranges)]),
            np.sort(np.hypot(np.hypot(first["x"], first["y"]), first["z"])),
            rtol=1e-5,
        )


def test_sonar_readings(decoded):
    for _, r in decoded["/sonar/range"]:
        assert r.radiation_type == 0 and 0.40 < r.min_range < 0.41 and r.max_range == pytest.approx(10.7)
        assert r.range == np.inf or r.min_range <= r.range <= r.max_range
    assert any(np.isfinite(r.range) for _, r in decoded["/sonar/range"])


def test_foxglove_layout_shows_the_bag(decoded):
    """scenes/room.foxglove.json: every panel in its tree is configured, and every topic and
    sonar frame it plots is one the room's bag has."""
    import json
    import re

    layout = json.loads((ROOT / "scenes/room.foxglove.json").read_text())
    panels = layout["configById"]

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(panels)
    used = set()
    for pid, cfg in panels.items():
        kind = pid.split("!")[0]
        if kind == "3D":
            used |= set(cfg["topics"])
            assert cfg["followTf"] == "base_link"
        elif kind == "Image":
            used.add(cfg["imageMode"]["imageTopic"])
        elif kind == "Plot":
            for p in cfg["paths"]:
                topic, frame, field = re.fullmatch(r'(/[\w/]+)\{header\.frame_id=="(\w+)"\}\.(\w+)', p["value"]).groups()
                used.add(topic)
                assert any(m.header.frame_id == frame for _, m in decoded[topic]), frame
                assert hasattr(decoded[topic][0][1], field)
    assert used <= set(TOPICS), used - set(TOPICS)
    assert {"/top/points", "/kinect/points", "/front/depth/image", "/sonar/range"} <= used


def test_ir_proximity_ranges_decode(tmp_path):
    """A ring of three GP2Y0A21YK IR proximity sensors in the room: its INFRARED Range
    messages decode with rosbags, one per transducer per frame in frames ir_0..ir_2, with the
    datasheet's 10–80 cm and a 4° field of view, and the same distances as readings.csv."""
    scene = tmp_path / "ir.toml"
    scene.write_text(
        f"""name = "irroom"
[[mesh]]
path = "{ROOT / 'scenes/room.glb'}"
up = "y"
[[sensor]]
name = "ir"
kind = "ir_proximity"
translation = [0.8, 0.8, 0.4]
ring = {{ count = 3, radius_m = 0.1 }}
[run]
frames = 2
"""
    )
    binary = os.environ.get("RANGESIM_BIN", str(ROOT / "target/debug/rangesim"))
    out = tmp_path / "out"
    subprocess.run([binary, "--quiet", "render", str(scene), "--out", str(out), "--backend", "cpu", "--bag"], check=True)
    with AnyReader([out / "irroom" / "bag"]) as reader:
        conns = [c for c in reader.connections if c.topic == "/ir/range"]
        assert [c.msgtype for c in conns] == ["sensor_msgs/msg/Range"]
        ranges = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections=conns)]
    assert len(ranges) == 2 * 3
    for i, r in enumerate(ranges):
        assert r.radiation_type == 1 and r.header.frame_id == f"ir_{i % 3}"
        assert (r.min_range, r.max_range) == (pytest.approx(0.1), pytest.approx(0.8))
        assert r.field_of_view == pytest.approx(np.radians(4.0))
    for frame in range(2):
        csv = np.genfromtxt(out / "irroom" / "ir" / f"{frame:06}_readings.csv", delimiter=",", names=True)
        got = np.array([r.range for r in ranges[3 * frame : 3 * frame + 3]], np.float32)
        np.testing.assert_allclose(got, csv["distance_m"].astype(np.float32), atol=1e-4)


def test_objects_markers_decode(tmp_path):
    """A moving [[object]] in a bag: /objects is a visualization_msgs/MarkerArray that rosbags
    decodes with the bag's Humble definition; per frame a delete-all, the object's box (its
    objects.json centre, orientation and size, in the world frame) and its name above it."""
    box = ("v -0.5 -0.5 -0.5\nv 0.5 -0.5 -0.5\nv 0.5 0.5 -0.5\nv -0.5 0.5 -0.5\n"
           "v -0.5 -0.5 0.5\nv 0.5 -0.5 0.5\nv 0.5 0.5 0.5\nv -0.5 0.5 0.5\n"
           "f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n")
    (tmp_path / "box.obj").write_text(box)
    scene = tmp_path / "cars.toml"
    scene.write_text(
        f"""[[mesh]]
path = "{ROOT / 'scenes/room.glb'}"
up = "y"
[[object]]
name = "cart"
path = "box.obj"
up = "z"
class = "car"
scale = [2, 1, 1]
translation = [2, 1, 0.5]
velocity = [0.5, 0, 0]
angular_velocity_deg = [0, 0, 30]
[[sensor]]
name = "top"
kind = "lidar"
preset = "vlp16"
translation = [0.8, 0.8, 1.5]
[run]
frames = 3
"""
    )
    binary = os.environ.get("RANGESIM_BIN", str(ROOT / "target/debug/rangesim"))
    out = tmp_path / "out"
    subprocess.run([binary, "--quiet", "render", str(scene), "--out", str(out), "--backend", "cpu", "--bag"], check=True)
    with AnyReader([out / "cars" / "bag"]) as reader:
        conns = [c for c in reader.connections if c.topic == "/objects"]
        assert [c.msgtype for c in conns] == ["visualization_msgs/msg/MarkerArray"]
        arrays = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections=conns)]
    assert len(arrays) == 3
    for frame, arr in enumerate(arrays):
        doc = json.loads((out / "cars" / "objects" / f"{frame:06}.json").read_text())
        cart = doc["objects"][0]
        reset, cube, label = arr.markers
        assert reset.action == 3 and cube.type == 1 and label.type == 9 and label.text == "cart"
        assert cube.header.frame_id == "world" and cube.id == cart["instance"] == 2
        p, q = cube.pose.position, cube.pose.orientation
        np.testing.assert_allclose([p.x, p.y, p.z], cart["box"]["centre"], atol=1e-9)
        np.testing.assert_allclose([q.x, q.y, q.z, q.w], cart["box"]["quaternion_xyzw"], atol=1e-12)
        np.testing.assert_allclose([cube.scale.x, cube.scale.y, cube.scale.z], [2, 1, 1], atol=1e-6)
        np.testing.assert_allclose(cart["box"]["centre"], [2 + 0.05 * frame, 1, 0.5], atol=1e-9)
        assert cart["box"]["yaw_rad"] == pytest.approx(np.radians(3.0 * frame))


def test_street_scene_and_its_layout(tmp_path):
    """scenes/street.toml, one frame with its bag: every [[object]] is boxed in objects.json
    and seen by the HDL-64E, the roof points name the cars and people (SemanticKITTI's car 10
    and person 30), and every topic of scenes/street.foxglove.json is in the bag."""
    binary = os.environ.get("RANGESIM_BIN", str(ROOT / "target/debug/rangesim"))
    out = tmp_path / "out"
    subprocess.run([binary, "--quiet", "render", str(ROOT / "scenes/street.toml"), "--out", str(out), "--frames", "1",
                    "--backend", "cpu", "--bag"], check=True)
    run = out / "street"
    doc = json.loads((run / "objects" / "000000.json").read_text())
    names = {o["name"]: o for o in doc["objects"]}
    assert set(names) == {"car_east", "car_west", "car_turning", "walker_south", "walker_north", "walker_crossing"}
    assert all(o["sensors"]["roof"]["hits"] > 0 for o in names.values()), {n: o["sensors"]["roof"] for n, o in names.items()}
    ply = read_ply(run / "roof" / "000000.ply")
    for o in names.values():
        on = ply[ply["instance"] == o["instance"]]
        assert len(on) == o["sensors"]["roof"]["hits"]
        assert set(on["label"]) == {o["class"]} and o["class"] in (10, 30)
    layout = json.loads((ROOT / "scenes/street.foxglove.json").read_text())
    with AnyReader([run / "bag"]) as reader:
        topics = {c.topic for c in reader.connections}
    used = set()
    for pid, cfg in layout["configById"].items():
        used |= set(cfg.get("topics", {})) | ({cfg["imageMode"]["imageTopic"]} if "imageMode" in cfg else set())
    assert "/objects" in used and used <= topics, used - topics
