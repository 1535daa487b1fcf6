"""The occupancy grids of scenes/room_mapping.toml read back as ROS map_server reads a map: the
YAML with PyYAML, the image with PIL, each pixel turned into free, occupied or unknown by the
format's definition (p = (255 - value) / 255 with negate 0; occupied above occupied_thresh, free
below free_thresh); and the same maps in the bag as nav_msgs/OccupancyGrid, decoded by rosbags,
offered transient-local as map_server offers them.

`RANGESIM_BIN` names the binary (`./dev test` passes the one `cargo test` built).
"""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image
from rosbags.highlevel import AnyReader

ROOT = Path(__file__).resolve().parents[2]
FRAMES = 6
# The log-odds grids need four frames of misses (4 x logit 0.4 = -1.62, P = 0.165) for a cell
# to read free (P < free_thresh 0.196).
GRIDS = ["sonar_grid", "lidar_grid", "odometry_grid"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("mapping")
    binary = os.environ.get("RANGESIM_BIN", str(ROOT / "target/debug/rangesim"))
    subprocess.run(
        [binary, "render", str(ROOT / "scenes/room_mapping.toml"), "--out", str(out), "--frames", str(FRAMES),
         "--backend", "cpu", "--bag", "--quiet"],
        check=True,
    )
    return out / "room_mapping"


def load_map(yaml_path):
    """map_server's loader: the YAML's image, interpreted by its mode, thresholds and negate."""
    meta = yaml.safe_load(yaml_path.read_text())
    image = Image.open(yaml_path.parent / meta["image"])
    assert image.mode == "L"
    value = np.asarray(image, dtype=np.float64)
    p = (255.0 - value) / 255.0 if meta["negate"] == 0 else value / 255.0
    cells = np.full(value.shape, -1, dtype=np.int8)
    cells[p > meta["occupied_thresh"]] = 100
    cells[p < meta["free_thresh"]] = 0
    return meta, value, cells


@pytest.mark.parametrize("grid", GRIDS)
def test_map_server_reads_the_maps(run, grid):
    meta, value, cells = load_map(run / grid / f"{FRAMES - 1:06d}_grid.yaml")
    assert meta["mode"] == "trinary" and meta["resolution"] == pytest.approx(0.05)
    assert meta["occupied_thresh"] == 0.65 and meta["free_thresh"] == 0.196
    assert len(meta["origin"]) == 3 and meta["origin"][2] == 0.0
    assert set(np.unique(value)) <= {0.0, 205.0, 254.0}
    assert (cells == 100).sum() > 20 and (cells == 0).sum() > 500, (cells == 100).sum()
    # Occupied cells lie in the room or its corridor (x -0.1..10.2, y -0.1..4.1), the world
    # position of a pixel taken from the origin and the resolution, the image's first row at the
    # greatest y.
    h, w = value.shape
    rows, cols = np.nonzero(cells == 100)
    x = meta["origin"][0] + (cols + 0.5) * meta["resolution"]
    y = meta["origin"][1] + (h - 1 - rows + 0.5) * meta["resolution"]
    assert x.min() >= -0.15 and x.max() <= 10.25 and y.min() >= -0.15 and y.max() <= 4.15
    score = json.loads((run / grid / f"{FRAMES - 1:06d}_score.json").read_text())
    assert score["cells"] == w * h
    assert (cells != -1).sum() <= score["observed"]


def test_the_bag_holds_the_maps_latched(run):
    with AnyReader([run / "bag"]) as reader:
        conns = {c.topic: c for c in reader.connections}
        for grid in GRIDS:
            c = conns[f"/{grid}/map"]
            assert c.msgtype == "nav_msgs/msg/OccupancyGrid"
            assert c.msgcount == FRAMES
        msgs = {}
        for conn, _, raw in reader.messages(connections=[conns[f"/{g}/map"] for g in GRIDS]):
            msgs.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    meta_text = (run / "bag" / "metadata.yaml").read_text()
    bag_meta = yaml.safe_load(meta_text)
    topics = {t["topic_metadata"]["name"]: t for t in bag_meta["rosbag2_bagfile_information"]["topics_with_message_count"]}
    for grid in GRIDS:
        qos = yaml.safe_load(topics[f"/{grid}/map"]["topic_metadata"]["offered_qos_profiles"])
        assert qos[0]["durability"] == 1 and qos[0]["history"] == 1 and qos[0]["depth"] == 1
        last = msgs[f"/{grid}/map"][-1]
        assert last.header.frame_id == "world"
        info = last.info
        data = np.asarray(last.data, dtype=np.int16).reshape(info.height, info.width)
        assert data.min() >= -1 and data.max() <= 100
        # The same map as the PGM: rows flipped (the message's row 0 is the least y).
        _, value, _ = load_map(run / grid / f"{FRAMES - 1:06d}_grid.yaml")
        flipped = data[::-1]
        assert value.shape == flipped.shape
        assert info.resolution == pytest.approx(0.05)
        assert np.all(flipped[value == 0] >= 65)
        assert np.all(flipped[value == 254] <= 20)
        assert np.all(value[flipped == -1] == 205)


def test_foxglove_layout_shows_the_maps(run):
    layout = json.loads((ROOT / "scenes/room_mapping.foxglove.json").read_text())
    panels = layout["configById"]

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(panels)
    with AnyReader([run / "bag"]) as reader:
        in_bag = {c.topic for c in reader.connections}
    used = set().union(*(set(p["topics"]) for p in panels.values()))
    assert used <= in_bag, used - in_bag
    assert {f"/{g}/map" for g in GRIDS} <= used
