"""Closed loop: scenes from text and dicts, frames at poses the caller gives (`render_at`),
objects the caller places, casts against the scene, and the Gymnasium environment.

- `Scene.from_toml` / `from_dict` of the room's file render what the file does, bit for bit.
- `render_at` at the trajectory's own poses (and velocities) equals `render(i)` bit for bit, but
  for the camera's optical flow, which looks a frame ahead (where `render_at` has only the
  velocity it is given): within 1e-6 px.
- The sensors with state (sonar averaging, infrared cadence, wheel odometry), stepped by
  `render_at` along a path of poses, equal a run along a trajectory file of the same poses.
- An object placed by `set_object_pose` is where it was put (its box), moves as it was told (its
  points' velocity), and casts as the same object placed in the scene file does.
- The environment passes Gymnasium's checker, and a robot driven at a wall collides on the step
  the wall's distance gives.
"""

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

import rangesim

ROOT = Path(__file__).resolve().parents[2]
SCENES = ROOT / "scenes"
ROOM = SCENES / "room.toml"


def differ(a, b, where=""):
    """The paths at which two frames (nested dicts of arrays and JSON values) differ in any bit."""
    if isinstance(a, dict):
        assert a.keys() == b.keys(), (where, sorted(a), sorted(b))
        return [p for k in a for p in differ(a[k], b[k], f"{where}/{k}")]
    if isinstance(a, np.ndarray):
        same = a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
        return [] if same else [where]
    return [] if a == b else [where]


@pytest.fixture(scope="module")
def room():
    return rangesim.Scene(ROOM, backend="cpu")


@pytest.fixture(scope="module")
def room_frames(room):
    return [room.render(i) for i in range(room.frames)]


def test_from_toml_and_from_dict_render_what_the_file_does(room_frames):
    text = ROOM.read_text()
    from_text = rangesim.Scene.from_toml(text, base=SCENES, backend="cpu")
    from_dict = rangesim.Scene.from_dict(tomllib.loads(text), base=SCENES, backend="cpu")
    assert from_text.name == from_dict.name == "room"
    assert differ(room_frames[1], from_text.render(1)) == []
    assert differ(room_frames[1], from_dict.render(1)) == []


def test_scenes_from_code_refuse_bad_input_by_name():
    with pytest.raises(ValueError, match=r"<string>.*sensor\[0\].*range"):
        rangesim.Scene.from_toml('[[mesh]]\npath = "room.glb"\n[[sensor]]\nname = "s"\nkind = "lidar"\nrange = 3\n',
                                 base=SCENES)
    with pytest.raises(ValueError, match=r"<string>"):
        rangesim.Scene.from_toml("[[mesh]\n", base=SCENES)
    with pytest.raises(ValueError, match=r"<dict>.*mesh\[0\]\.path.*scenes/nowhere.glb does not exist"):
        rangesim.Scene.from_dict({"mesh": [{"path": "nowhere.glb"}], "sensor": [{"name": "c", "kind": "camera"}]},
                                 base=SCENES)
    with pytest.raises(ValueError, match=r"<dict>.*mesh\[0\].*scale"):
        rangesim.Scene.from_dict({"mesh": [{"path": "room.glb", "scale": "big"}], "sensor": []}, base=SCENES)


def test_render_at_the_trajectorys_poses_equals_render(room, room_frames):
    driven = rangesim.Scene(ROOM, backend="cpu")
    poses, times, velocities = room.poses, room.times, room.velocities
    for i, expected in enumerate(room_frames):
        frame = driven.render_at(poses[i], time=times[i], velocity=velocities[i])
        assert differ(expected, frame) == ["/front/flow"] or differ(expected, frame) == [], i
        flow, want = frame["front"]["flow"], expected["front"]["flow"]
        assert np.array_equal(np.isfinite(flow), np.isfinite(want))
        assert np.nanmax(np.abs(flow - want)) < 1e-6


def test_render_at_takes_poses_as_matrices_and_pairs(room, room_frames):
    p = room.poses[0]
    x, y, z, w = p[3:]
    rotation = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    matrix = np.eye(4)
    matrix[:3, :3], matrix[:3, 3] = rotation, p[:3]
    for pose in (matrix, (p[:3], p[3:])):
        scene = rangesim.Scene(ROOM, backend="cpu")
        frame = scene.render_at(pose, sensors=["top"], velocity=room.velocities[0])
        assert list(frame) == ["top"]
        got, want = frame["top"]["range"], room_frames[0]["top"]["range"]
        assert np.array_equal(np.isfinite(got), np.isfinite(want))
        assert np.nanmax(np.abs(got - want)) < 1e-5


