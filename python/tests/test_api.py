"""The Python package: shapes and dtypes of every product, frames equal to what the CLI writes
for the same scene and seed (read back through its bag and its PLY files), `cast` equal to
`rangesim cast`, bad input raising the right exception, determinism, and the GIL released
while rendering.

`RANGESIM_BIN` names the CLI binary to compare with.
"""

import os
import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest

import rangesim

ROOT = Path(__file__).resolve().parents[2]
ROOM = ROOT / "scenes/room.toml"
# The room's ring of 8 infrared proximity sensors: per transducer, float64.
IR_PRODUCTS = {k: (np.dtype(np.float64), (8,))
               for k in ["voltage", "distance", "true_depth", "signal", "measured_at", "class", "instance"]}
IR_PRODUCTS["readings"] = (None, None)
BIN = os.environ.get("RANGESIM_BIN", str(ROOT / "target/debug/rangesim"))

PLY_RECORD = np.dtype(
    [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("intensity", "<f4"), ("ring", "<u2"), ("time", "<f4"), ("return", "u1"),
     ("label", "<u2"), ("instance", "<u2"), ("vx", "<f4"), ("vy", "<f4"), ("vz", "<f4"), ("radial_velocity", "<f4")]
)


@pytest.fixture(scope="module")
def scene():
    return rangesim.Scene(ROOM, backend="cpu")


@pytest.fixture(scope="module")
def frames(scene):
    return [frame for _, frame in scene]


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli")
    subprocess.run([BIN, "--quiet", "render", str(ROOM), "--out", str(out), "--backend", "cpu", "--bag"], check=True)
    return out / "room"


def read_ply(path):
    data = path.read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    count = int(next(l.split()[2] for l in data[:end].decode().splitlines() if l.startswith("element vertex")))
    return np.frombuffer(data[end:], dtype=PLY_RECORD, count=count)


def test_scene_description(scene):
    assert (scene.name, scene.frames, len(scene), scene.seed) == ("room", 3, 3, 1)
    kinds = [(s["name"], s["kind"]) for s in scene.sensors]
    assert kinds == [("front", "camera"), ("top", "lidar"), ("planar", "lidar"), ("sonar", "sonar"),
                     ("kinect", "structured_light"), ("ir", "ir_proximity"), ("odom", "odometry")]
    front = scene.sensors[0]
    assert front["parameters"]["fx"] == pytest.approx(320.0) and front["mount"]["translation"] == [0.8, 0.8, 1.2]
    assert scene.poses.shape == (3, 7) and scene.poses.dtype == np.float64
    np.testing.assert_allclose(scene.times, [0.0, 0.1, 0.2])
    # poses.txt's frame 2 (the rig drives a 0.5 m arc east, turning 10° in 1 s: at t = 0.2 s it
    # is 0.1 m along the arc of radius 0.5/(10° in rad) = 2.8648 m, turned 2°).
    r = 0.5 / np.radians(10.0)
    np.testing.assert_allclose(scene.poses[2, :3], [r * np.sin(np.radians(2.0)), r * (1 - np.cos(np.radians(2.0))), 0.0],
                               atol=1e-6)
    np.testing.assert_allclose(scene.poses[2, 5:], [np.sin(np.radians(1.0)), np.cos(np.radians(1.0))], atol=1e-12)


