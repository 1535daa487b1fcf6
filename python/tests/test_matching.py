"""Scan matching from Python, held against the tools users check it with: `rangesim.icp` against
Open3D's `registration_icp` on the same pair of clouds (point to point and point to plane), and
`rangesim.match_run` on the shipped mapping loop against `evo`'s APE and RPE of the TUM files it
writes.

`RANGESIM_BIN` names the CLI binary that renders the loop.
"""

import copy
import os
import subprocess
from pathlib import Path

import numpy as np
import open3d as o3d
import pytest

import rangesim

ROOT = Path(__file__).resolve().parents[2]
BIN = os.environ.get("RANGESIM_BIN", str(ROOT / "target/debug/rangesim"))


def box_room(rng, n=4000):
    """Points on the walls, floor and ceiling of a 6 x 4 x 2.5 m room with a table, seeded."""
    faces = [((0, 6), (0, 4), 0.0, 2), ((0, 6), (0, 4), 2.5, 2), ((0, 4), (0, 2.5), 0.0, 0),
             ((0, 4), (0, 2.5), 6.0, 0), ((0, 6), (0, 2.5), 0.0, 1), ((0, 6), (0, 2.5), 4.0, 1),
             ((2, 3.2), (1, 1.8), 0.75, 2)]
    pts = []
    for (a0, a1), (b0, b1), c, axis in faces:
        m = n // len(faces)
        u, v = rng.uniform(a0, a1, m), rng.uniform(b0, b1, m)
        cols = {2: (u, v, np.full(m, c)), 0: (np.full(m, c), u, v), 1: (u, np.full(m, c), v)}[axis]
        pts.append(np.stack(cols, axis=1))
    return np.concatenate(pts)


def rigid(yaw_deg, pitch_deg, t):
    a, b = np.radians(yaw_deg), np.radians(pitch_deg)
    rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    m = np.eye(4)
    m[:3, :3] = rz @ ry
    m[:3, 3] = t
    return m


def angle_deg(a, b):
    r = a[:3, :3].T @ b[:3, :3]
    return np.degrees(np.arccos(np.clip((np.trace(r) - 1) / 2, -1, 1)))


@pytest.mark.parametrize("metric", ["point_to_point", "point_to_plane"])
def test_icp_agrees_with_open3d(metric):
    rng = np.random.default_rng(7)
    target = box_room(rng)
    truth = rigid(4.0, 1.5, [0.12, -0.08, 0.03])
    # The source: the room seen from the moved pose, with 5 mm noise.
    inv = np.linalg.inv(truth)
    source = target @ inv[:3, :3].T + inv[:3, 3] + rng.normal(0, 0.005, target.shape)
    init = np.eye(4)
    ours = rangesim.icp(source, target, init, max_correspondence=0.3, metric=metric, max_iterations=30,
                        normal_radius=0.5, normal_max_nn=30)

    src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(source))
    tgt = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(target))
    if metric == "point_to_point":
        estimation = o3d.pipelines.registration.TransformationEstimationPointToPoint()
    else:
        tgt.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=0.5, max_nn=30))
        estimation = o3d.pipelines.registration.TransformationEstimationPointToPlane()
    theirs = o3d.pipelines.registration.registration_icp(
        src, tgt, 0.3, init, estimation, o3d.pipelines.registration.ICPConvergenceCriteria(max_iteration=30))

    mine, open3d = ours["transformation"], np.asarray(theirs.transformation)
    assert np.linalg.norm(mine[:3, 3] - open3d[:3, 3]) <= 1e-3, (mine, open3d)
    assert angle_deg(mine, open3d) <= 0.02, (mine, open3d)
    assert abs(ours["fitness"] - theirs.fitness) <= 0.01, (ours["fitness"], theirs.fitness)
    # And both recovered the truth.
    assert np.linalg.norm(mine[:3, 3] - truth[:3, 3]) <= 5e-3
    assert angle_deg(mine, truth) <= 0.1


def test_icp_bad_input_raises():
    with pytest.raises(ValueError, match="source must be N"):
        rangesim.icp(np.zeros((10, 2)), np.zeros((10, 3)), np.eye(4), max_correspondence=0.1)
    with pytest.raises(ValueError, match="max_correspondence"):
        rangesim.icp(np.zeros((10, 3)), np.zeros((10, 3)), np.eye(4), max_correspondence=-1.0)


@pytest.fixture(scope="module")
def loop(tmp_path_factory):
    """The shipped scan-matching loop (a planar lidar and a TurtleBot3's odometry), rendered
    natively."""
    out = tmp_path_factory.mktemp("loop")
    subprocess.run([BIN, "render", str(ROOT / "scenes/room_matching.toml"), "--out", str(out), "--backend", "cpu",
                    "--quiet"], check=True)
    return out / "room_matching"


def test_match_metrics_equal_evo(loop):
    from evo.core import metrics, sync
    from evo.core.metrics import PoseRelation, Unit
    from evo.tools import file_interface

    r = rangesim.match_run(loop, "planar", odometry="odom", backend="cpu")
    m = r["metrics"]
    assert r["icp"].shape == r["truth"].shape == (m["frames"], 8)
    match = loop / "match"
    ref = file_interface.read_tum_trajectory_file(str(match / "trajectory_truth.txt"))
    for name, ours in [("icp", m["icp"]), ("odometry", m["odometry_errors"])]:
        est = file_interface.read_tum_trajectory_file(str(match / f"trajectory_{name}.txt"))
        ref_s, est_s = sync.associate_trajectories(ref, est)
        ape = metrics.APE(PoseRelation.translation_part)
        ape.process_data((ref_s, est_s))
        assert ape.get_statistic(metrics.StatisticsType.rmse) == pytest.approx(ours["ate"]["rmse"], rel=0.01)
        aligned = copy.deepcopy(est_s)
        aligned.align(ref_s, correct_scale=False)
        ape = metrics.APE(PoseRelation.translation_part)
        ape.process_data((ref_s, aligned))
        assert ape.get_statistic(metrics.StatisticsType.rmse) == pytest.approx(ours["ate_aligned"]["rmse"], rel=0.01)
        for key, delta, unit in [("rpe_per_m", 1.0, Unit.meters), ("rpe_per_s", 10, Unit.frames)]:
            rpe = metrics.RPE(PoseRelation.translation_part, delta, unit)
            rpe.process_data((ref_s, est_s))
            assert rpe.get_statistic(metrics.StatisticsType.rmse) == pytest.approx(ours[key]["rmse"], rel=0.01), key
    assert m["icp"]["ate_aligned"]["rmse"] * 5 <= m["odometry_errors"]["ate_aligned"]["rmse"]
