"""A lidar's point files read by Open3D (its tensor point cloud reads every PCD field by name)
and by numpy from SemanticKITTI's documented layout: a box driving at 10 m/s past a VLP-16,
two frames. The readers agree point for point on positions, labels and instances, and the
velocities are the box's.

`RANGESIM_BIN` names the binary (`./dev test` passes the one `cargo test` built).
"""

import os
import subprocess
from pathlib import Path

import numpy as np
import open3d as o3d
import pytest

ROOT = Path(__file__).resolve().parents[2]

SCENE = """
name = "drive"

[[mesh]]
path = "floor.obj"
up = "z"
class = "road"

[[object]]
name = "car"
path = "box.obj"
up = "z"
class = "car"
translation = [6, -4, 0.5]
velocity = [0, 10, 0]

[[sensor]]
name = "top"
kind = "lidar"
preset = "vlp16"
range_noise_m = 0
range_resolution_m = 0
translation = [0, 0, 1.0]

[trajectory]
rate_hz = 10

[run]
frames = 2
"""

FLOOR = "v -30 -30 0\nv 30 -30 0\nv 30 30 0\nv -30 30 0\nf 1 2 3\nf 1 3 4\n"

# A 2 m cube centred on its origin.
BOX = (
    "v -1 -1 -1\nv 1 -1 -1\nv 1 1 -1\nv -1 1 -1\nv -1 -1 1\nv 1 -1 1\nv 1 1 1\nv -1 1 1\n"
    "f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n"
)

CAR, ROAD = 10, 40


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("drive")
    (d / "floor.obj").write_text(FLOOR)
    (d / "box.obj").write_text(BOX)
    (d / "drive.toml").write_text(SCENE)
    binary = os.environ.get("RANGESIM_BIN", str(ROOT / "target/debug/rangesim"))
    out = d / "out"
    subprocess.run([binary, "--quiet", "render", str(d / "drive.toml"), "--out", str(out), "--backend", "cpu"], check=True)
    return out / "drive" / "top"


@pytest.mark.parametrize("frame", [0, 1])
def test_open3d_reads_every_field_and_agrees_with_semantic_kitti(run, frame):
    pcd = o3d.t.io.read_point_cloud(str(run / f"{frame:06}.pcd"))
    names = set(pcd.point)
    for field in ["positions", "intensity", "ring", "time", "return", "label", "instance", "vx", "vy", "vz",
                  "radial_velocity"]:
        assert field in names, f"Open3D sees no {field}: {sorted(names)}"
    xyz = pcd.point["positions"].numpy()
    label = pcd.point["label"].numpy().ravel()
    instance = pcd.point["instance"].numpy().ravel()
    # SemanticKITTI: the .bin holds x y z intensity as f32, the .label one u32 per point, the
    # class in the low 16 bits and the instance in the high 16.
    kitti = np.fromfile(run / f"{frame:06}.bin", dtype="<f4").reshape(-1, 4)
    packed = np.fromfile(run / f"{frame:06}.label", dtype="<u4")
    assert len(kitti) == len(packed) == len(xyz) > 1000
    np.testing.assert_array_equal(kitti[:, :3], xyz)
    np.testing.assert_array_equal(packed & 0xFFFF, label)
    np.testing.assert_array_equal(packed >> 16, instance)
    assert set(np.unique(label)) == {CAR, ROAD}
    # The floor is instance 1, the box 2; the box's points move at its 10 m/s along y (the
    # sensor stands still), the floor's not at all; the radial part is the projection on the
    # beam.
    car = instance == 2
    assert car.sum() > 50 and np.all(label[car] == CAR) and np.all(label[instance == 1] == ROAD)
    v = np.stack([pcd.point[k].numpy().ravel() for k in ("vx", "vy", "vz")], axis=1)
    np.testing.assert_allclose(v[car], np.tile([0.0, 10.0, 0.0], (car.sum(), 1)), atol=1e-4)
    np.testing.assert_allclose(v[~car], 0.0, atol=1e-6)
    beam = xyz / np.linalg.norm(xyz, axis=1, keepdims=True)
    radial = pcd.point["radial_velocity"].numpy().ravel()
    np.testing.assert_allclose(radial, np.sum(v * beam, axis=1), atol=1e-4)