def test_shapes_and_dtypes_of_every_product(frames):
    f32, u16 = np.dtype(np.float32), np.dtype(np.uint16)
    truth = {"semantic": (u16, (480, 640)), "instance": (u16, (480, 640)), "velocity": (f32, (480, 640, 3)),
             "flow": (f32, (480, 640, 2))}
    want = {
        "front": {"depth": (f32, (480, 640)), "range": (f32, (480, 640)), "intensity": (f32, (480, 640)),
                  "normal": (f32, (480, 640, 3)), "depth_mm": (u16, (480, 640)), "material": (u16, (480, 640)),
                  **truth},
        "top": {"range": (f32, (16, 1800)), "intensity": (f32, (16, 1800)), "points": (PLY_RECORD, None)},
        "planar": {"range": (f32, (1, 361)), "intensity": (f32, (1, 361)), "range2": (f32, (1, 361)),
                   "intensity2": (f32, (1, 361)), "points": (PLY_RECORD, None)},
        "sonar": {"range": (f32, (1, 16)), "echo": (f32, (16, 1070)), "ranges": (None, None)},
        "kinect": {"ir": (u16, (480, 640)), "depth_mm": (u16, (480, 640)), "depth": (f32, (480, 640)),
                   "valid": (np.dtype(bool), (480, 640)), **truth},
        "ir": IR_PRODUCTS,
        "odom": {"odometry": (None, None)},
    }
    for frame in frames:
        assert set(frame) == set(want)
        for sensor, products in want.items():
            assert set(frame[sensor]) == set(products), sensor
            for name, (dtype, shape) in products.items():
                a = frame[sensor][name]
                if dtype is not None:
                    assert a.dtype == dtype, (sensor, name, a.dtype)
                if shape is not None:
                    assert a.shape == shape, (sensor, name, a.shape)
        assert len(frame["sonar"]["ranges"]["transducers"]) == 16
        assert len(frame["top"]["points"]) > 20000
        assert set(frame["odom"]["odometry"]["ticks"]) == {"left", "right"}


def test_frames_equal_the_cli_files(frames, cli_run):
    from rosbags.highlevel import AnyReader

    bag = {}
    with AnyReader([cli_run / "bag"]) as reader:
        for conn, t, raw in reader.messages():
            bag.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    for i, frame in enumerate(frames):
        # Float images: the EXR pixels (the bag carries them bit for bit), NaN and inf included.
        for topic, got in [("/front/depth/image", frame["front"]["depth"]),
                           ("/front/intensity/image", frame["front"]["intensity"])]:
            msg = bag[topic][i]
            want = np.frombuffer(msg.data.tobytes(), "<f4").reshape(msg.height, msg.width)
            np.testing.assert_array_equal(got.view(np.uint32), want.view(np.uint32), err_msg=topic)
        for topic, got in [("/kinect/depth/image_raw", frame["kinect"]["depth_mm"]),
                           ("/kinect/ir/image_raw", frame["kinect"]["ir"])]:
            msg = bag[topic][i]
            np.testing.assert_array_equal(got, np.frombuffer(msg.data.tobytes(), "<u2").reshape(480, 640), err_msg=topic)
        for sensor in ["top", "planar"]:
            np.testing.assert_array_equal(frame[sensor]["points"], read_ply(cli_run / sensor / f"{i:06}.ply"))
        readings = [m.range for m in bag["/sonar/range"][16 * i:16 * (i + 1)]]
        np.testing.assert_array_equal(frame["sonar"]["range"][0], np.asarray(readings, np.float32))
        # The odometry: its pose in odom is /odom's; its counts are the run's ticks.csv row.
        odom, msg = frame["odom"]["odometry"], bag["/odom"][i]
        assert (odom["odom"]["x_m"], odom["odom"]["y_m"]) == (msg.pose.pose.position.x, msg.pose.pose.position.y)
        row = (cli_run / "odom" / "ticks.csv").read_text().splitlines()[i + 1].split(",")
        assert [int(row[1]), int(row[2])] == [odom["ticks"]["left"], odom["ticks"]["right"]]


def test_write_is_the_cli_render(scene, cli_run, tmp_path):
    run = Path(scene.write(tmp_path))
    assert run == tmp_path / "room"
    for rel in ["front/000001_depth.exr", "top/000002.ply", "kinect/000000_depth_mm.png", "sonar/000002_ranges.json",
                "manifest.json", "poses.txt"]:
        assert (run / rel).read_bytes() == (cli_run / rel).read_bytes() or rel == "manifest.json", rel
    # The manifests differ only in "bag" (the CLI run wrote one).
    import json

    a, b = json.loads((run / "manifest.json").read_text()), json.loads((cli_run / "manifest.json").read_text())
    assert (a.pop("bag"), b.pop("bag")) == (False, True) and a == b


