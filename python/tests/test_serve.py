"""Live streaming over the Foxglove WebSocket protocol: `rangesim serve` and `Scene.serve`.

A client (the `websockets` package, speaking the protocol as Foxglove does) subscribes to
`/tf` and the lidar's PointCloud2 and receives messages equal, byte for byte, to the bag's for
the same frames (the same stamps), on channels that carry the bag's schemas. A client that
joins late gets `/tf_static` and the latest of each topic. A port in use and a scene that fails
to load are refused before any server starts.

`RANGESIM_BIN` names the CLI binary.
"""

import asyncio
import json
import os
import socket
import struct
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from websockets.asyncio.client import connect

import rangesim

ROOT = Path(__file__).resolve().parents[2]
BIN = os.environ.get("RANGESIM_BIN", str(ROOT / "target/debug/rangesim"))
SCENE = f"""
name = "live"
[[mesh]]
path = "{ROOT / 'scenes/room.glb'}"
[[sensor]]
name = "scan"
kind = "lidar"
preset = "sick_lms200"
translation = [0.0, 0.0, 0.3]
[trajectory]
rate_hz = 10.0
[[trajectory.keyframe]]
t = 0.0
translation = [0.8, 0.8, 0.0]
[[trajectory.keyframe]]
t = 0.5
translation = [1.3, 0.9, 0.0]
rotation_deg = [0, 0, 20]
"""
TOPICS = ["/tf", "/scan/points"]


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("live") / "live.toml"
    path.write_text(SCENE)
    return path


@pytest.fixture(scope="module")
def bag(scene_file):
    """{topic: {stamp ns: CDR bytes}} and {topic: (type, definition)} of the scene's bag."""
    out = scene_file.parent / "out"
    subprocess.run([BIN, "--quiet", "render", str(scene_file), "--out", str(out), "--backend", "cpu", "--bag"],
                   check=True)
    messages, types = {}, {}
    with Reader(out / "live/bag") as reader:
        for c in reader.connections:
            types[c.topic] = (c.msgtype, c.msgdef.data)
        for c, stamp, raw in reader.messages():
            messages.setdefault(c.topic, {})[stamp] = bytes(raw)
    return messages, types


async def listen(port, topics, count, timeout=60.0, subscribed=None, advertised=()):
    """Subscribes to `topics` and gathers [(stamp ns, bytes)] per topic until each has `count`
    and every topic of `advertised` is advertised (or `timeout` s pass); also returns the
    advertised channels by topic. `subscribed` (an asyncio.Event) is set once every topic's
    subscription has gone out."""
    async with connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], max_size=None) as ws:
        channels, by_sub, got = {}, {}, {t: [] for t in topics}
        deadline = time.monotonic() + timeout
        def done():
            return all(len(v) >= count for v in got.values()) and set(advertised) <= set(channels)

        while not done() and time.monotonic() < deadline:
            try:
                m = await asyncio.wait_for(ws.recv(), max(0.01, deadline - time.monotonic()))
            except asyncio.TimeoutError:
                break
            if isinstance(m, str):
                op = json.loads(m)
                if op["op"] == "advertise":
                    subs = []
                    for ch in op["channels"]:
                        channels[ch["topic"]] = ch
                        if ch["topic"] in topics:
                            by_sub[len(by_sub) + 1] = ch["topic"]
                            subs.append({"id": len(by_sub), "channelId": ch["id"]})
                    if subs:
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                    if subscribed is not None and set(topics) <= set(by_sub.values()):
                        subscribed.set()
            elif m[0] == 0x01:
                sub, stamp = struct.unpack_from("<IQ", m, 1)
                got[by_sub[sub]].append((stamp, bytes(m[13:])))
        return got, channels


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def check_equal_to_the_bag(got, channels, bag, at_least):
    messages, types = bag
    for topic in TOPICS:
        assert len(got[topic]) >= at_least, (topic, len(got[topic]))
        for stamp, data in got[topic]:
            assert messages[topic][stamp] == data, (topic, stamp)
        ch = channels[topic]
        assert (ch["encoding"], ch["schemaEncoding"], ch["schemaName"]) == ("cdr", "ros2msg", types[topic][0])
        assert ch["schema"] == types[topic][1]


