"""The trajectory fixture of `src/matching/trajectory.rs` re-measured by the real evo.

`tests/data/trajectory/` holds a reference (100 poses with turns, climbs and a roll) and an
estimate (the same motion with scale and heading drift, per-step noise, a rigid offset of its
start, jittered stamps and four dropped poses) as TUM files, and `evo.json`: what evo says about
them, each figure with the `evo_ape` / `evo_rpe` command that gives it. The Rust unit test
`matching::trajectory::tests::fixture_matches_evo` pins rangesim's metrics to `evo.json`; this
file keeps `evo.json` honest: evo's Python API and its command-line tools, run again on the same
two files, must still give the stored figures (relative 1e-9).

Regenerate the fixture and `evo.json` (after a deliberate change, with the evo version pinned in
`requirements.txt`): `python tests/python/test_trajectory_metrics.py --regenerate`.
"""

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

import evo
from evo.core import metrics, sync, transformations
from evo.core.metrics import PoseRelation, Unit
from evo.tools import file_interface

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests/data/trajectory"
STATS = ["rmse", "mean", "median", "std", "min", "max", "sse"]

# Each case: its key in evo.json, the evo command line (run in DATA) and the same through the API.
CASES = [
    {"name": "ape", "tool": "evo_ape", "args": [], "align": False},
    {"name": "ape_aligned", "tool": "evo_ape", "args": ["-a"], "align": True},
    {"name": "rpe_10_frames", "tool": "evo_rpe", "args": ["--delta", "10", "--delta_unit", "f"],
     "delta": 10, "unit": Unit.frames, "pairs_from_reference": False},
    {"name": "rpe_1_m", "tool": "evo_rpe", "args": ["--delta", "1", "--delta_unit", "m"],
     "delta": 1.0, "unit": Unit.meters, "pairs_from_reference": False},
    {"name": "rpe_1_m_pairs_from_reference", "tool": "evo_rpe",
     "args": ["--delta", "1", "--delta_unit", "m", "--pairs_from_reference"],
     "delta": 1.0, "unit": Unit.meters, "pairs_from_reference": True},
]


def command(case):
    return " ".join([case["tool"], "tum", "reference.txt", "estimate.txt", *case["args"]])


def evo_metric(case, ref_path, est_path):
    """What `command(case)` computes, through evo's API: read, associate (nearest stamp within
    0.01 s), align the estimate if asked (SE(3) Umeyama, no scale), then the translation part."""
    ref = file_interface.read_tum_trajectory_file(ref_path)
    est = file_interface.read_tum_trajectory_file(est_path)
    ref, est = sync.associate_trajectories(ref, est, max_diff=0.01)
    if case["tool"] == "evo_ape":
        if case["align"]:
            est.align(ref, correct_scale=False)
        metric = metrics.APE(PoseRelation.translation_part)
    else:
        metric = metrics.RPE(PoseRelation.translation_part, case["delta"], case["unit"], 0.1,
                             all_pairs=False, pairs_from_reference=case["pairs_from_reference"])
    metric.process_data((ref, est))
    return metric, ref.num_poses


def figures(case, ref_path, est_path):
    metric, associated = evo_metric(case, ref_path, est_path)
    stats = metric.get_all_statistics()
    out = {"command": command(case), "pairs": int(len(metric.error))}
    out.update({k: float(stats[k]) for k in STATS})
    if case["tool"] == "evo_rpe":
        out["pair_ends"] = [int(j) for j in metric.delta_ids]
    return out, associated


def evo_json(ref_path, est_path):
    result = {
        "evo_version": evo.__version__,
        "note": "Figures evo gives for reference.txt and estimate.txt; regenerate with "
                "`python tests/python/test_trajectory_metrics.py --regenerate`. pair_ends are "
                "evo's delta_ids: the second index of each RPE pair, in the associated poses.",
        "max_diff_s": 0.01,
        "metrics": {},
    }
    for case in CASES:
        result["metrics"][case["name"]], result["associated_poses"] = figures(case, ref_path, est_path)
    return result


def rot(axis, angle):
    return transformations.rotation_matrix(angle, axis)


def translation(x, y, z):
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


def write_tum(path, stamps, poses):
    with open(path, "w") as f:
        f.write("# timestamp tx ty tz qx qy qz qw\n")
        for t, p in zip(stamps, poses):
            w, x, y, z = transformations.quaternion_from_matrix(p)
            values = [*p[:3, 3], x, y, z, w]
            f.write(f"{t:.6f} " + " ".join(f"{v:.9f}" for v in values) + "\n")