def test_determinism_and_any_order(scene, frames):
    again = scene.render(1)
    np.testing.assert_array_equal(again["front"]["depth"], frames[1]["front"]["depth"])
    np.testing.assert_array_equal(again["top"]["points"], frames[1]["top"]["points"])
    other = rangesim.Scene(ROOM, backend="cpu")
    later = other.render(2)
    np.testing.assert_array_equal(later["kinect"]["depth"], frames[2]["kinect"]["depth"])
    # The odometry integrates from frame 0, so a fresh scene's frame 2 catches up first.
    assert later["odom"]["odometry"] == frames[2]["odom"]["odometry"]
    seeded = rangesim.Scene(ROOM, backend="cpu", seed=7).render(0)
    assert not np.array_equal(seeded["top"]["points"], frames[0]["top"]["points"]), "the seed reaches the noise"


def test_gil_released_while_rendering(scene):
    count, stop = [0], threading.Event()

    def spin():
        while not stop.is_set():
            count[0] += 1

    t = threading.Thread(target=spin)
    t.start()
    try:
        before = count[0]
        scene.render(0)
        during = count[0] - before
    finally:
        stop.set()
        t.join()
    assert during > 10_000, f"the other thread ran {during} times during a render"


def test_cast_equals_the_cli(tmp_path):
    rng = np.random.default_rng(4)
    # A bumpy 40 x 40 grid of quads, two triangles each.
    n = 41
    x, y = np.meshgrid(np.linspace(-2, 2, n), np.linspace(-2, 2, n))
    z = 0.2 * np.sin(3 * x) * np.cos(2 * y)
    vertices = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1).astype(np.float32)
    i = np.arange(n - 1)
    a = (i[:, None] * n + i[None, :]).ravel()
    faces = np.concatenate([np.stack([a, a + 1, a + n + 1], 1), np.stack([a, a + n + 1, a + n], 1)])
    origins = np.column_stack([rng.uniform(-2.5, 2.5, (5000, 2)), np.full(5000, 1.5)]).astype(np.float32)
    d = np.column_stack([rng.normal(0, 0.4, (5000, 2)), -np.ones(5000)])
    directions = (d / np.linalg.norm(d, axis=1, keepdims=True)).astype(np.float32)

    t, prim = rangesim.cast(vertices, faces, origins, directions)
    assert t.dtype == np.float32 and prim.dtype == np.int64 and t.shape == prim.shape == (5000,)
    assert 0 < np.isfinite(t).sum() < 5000 and np.all((prim >= 0) == np.isfinite(t))

    obj = tmp_path / "grid.obj"
    obj.write_text("".join(f"v {p[0]!r} {p[1]!r} {p[2]!r}\n" for p in vertices.tolist())
                   + "".join(f"f {f[0] + 1} {f[1] + 1} {f[2] + 1}\n" for f in faces.tolist()))
    rays = tmp_path / "rays.f32"
    np.concatenate([origins, directions], axis=1).astype("<f4").tofile(rays)
    out = tmp_path / "t.f32"
    subprocess.run([BIN, "cast", str(obj), "--rays", str(rays), "--out", str(out), "--backend", "cpu"], check=True,
                   capture_output=True)
    np.testing.assert_array_equal(t.view(np.uint32), np.fromfile(out, "<f4").view(np.uint32))

    # Each hit lies on the triangle it names.
    hit = np.isfinite(t)
    p = origins[hit] + t[hit, None] * directions[hit]
    tri = vertices[faces[prim[hit]]]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    assert np.abs(np.einsum("ij,ij->i", p - tri[:, 0], normal)).max() < 1e-4
    t_any, _ = rangesim.cast(vertices, faces, origins, directions, query="any")
    assert np.array_equal(np.isfinite(t_any), hit)