def test_rangesim_serve_streams_the_bags_messages(scene_file, bag):
    proc = subprocess.Popen([BIN, "serve", str(scene_file), "--port", "0", "--rate", "20", "--backend", "cpu"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        assert line.startswith("serving live on ws://127.0.0.1:"), line + proc.stderr.read()
        port = int(line.split("ws://127.0.0.1:")[1].split()[0])
        got, channels = asyncio.run(listen(port, TOPICS, 8))
        check_equal_to_the_bag(got, channels, bag, 8)
        # The trajectory loops: every frame's stamp comes round again.
        assert len({s for s, _ in got["/tf"]}) == min(6, len(got["/tf"]))
        # A client that joins now gets /tf_static (frame 0's) and the latest of each topic at once.
        late, _ = asyncio.run(listen(port, ["/tf_static", "/scan/points"], 1, timeout=10.0))
        assert late["/tf_static"][0][1] == next(iter(bag[0]["/tf_static"].values()))
        stamp, data = late["/scan/points"][0]
        assert bag[0]["/scan/points"][stamp] == data
        assert proc.poll() is None
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def test_serve_refuses_a_port_in_use_and_a_bad_scene(scene_file, tmp_path):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        r = subprocess.run([BIN, "serve", str(scene_file), "--port", str(port), "--backend", "cpu"],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode != 0 and f"127.0.0.1:{port} is in use" in r.stderr, r.stderr
        assert r.stdout == ""
    bad = tmp_path / "bad.toml"
    bad.write_text(SCENE.replace('preset = "sick_lms200"', 'preset = "no_such_lidar"'))
    port = free_port()
    r = subprocess.run([BIN, "serve", str(bad), "--port", str(port)], capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and "bad.toml" in r.stderr and "preset" in r.stderr, r.stderr
    assert r.stdout == ""
    with socket.socket() as s:
        s.bind(("127.0.0.1", port))  # nothing was left listening


def test_scene_serve_streams_what_render_at_captures(scene_file, bag):
    scene = rangesim.Scene(scene_file, backend="cpu")
    port = scene.serve(port=0)
    with pytest.raises(OSError, match="is in use"):
        rangesim.Scene(scene_file, backend="cpu").serve(port=port)
    poses, times, velocities = scene.poses, scene.times, scene.velocities

    async def run():
        # Frame 0 makes the channels; the client, subscribing after it, gets it as the latest.
        await asyncio.to_thread(scene.render_at, poses[0], time=times[0], velocity=velocities[0])
        subscribed = asyncio.Event()
        client = asyncio.create_task(listen(port, TOPICS, scene.frames, timeout=30.0, subscribed=subscribed))
        await asyncio.wait_for(subscribed.wait(), 30.0)
        await asyncio.sleep(0.5)  # the server has taken the subscriptions in
        for i in range(1, scene.frames):
            await asyncio.to_thread(scene.render_at, poses[i], time=times[i], velocity=velocities[i])
        return await client

    got, channels = asyncio.run(run())
    check_equal_to_the_bag(got, channels, bag, scene.frames)
    assert sorted(s for s, _ in got["/tf"]) == sorted(bag[0]["/tf"])
    scene.stop_serving()
    with pytest.raises(ConnectionRefusedError):
        socket.create_connection(("127.0.0.1", port), timeout=5).close()


def test_the_rooms_foxglove_layout_finds_its_topics_live():
    """Every topic scenes/room.foxglove.json shows (3D, image and plot panels) is advertised by
    `rangesim serve scenes/room.toml`, with the message type the layout's panels read, beside
    /tf and /tf_static: the layout made for the bag works on the live stream."""
    import re

    layout = json.loads((ROOT / "scenes/room.foxglove.json").read_text())
    used = set()
    for pid, cfg in layout["configById"].items():
        kind = pid.split("!")[0]
        if kind == "3D":
            used |= set(cfg["topics"])
        elif kind == "Image":
            used.add(cfg["imageMode"]["imageTopic"])
        elif kind == "Plot":
            used |= {re.match(r"(/[\w/]+)", p["value"]).group(1) for p in cfg["paths"]}
    proc = subprocess.Popen([BIN, "serve", str(ROOT / "scenes/room.toml"), "--port", "0", "--backend", "cpu"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        port = int(proc.stdout.readline().split("ws://127.0.0.1:")[1].split()[0])
        # The channels appear with frame 0's messages; wait for them (a debug build is slow).
        want = used | {"/tf", "/tf_static"}
        got, channels = asyncio.run(listen(port, ["/tf", "/top/points"], 1, timeout=300.0, advertised=want))
    finally:
        proc.terminate()
        proc.wait(timeout=60)
    assert got["/top/points"], "no frame arrived"
    assert want <= set(channels), want - set(channels)
    types = {"/front/depth/image": "sensor_msgs/msg/Image", "/top/points": "sensor_msgs/msg/PointCloud2",
             "/kinect/points": "sensor_msgs/msg/PointCloud2", "/planar/scan": "sensor_msgs/msg/LaserScan",
             "/sonar/range": "sensor_msgs/msg/Range"}
    for topic, kind in types.items():
        assert channels[topic]["schemaName"] == kind, topic