def make_fixture(directory):
    """The two TUM files, from a fixed seed: a 10 m drive at 0.1 m per 0.1 s with a left turn,
    a right turn, a climb and a roll; the estimate integrates the same steps 3 % long, turning
    0.004 rad more per step, with noise (3 mm, 2 mrad per step), from a different start."""
    rng = np.random.default_rng(20240611)
    n = 100
    yaw = np.zeros(n - 1)
    yaw[15:35] = np.pi / 2 / 20
    yaw[50:75] = -0.75 * np.pi / 25
    yaw[85:] = np.pi / 3 / 14
    pitch = np.zeros(n - 1)
    pitch[40:48] = 0.02
    pitch[60:68] = -0.02
    roll = 0.01 * np.sin(np.arange(n - 1) / 7.0)
    steps = [rot([0, 0, 1], yaw[k]) @ rot([0, 1, 0], pitch[k]) @ rot([1, 0, 0], roll[k])
             for k in range(n - 1)]
    forward = 0.1

    ref = [translation(1.0, 2.0, 0.0) @ rot([0, 0, 1], 0.3)]
    est = [translation(-0.5, 1.2, 0.3) @ rot([0, 0, 1], 0.8) @ rot([1, 0, 0], 0.05)]
    for k in range(n - 1):
        ref.append(ref[-1] @ translation(forward, 0, 0) @ steps[k])
        noise_t = rng.normal(0.0, 0.003, 3)
        noise_r = rng.normal(0.0, 0.002, 3)
        est_step = (translation(1.03 * forward + noise_t[0], noise_t[1], noise_t[2]) @ steps[k]
                    @ rot([0, 0, 1], 0.004 + noise_r[0]) @ rot([0, 1, 0], noise_r[1])
                    @ rot([1, 0, 0], noise_r[2]))
        est.append(est[-1] @ est_step)

    stamps = 1700000000.0 + 0.1 * np.arange(n)
    est_stamps = stamps + rng.uniform(-0.004, 0.004, n)
    keep = [i for i in range(n) if i not in (17, 18, 46, 73)]
    write_tum(directory / "reference.txt", stamps, ref)
    write_tum(directory / "estimate.txt", est_stamps[keep], [est[i] for i in keep])


@pytest.fixture(scope="module")
def stored():
    return json.loads((DATA / "evo.json").read_text())


def test_evo_version_is_the_pinned_one(stored):
    assert stored["evo_version"] == evo.__version__, "regenerate evo.json with the pinned evo"


@pytest.mark.parametrize("case", CASES, ids=[c["name"] for c in CASES])
def test_evo_api_still_gives_the_stored_figures(stored, case):
    want = stored["metrics"][case["name"]]
    got, associated = figures(case, DATA / "reference.txt", DATA / "estimate.txt")
    assert associated == stored["associated_poses"] == 96
    assert got["command"] == want["command"]
    assert got["pairs"] == want["pairs"]
    assert got.get("pair_ends") == want.get("pair_ends")
    for k in STATS:
        assert got[k] == pytest.approx(want[k], rel=1e-9, abs=1e-15), k


@pytest.mark.parametrize("case", CASES, ids=[c["name"] for c in CASES])
def test_evo_command_line_gives_the_stored_figures(stored, case, tmp_path):
    """The recorded command itself, run in the fixture folder (HOME is a temporary folder: evo
    writes its settings there on first use)."""
    tool = Path(sys.executable).parent / case["tool"]
    zip_path = tmp_path / "result.zip"
    env = dict(os.environ, HOME=str(tmp_path), MPLBACKEND="Agg")
    argv = command(case).split()[1:]
    subprocess.run([str(tool), *argv, "--silent", "--no_warnings", "--save_results", str(zip_path)],
                   cwd=DATA, env=env, check=True, stdout=subprocess.DEVNULL)
    with zipfile.ZipFile(zip_path) as archive:
        stats = json.loads(archive.read("stats.json"))
    want = stored["metrics"][case["name"]]
    for k in STATS:
        assert stats[k] == pytest.approx(want[k], rel=1e-9, abs=1e-15), k


def test_fixture_is_what_the_generator_makes(tmp_path):
    """The committed TUM files are the seeded generator's output (to the last printed digit, a
    matrix product's rounding aside), so they can be rebuilt."""
    make_fixture(tmp_path)
    for name in ["reference.txt", "estimate.txt"]:
        made, committed = np.loadtxt(tmp_path / name), np.loadtxt(DATA / name)
        assert made.shape == committed.shape, name
        np.testing.assert_allclose(made, committed, rtol=0, atol=2e-9, err_msg=name)


def test_fixture_exercises_alignment_and_association(stored):
    """Guards against a fixture that proves little: alignment must matter, the drift must show,
    and the two ways of choosing metre pairs must differ."""
    m = stored["metrics"]
    assert m["ape"]["rmse"] > 10 * m["ape_aligned"]["rmse"] > 0.05
    assert m["ape"]["pairs"] == m["ape_aligned"]["pairs"] == 96
    assert m["rpe_10_frames"]["pairs"] == 9
    assert m["rpe_1_m"]["pair_ends"] != m["rpe_1_m_pairs_from_reference"]["pair_ends"]


if __name__ == "__main__":
    if sys.argv[1:] != ["--regenerate"]:
        sys.exit(f"usage: python {sys.argv[0]} --regenerate")
    DATA.mkdir(parents=True, exist_ok=True)
    make_fixture(DATA)
    text = json.dumps(evo_json(DATA / "reference.txt", DATA / "estimate.txt"), indent=2)
    (DATA / "evo.json").write_text(text + "\n")
    print(text)