def test_bad_input_raises(tmp_path):
    with pytest.raises(FileNotFoundError, match="nothing.toml"):
        rangesim.Scene(tmp_path / "nothing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text(ROOM.read_text().replace("hfov_deg = 90.0", "hfov_deg = 250.0").replace(
        'path = "room.glb"', f'path = "{ROOT / "scenes/room.glb"}"'))
    with pytest.raises(ValueError, match=r"bad\.toml.*hfov"):
        rangesim.Scene(bad)
    with pytest.raises(ValueError, match="backend"):
        rangesim.Scene(ROOM, backend="quantum")
    scene = rangesim.Scene(ROOM, backend="cpu")
    with pytest.raises(IndexError, match="frame 3"):
        scene.render(3)
    tri = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
    ray = np.array([[0.2, 0.2, 1.0]], np.float32)
    down = np.array([[0, 0, -1.0]], np.float32)
    assert rangesim.cast(tri, [[0, 1, 2]], ray, down)[0][0] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="vertex 3"):
        rangesim.cast(tri, [[0, 1, 3]], ray, down)
    with pytest.raises(ValueError, match="one row per ray"):
        rangesim.cast(tri, [[0, 1, 2]], ray, np.vstack([down, down]))
    with pytest.raises(ValueError, match="non-zero"):
        rangesim.cast(tri, [[0, 1, 2]], ray, [[0, 0, 0]])
    with pytest.raises(ValueError, match="query"):
        rangesim.cast(tri, [[0, 1, 2]], ray, down, query="furthest")


def test_depth_cameras_products_and_their_bag(tmp_path):
    """A stereo pair and a time-of-flight camera from Python: the arrays' shapes and dtypes, and
    the same pixels in the bag the run writes (decoded by rosbags), the right camera's Tx."""
    from rosbags.highlevel import AnyReader

    text = f"""
name = "depth"
[[mesh]]
path = "{ROOT / 'scenes/room.glb'}"
up = "y"
[material."Wall"]
texture = "noise"
texture_scale_m = 0.02
[[sensor]]
name = "d435"
kind = "stereo"
preset = "realsense_d435"
width = 212
height = 120
translation = [0.8, 0.8, 1.2]
rotation_deg = [0.0, 0.0, 30.0]
[[sensor]]
name = "tof"
kind = "tof"
width = 64
height = 53
translation = [0.8, 0.8, 1.1]
rotation_deg = [0.0, 0.0, 30.0]
[run]
frames = 1
"""
    (tmp_path / "depth.toml").write_text(text)
    scene = rangesim.Scene(tmp_path / "depth.toml", backend="cpu")
    frame = scene.render(0)
    d435, tof = frame["d435"], frame["tof"]
    for key, dtype in [("left", np.uint16), ("right", np.uint16), ("depth_mm", np.uint16), ("disparity", np.float32),
                       ("depth", np.float32), ("valid", np.bool_)]:
        assert d435[key].dtype == dtype and d435[key].shape == (120, 212), key
    for key, dtype in [("depth", np.float32), ("amplitude", np.float32), ("depth_mm", np.uint16),
                       ("confidence", np.uint16)]:
        assert tof[key].dtype == dtype and tof[key].shape == (53, 64), key
    valid = d435["valid"]
    assert valid.mean() > 0.3
    # No match: NaN in both; a match outside the reported range keeps its disparity, its depth ±inf.
    assert np.all(np.isfinite(d435["depth"][valid]))
    np.testing.assert_array_equal(np.isnan(d435["depth"]), np.isnan(d435["disparity"]))
    # z = f·b / d wherever a pixel is valid.
    fb = 212 / 2 / np.tan(np.radians(87 / 2)) * 0.05
    np.testing.assert_allclose(d435["depth"][valid], fb / d435["disparity"][valid], rtol=1e-5)
    run = Path(scene.write(tmp_path / "out", bag=True))
    bag = {}
    with AnyReader([run / "bag"]) as reader:
        for conn, t, raw in reader.messages():
            bag.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    for topic, got in [("/d435/left/image_raw", d435["left"]), ("/d435/right/image_raw", d435["right"]),
                       ("/d435/depth/image_raw", d435["depth_mm"]), ("/tof/depth/image_raw", tof["depth_mm"])]:
        msg = bag[topic][0]
        want = np.frombuffer(msg.data.tobytes(), "<u2").reshape(msg.height, msg.width)
        np.testing.assert_array_equal(got, want, err_msg=topic)
    right = bag["/d435/right/camera_info"][0]
    assert right.header.frame_id == "d435_right_optical"
    assert abs(right.p[3] + fb) < 1e-9 and bag["/d435/left/camera_info"][0].p[3] == 0.0