def test_render_at_refuses_bad_input(room):
    scene = rangesim.Scene(ROOM, backend="cpu")
    with pytest.raises(ValueError, match="pose"):
        scene.render_at(np.eye(3))
    with pytest.raises(ValueError, match="rigid transform"):
        scene.render_at(np.diag([2.0, 1.0, 1.0, 1.0]))
    with pytest.raises(ValueError, match="unit quaternion"):
        scene.render_at(([0, 0, 0], [0, 0, 0, 2]))
    with pytest.raises(ValueError, match='no sensor "lidar".*front, top' ):
        scene.render_at(room.poses[0], sensors=["lidar"])
    scene.render_at(room.poses[0], time=1.0)
    with pytest.raises(ValueError, match="not after the last pose"):
        scene.render_at(room.poses[1], time=1.0)
    with pytest.raises(ValueError, match=r'no object "car".*no \[\[object\]\]' ):
        scene.set_object_pose("car", room.poses[0])
    scene.reset()
    scene.render_at(room.poses[1], time=0.5)


def test_stateful_sensors_stepped_by_render_at_equal_a_run_along_the_same_poses(tmp_path):
    # A controller's path: an arc, then a turn on the spot, then straight on.
    steps = [(0.05, 0.3), (0.05, 0.3), (0.0, 0.8), (0.06, 0.0), (0.04, -0.5), (0.05, 0.0)]
    x, y, yaw = 0.8, 0.8, 0.0
    path = [(0.0, x, y, yaw)]
    for i, (v, w) in enumerate(steps):
        yaw += w * 0.1
        x, y = x + v * math.cos(yaw), y + v * math.sin(yaw)
        path.append(((i + 1) / 10, x, y, yaw))
    rows = [f"{t!r} {x!r} {y!r} 0.0 0.0 0.0 {math.sin(a / 2)!r} {math.cos(a / 2)!r}" for t, x, y, a in path]
    (tmp_path / "path.txt").write_text("\n".join(rows) + "\n")
    doc = tomllib.loads(ROOM.read_text())
    doc["mesh"][0]["path"] = str(SCENES / doc["mesh"][0]["path"])
    for s in doc["sensor"]:
        if s["kind"] == "sonar":
            s["average3"] = True
    doc["trajectory"] = {"rate_hz": 10.0, "file": str(tmp_path / "path.txt")}
    doc["run"] = {"frames": len(path), "seed": 3}
    along = rangesim.Scene.from_dict(doc, backend="cpu")
    stepped = rangesim.Scene.from_dict(doc, backend="cpu")
    stateful = ["sonar", "ir", "odom"]
    for i, (t, x, y, a) in enumerate(path):
        want = along.render(i)
        got = stepped.render_at(along.poses[i], time=t, sensors=stateful)
        assert list(got) == stateful
        assert differ({k: want[k] for k in stateful}, got) == [], i
    # The odometry's wheels turned: its estimate left the origin.
    assert abs(got["odom"]["odometry"]["odom"]["x_m"]) > 0.1


def walker_scene(translation=(3.0, 2.0, 0.0)):
    return rangesim.Scene.from_dict({
        "mesh": [{"path": "room.glb"}],
        "object": [{"name": "walker", "path": "pedestrian.obj", "up": "z", "class": "person",
                    "translation": list(translation)}],
        "sensor": [{"name": "scan", "kind": "lidar", "preset": "sick_lms200", "translation": [0.8, 0.8, 1.0]}],
    }, base=SCENES, backend="cpu")