def test_objects_move_and_are_boxed(tmp_path):
    """A scene with a moving [[object]]: its frames carry `objects` (the boxes, as the CLI's
    objects.json has them), and its lidar points on it carry its instance and velocity."""
    floor = "v -1 -30 0\nv 40 -30 0\nv 40 30 0\nv -1 30 0\nf 1 2 3\nf 1 3 4\n"
    box = ("v -0.5 -0.5 -0.5\nv 0.5 -0.5 -0.5\nv 0.5 0.5 -0.5\nv -0.5 0.5 -0.5\n"
           "v -0.5 -0.5 0.5\nv 0.5 -0.5 0.5\nv 0.5 0.5 0.5\nv -0.5 0.5 0.5\n"
           "f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n")
    (tmp_path / "floor.obj").write_text(floor)
    (tmp_path / "box.obj").write_text(box)
    (tmp_path / "s.toml").write_text("""
[[mesh]]
path = "floor.obj"
up = "z"

[[object]]
name = "car"
path = "box.obj"
up = "z"
class = "car"
translation = [5, -3, 0.5]
velocity = [0, 10, 0]

[[sensor]]
name = "scan"
kind = "lidar"
preset = "sick_lms200"
translation = [0, 0, 0.5]

[run]
frames = 2
""")
    scene = rangesim.Scene(tmp_path / "s.toml", backend="cpu")
    for i in range(2):
        frame = scene.render(i)
        car = frame["objects"]["objects"][0]
        assert (car["name"], car["instance"], car["class"]) == ("car", 2, 10)
        np.testing.assert_allclose(car["box"]["centre"], [5, -3 + i, 0.5], atol=1e-9)
        points = frame["scan"]["points"]
        on = points[points["instance"] == 2]
        assert len(on) == car["sensors"]["scan"]["hits"] > 5
        np.testing.assert_allclose(on["vy"], 10.0, atol=1e-5)
        assert set(on["label"]) == {10}


def test_occupancy_grids_as_arrays_in_any_order():
    """scenes/room_mapping.toml's grids through the package: the map_server image as a uint8
    array, P(occupied) as float32 with NaN exactly where the image says unknown-and-never-seen,
    the score as a dict; a fresh scene's frame 4 (the grid fuses every frame before it, so it
    replays them) equals frame 4 rendered in order."""
    path = ROOT / "scenes/room_mapping.toml"
    in_order = rangesim.Scene(path, backend="cpu")
    frames = [in_order.render(i) for i in range(5)]
    grid = frames[4]["lidar_grid"]
    assert grid["grid"].dtype == np.uint8 and grid["probability"].dtype == np.float32
    assert grid["grid"].shape == grid["probability"].shape
    assert set(np.unique(grid["grid"])) <= {0, 205, 254}
    unseen = np.isnan(grid["probability"])
    assert unseen.any() and (grid["grid"][unseen] == 205).all()
    seen = grid["probability"][~unseen]
    assert np.all(grid["grid"][~unseen][seen > 0.65] == 0) and np.all(grid["grid"][~unseen][seen < 0.196] == 254)
    assert grid["score"]["model"] == "log_odds" and grid["score"]["frame"] == 4
    assert frames[4]["sonar_grid"]["score"]["model"] == "murphy"
    jumped = rangesim.Scene(path, backend="cpu").render(4)
    for name in ["sonar_grid", "lidar_grid", "odometry_grid"]:
        np.testing.assert_array_equal(jumped[name]["grid"], frames[4][name]["grid"])
        np.testing.assert_array_equal(jumped[name]["probability"], frames[4][name]["probability"])


def test_light_striper_verdict_tables_and_bag(tmp_path):
    """scenes/box_and_pit.toml through the package: the RGB camera's linear image (H x W x 3),
    the verdict's tables as {column: array} (every red stripe reads flat, obstacle of 0.10 m,
    flat, hole of 0.20 m, flat; the floor 0.8 m below), the grid's crossings, and the profile's
    PointCloud2 in the bag (decoded by rosbags) carrying each point's stripe, segment and class
    as the profile table has them."""
    from rosbags.highlevel import AnyReader

    scene = rangesim.Scene(ROOT / "scenes/box_and_pit.toml", backend="cpu")
    frame = scene.render(0)
    striper = frame["striper"]
    assert striper["image"].shape == (240, 320, 3) and striper["image"].dtype == np.float32
    seg = striper["segments"]
    for k in range(3):
        mine = seg["stripe"] == k
        classes = [c for c in seg["class"][mine] if c != "gap"]
        assert [c for i, c in enumerate(classes) if i == 0 or c != classes[i - 1]] == [
            "flat", "obstacle", "flat", "hole", "flat"], classes
        box = mine & (seg["class"] == "obstacle")
        assert abs(seg["height_m"][box][0] - 0.10) < 0.01
        pit = mine & (seg["class"] == "hole")
        assert abs(seg["height_m"][pit][0] + 0.20) < 0.01
    assert abs(striper["floor"]["offset_m"][0] + 0.8) < 0.005
    crossings = frame["grid"]["crossings"]
    assert len(crossings["stripe"]) == 15 and np.isfinite(crossings["x_m"]).sum() >= 10

    run = Path(scene.write(tmp_path / "out", bag=True))
    with AnyReader([run / "bag"]) as reader:
        conns = [c for c in reader.connections if c.topic == "/striper/profile"]
        msg = reader.deserialize(next(reader.messages(connections=conns))[2], conns[0].msgtype)
    names = [f.name for f in msg.fields]
    assert names == ["x", "y", "z", "stripe", "segment", "class"]
    dtype = np.dtype({"names": names, "formats": ["<f4"] * 3 + ["<u2"] * 3,
                      "offsets": [f.offset for f in msg.fields], "itemsize": msg.point_step})
    cloud = np.frombuffer(bytes(msg.data), dtype=dtype)
    profile = striper["profile"]
    seen = np.isfinite(profile["x_m"])
    assert len(cloud) == seen.sum()
    np.testing.assert_allclose(cloud["x"], profile["x_m"][seen], atol=1e-4)
    np.testing.assert_array_equal(cloud["stripe"], profile["stripe"][seen])
    stripes = profile["kind"][seen] == "stripe"
    np.testing.assert_array_equal(cloud["segment"][stripes], profile["segment"][seen][stripes])
    codes = {"flat": 0, "obstacle": 1, "hole": 2, "gap": 3, "unknown": 4}
    np.testing.assert_array_equal(cloud["class"][stripes], [codes[c] for c in profile["class"][seen][stripes]])
    assert (cloud["segment"][~stripes] == 65535).all()