def test_set_object_pose_places_and_moves_an_object():
    still = ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0])
    scene = walker_scene()
    first = scene.render_at(still)
    (walker,) = first["objects"]["objects"]
    assert walker["box"]["centre"] == [3.0, 2.0, 0.875] and walker["velocity_m_s"] == [0.0, 0.0, 0.0]
    yaw = math.radians(30)
    turned = [0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)]
    scene.set_object_pose("walker", ([3.5, 2.5, 0.0], turned), velocity=([1.0, -0.5, 0.0], [0.0, 0.0, 0.0]))
    frame = scene.render_at(still)
    (walker,) = frame["objects"]["objects"]
    centre = np.array(walker["box"]["centre"])
    assert np.allclose(centre[:2], [3.5, 2.5], atol=0.02) and abs(walker["box"]["yaw_rad"] - yaw) < 1e-9
    assert walker["velocity_m_s"] == [1.0, -0.5, 0.0]
    points = frame["scan"]["points"]
    on = points[points["instance"] == walker["instance"]]
    assert len(on) > 5
    assert np.allclose(on["vx"], 1.0, atol=1e-5) and np.allclose(on["vy"], -0.5, atol=1e-5)
    # The same pose written in the scene (the walker baked into the static tree) casts alike.
    placed = walker_scene()
    placed.set_object_pose("walker", ([3.5, 2.5, 0.0], turned))
    moved = placed.render_at(still)["scan"]["range"]
    z = placed.cast(np.array([[0.8, 0.8, 1.0]], np.float32), np.array([[1.0, 0.0, 0.0]], np.float32))
    assert z[0][0] > 0 and z[1].dtype == np.uint16
    baked = rangesim.Scene.from_dict({
        "mesh": [{"path": "room.glb"}],
        "object": [{"name": "walker", "path": "pedestrian.obj", "up": "z", "class": "person",
                    "translation": [3.5, 2.5, 0.0], "rotation_deg": [0.0, 0.0, 30.0]}],
        "sensor": [{"name": "scan", "kind": "lidar", "preset": "sick_lms200", "translation": [0.8, 0.8, 1.0]}],
    }, base=SCENES, backend="cpu").render_at(still)["scan"]["range"]
    assert np.array_equal(np.isfinite(moved), np.isfinite(baked))
    assert np.nanmax(np.abs(moved - baked)) < 1e-4


def test_scene_cast_hits_the_walls_and_objects():
    scene = walker_scene()
    o = np.array([[0.8, 0.8, 1.0], [0.8, 0.8, 1.0]], np.float32)
    towards = np.array([2.2, 1.2, 0.0]) / np.hypot(2.2, 1.2)
    d = np.array([towards, [0.0, 0.0, -1.0]], np.float32)
    distance, instance = scene.cast(o, d)
    # The walker (instance 2, 0.28 × 0.48 m) stands 2.51 m away; the floor is 1 m below.
    assert instance[0] == 2 and 2.5 - 0.3 < distance[0] < 2.51
    assert instance[1] == 1
    assert abs(distance[1] - 1.0) < 1e-5
    with pytest.raises(ValueError, match="one row per ray"):
        scene.cast(o, d[:1])


@pytest.fixture(scope="module")
def robot():
    return rangesim.Scene.from_dict({
        "mesh": [{"path": "room.glb"}],
        "sensor": [{"name": "scan", "kind": "lidar", "preset": "sick_lms200", "fov_deg": 270.0,
                    "translation": [0.0, 0.0, 0.15]}, {"name": "odom", "kind": "odometry"}],
        "trajectory": {"rate_hz": 10.0},
    }, base=SCENES, backend="cpu")


def test_the_environment_passes_gymnasiums_checker(robot):
    from gymnasium.utils.env_checker import check_env

    import rangesim.gym as gym

    env = gym.DiffDriveEnv(robot, goal=(5.0, 3.3), start=(0.8, 0.8, 0.0), max_steps=50)
    check_env(env, skip_render_check=True)
    a, _ = env.reset(seed=0)
    b, _ = env.reset(seed=0)
    assert np.array_equal(a["scan"], b["scan"]) and a["scan"].shape == (541,)


def test_a_robot_driven_at_a_wall_collides_where_the_wall_is(robot):
    import rangesim.gym as gym

    env = gym.DiffDriveEnv(robot, goal=(5.0, 3.3), start=(0.8, 0.83, -math.pi / 2), max_speed=0.5)
    obs, info = env.reset(seed=0)
    wall = robot.cast(np.array([[0.8, 0.83, env.cast_height]], np.float32), np.array([[0, -1, 0]], np.float32))[0][0]
    # The scan's beam straight back (… ahead: the middle one) reads the wall the cast finds.
    assert abs(obs["scan"][obs["scan"].size // 2] - wall) < 0.05
    step = 0.5 * env.dt
    expected = next(k for k in range(1, 100) if wall - step * (k - 1) < step + env.radius)
    for k in range(1, 100):
        obs, reward, terminated, truncated, info = env.step(np.array([0.5, 0.0], np.float32))
        if terminated:
            break
    assert info["collided"] and k == expected and reward < -9
    assert abs(info["pose"][1] - (0.83 - step * (expected - 1))) < 1e-9
    # Odometry integrated the straight run: its x (forward) is the distance travelled.
    assert abs(obs["odometry"][0] - step * (expected - 1)) < 0.02
