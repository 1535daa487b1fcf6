#!/usr/bin/env python3
"""rangesim's native CPU ray caster against two peers: Mitsuba 3 and Open3D (Embree 4).

All three tools cast the same rays against the same meshes (written as OBJ files into the
work folder), in one run, with the rounds interleaved: in every round, for every workload,
rangesim, Mitsuba and Open3D in turn. It prints markdown tables: the throughput (Mrays/s),
the acceleration-structure build times and the agreement of the distances (watertightness).

Workloads:
  room     scenes/room.glb (converted to OBJ here, node transforms applied, glTF's y-up frame
           kept), a 640 x 480 pinhole camera (hfov 90 deg) standing in the room, and an
           HDL-64E-like scan (64 beams, +2.0 .. -24.8 deg, 2048 azimuths, azimuth-major).
  terrain  a deterministic ~1M-triangle ridged heightfield, 200 m x 200 m, z up, with the
           same two ray sets from near the ground at its centre.
  --mesh   extra OBJ meshes, cast by a camera looking at them, for the accuracy check only.

Each peer runs in its own persistent worker process (both embed Embree), which loads every
mesh once and then answers cast requests; its timed region is the cast only (see
MitsubaPeer and Open3DPeer). rangesim runs as `rangesim cast --backend cpu --repeat K` once
per round and workload, told the rays' layout (`--image-width 640` for the camera, 64 for the
scan, whose image rows are its firing columns; `--tile-width 8`), and reports its own cast
and build times. --threads sets Dr.Jit's pool, Open3D's nthreads and RAYON_NUM_THREADS.
A round's figure for a tool is its best of the K casts; the table gives the best round and,
in brackets, the slowest and the fastest.

Run from anywhere:
  .peers/bin/python benches/peers/peers.py [--rangesim target/release/rangesim] [--baseline OLD]
      [--rounds 5] [--repeat 3] [--threads 2] [--mesh bunny.obj] [--json out.json] [--quick]

Installing the peers:
  python3 -m venv .peers && .peers/bin/pip install mitsuba drjit open3d-cpu numpy
  Debian packages: libusb-1.0-0 (open3d needs it) and an LLVM shared library of version 17 or
  newer for Mitsuba's llvm variant (on Debian 12: libllvm19, which Dr.Jit finds by itself; set
  DRJIT_LIBLLVM_PATH otherwise). With LLVM 15 or 16, Dr.Jit 1.5 aborts on its first kernel
  that takes a min or max ("LLVM ERROR: Cannot select: ... fminimum").
"""

import argparse
import base64
import json
import math
import os
import platform
import struct
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

INSTALL = __doc__[__doc__.index("Installing the peers:"):].rstrip()
REPO = Path(__file__).resolve().parents[2]

try:
    import numpy as np
except ImportError as e:  # reported by main(), after --help had its chance
    np, NUMPY_ERROR = None, e

# Ray sets, shared by every mesh.
CAMERA_W, CAMERA_H, CAMERA_HFOV_DEG = 640, 480, 90.0
SCAN_BEAMS, SCAN_AZIMUTHS = 64, 2048
SCAN_TOP_DEG, SCAN_BOTTOM_DEG = 2.0, -24.8
TILE_WIDTH = 8

# Terrain: a heightfield of TERRAIN_QUADS quads, two triangles each, over TERRAIN_SIZE_M.
TERRAIN_QUADS = (708, 707)
TERRAIN_SIZE_M = 200.0

# Accuracy: distances that differ by more than this, relative, count as different.
REL_TOL = 1e-4
TARGET = 1e-4  # the accepted fraction of differing rays

TOOLS = ("open3d", "mitsuba", "rangesim")
TOOL_HEADERS = {"open3d": "Open3D / Embree", "mitsuba": "Mitsuba coherent",
                "rangesim": "rangesim CPU backend", "baseline": "rangesim baseline"}


# --------------------------------------------------------------------------------------------
# Meshes
# --------------------------------------------------------------------------------------------

GLB_MAGIC, GLB_JSON, GLB_BIN = 0x46546C67, 0x4E4F534A, 0x004E4942
GLTF_DTYPES = {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
GLTF_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


def read_glb(path):
    """The triangles of a binary glTF file in its own (scene) coordinates: (vertices float32
    N x 3, triangles int64 M x 3). Node transforms (`matrix` or TRS) are applied from the
    default scene's root nodes down; only triangle-list primitives (mode 4 or absent) count,
    indexed or not. No up-axis change."""
    data = Path(path).read_bytes()
    magic, _version, length = struct.unpack_from("<III", data, 0)
    if magic != GLB_MAGIC:
        raise ValueError(f"{path}: not a binary glTF file")
    doc, bin_chunk, off = None, None, 12
    while off + 8 <= length:
        size, kind = struct.unpack_from("<II", data, off)
        chunk = data[off + 8: off + 8 + size]
        off += 8 + size
        if kind == GLB_JSON:
            doc = json.loads(chunk)
        elif kind == GLB_BIN and bin_chunk is None:
            bin_chunk = chunk
    if doc is None:
        raise ValueError(f"{path}: no JSON chunk")

    buffers = []
    for buf in doc.get("buffers", []):
        uri = buf.get("uri")
        if uri is None:
            buffers.append(bin_chunk)
        elif uri.startswith("data:"):
            buffers.append(base64.b64decode(uri.split(",", 1)[1]))
        else:
            buffers.append((Path(path).parent / uri).read_bytes())

    def accessor(index):
        acc = doc["accessors"][index]
        if "sparse" in acc:
            raise NotImplementedError(f"{path}: sparse accessor {index}")
        dtype = np.dtype(GLTF_DTYPES[acc["componentType"]])
        ncomp = GLTF_COMPONENTS[acc["type"]]
        count = acc["count"]
        if "bufferView" not in acc:
            return np.zeros((count, ncomp), dtype)
        view = doc["bufferViews"][acc["bufferView"]]
        stride = view.get("byteStride") or ncomp * dtype.itemsize
        start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        buf = buffers[view["buffer"]]
        arr = np.ndarray((count, ncomp), dtype, buffer=buf, offset=start,
                         strides=(stride, dtype.itemsize))
        return arr.copy()

    def local_matrix(node):
        if "matrix" in node:
            return np.array(node["matrix"], np.float64).reshape(4, 4).T  # column-major
        x, y, z, w = node.get("rotation", (0.0, 0.0, 0.0, 1.0))
        rot = np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ])
        m = np.eye(4)
        m[:3, :3] = rot * np.array(node.get("scale", (1.0, 1.0, 1.0)))[None, :]
        m[:3, 3] = node.get("translation", (0.0, 0.0, 0.0))
        return m

    nodes = doc.get("nodes", [])
    if doc.get("scenes"):
        roots = doc["scenes"][doc.get("scene", 0)].get("nodes", [])
    else:  # no scene: every node that is nobody's child
        children = {c for n in nodes for c in n.get("children", [])}
        roots = [i for i in range(len(nodes)) if i not in children]

    verts, tris, base, skipped = [], [], 0, 0
    stack = [(i, np.eye(4)) for i in reversed(roots)]
    while stack:
        index, parent = stack.pop()
        node = nodes[index]
        world = parent @ local_matrix(node)
        if "mesh" in node:
            for prim in doc["meshes"][node["mesh"]]["primitives"]:
                if prim.get("mode", 4) != 4:
                    skipped += 1
                    continue
                pos = accessor(prim["attributes"]["POSITION"]).astype(np.float64)
                pos = pos @ world[:3, :3].T + world[:3, 3]
                if "indices" in prim:
                    idx = accessor(prim["indices"]).reshape(-1).astype(np.int64)
                else:
                    idx = np.arange(len(pos), dtype=np.int64)
                idx = idx[: len(idx) // 3 * 3].reshape(-1, 3)
                verts.append(pos)
                tris.append(idx + base)
                base += len(pos)
        for child in reversed(node.get("children", [])):
            stack.append((child, world))
    if skipped:
        print(f"note: {path}: {skipped} non-triangle primitive(s) left out", file=sys.stderr)
    if not tris:
        raise ValueError(f"{path}: no triangles")
    return np.concatenate(verts).astype(np.float32), np.concatenate(tris)


def read_obj(path):
    """Vertex positions and triangles of an OBJ file (polygons fan-triangulated, negative
    indices resolved); everything but `v` and `f` is ignored."""
    verts, tris = [], []
    with open(path, "r", errors="replace") as f:
        for line in f:
            if line.startswith("v "):
                verts.append([float(v) for v in line.split()[1:4]])
            elif line.startswith("f "):
                idx = [int(tok.split("/")[0]) for tok in line.split()[1:]]
                idx = [i - 1 if i > 0 else len(verts) + i for i in idx]
                tris.extend((idx[0], idx[k], idx[k + 1]) for k in range(1, len(idx) - 1))
    return np.array(verts, np.float32).reshape(-1, 3), np.array(tris, np.int64).reshape(-1, 3)


def write_obj(path, verts, tris, comment):
    """Writes an OBJ file whose coordinates read back as exactly `verts` (float32, %.9g)."""
    with open(path, "w") as f:
        f.write(f"# {comment}\n")
        f.write(("v %.9g %.9g %.9g\n" * len(verts)) % tuple(verts.astype(np.float64).ravel().tolist()))
        f.write(("f %d %d %d\n" * len(tris)) % tuple((tris + 1).ravel().tolist()))


def terrain_height(x, y):
    """Ridged heights (metres) over the plane: sums of sharpened 1 - |sin| ridges at four
    orientations and scales, the largest modulated so the ridge lines rise and fall."""
    layers = (  # amplitude m, wavelength m, orientation deg, phase
        (9.0, 64.0, 17.0, 0.4),
        (5.0, 27.0, 74.0, 1.1),
        (2.5, 11.0, 131.0, 2.3),
        (0.8, 4.3, 43.0, 0.7),
    )
    h = np.zeros(np.broadcast(x, y).shape)
    for k, (amp, wavelength, angle, phase) in enumerate(layers):
        a = math.radians(angle)
        u = x * math.cos(a) + y * math.sin(a)
        ridge = (1.0 - np.abs(np.sin(math.pi * u / wavelength + phase))) ** 2
        if k == 0:
            ridge = ridge * (0.65 + 0.35 * np.sin(x / 37.0) * np.cos(y / 53.0))
        h += amp * ridge
    return h


def make_terrain():
    nx, ny = TERRAIN_QUADS
    half = TERRAIN_SIZE_M / 2
    xs = np.linspace(-half, half, nx + 1)
    ys = np.linspace(-half, half, ny + 1)
    gx, gy = np.meshgrid(xs, ys)  # row j = y index, column i = x index
    verts = np.stack([gx, gy, terrain_height(gx, gy)], -1).reshape(-1, 3).astype(np.float32)
    j, i = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
    v00 = (j * (nx + 1) + i).ravel()
    v10, v01, v11 = v00 + 1, v00 + nx + 1, v00 + nx + 2
    tris = np.concatenate([np.stack([v00, v10, v11], -1), np.stack([v00, v11, v01], -1)])
    return verts, tris.astype(np.int64)


# --------------------------------------------------------------------------------------------
# Rays
# --------------------------------------------------------------------------------------------

def unit(v):
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def look(yaw_deg, pitch_deg):
    """A unit direction in a z-up frame: yaw from +x towards +y, pitch up from horizontal."""
    y, p = math.radians(yaw_deg), math.radians(pitch_deg)
    return np.array([math.cos(p) * math.cos(y), math.cos(p) * math.sin(y), math.sin(p)])


def camera_rays(eye, forward, up_hint):
    """Pinhole camera, CAMERA_W x CAMERA_H, square pixels, horizontal FOV CAMERA_HFOV_DEG, rays
    through the pixel centres, row-major from the top-left (index = y * CAMERA_W + x)."""
    f = unit(forward)
    r = unit(np.cross(f, up_hint))
    u = np.cross(r, f)
    half_w = math.tan(math.radians(CAMERA_HFOV_DEG) / 2)
    half_h = half_w * CAMERA_H / CAMERA_W
    px = ((np.arange(CAMERA_W) + 0.5) / CAMERA_W * 2 - 1) * half_w
    py = (1 - (np.arange(CAMERA_H) + 0.5) / CAMERA_H * 2) * half_h
    gx, gy = np.meshgrid(px, py)
    d = unit(f + gx[..., None] * r + gy[..., None] * u).reshape(-1, 3)
    return np.concatenate([np.broadcast_to(np.asarray(eye, np.float64), d.shape), d], 1)


def scan_rays(origin):
    """HDL-64E-like scan in a z-up frame: SCAN_BEAMS elevations evenly from SCAN_TOP_DEG down to
    SCAN_BOTTOM_DEG, SCAN_AZIMUTHS azimuths over 360 deg, azimuth-major (index = az * 64 + beam)."""
    el = np.radians(np.linspace(SCAN_TOP_DEG, SCAN_BOTTOM_DEG, SCAN_BEAMS))
    az = np.arange(SCAN_AZIMUTHS) * (2 * math.pi / SCAN_AZIMUTHS)
    a, e = np.meshgrid(az, el, indexing="ij")
    d = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1).reshape(-1, 3)
    return np.concatenate([np.broadcast_to(np.asarray(origin, np.float64), d.shape), d], 1)


def zup_to_yup(rays):
    """Rays from the z-up world frame (x east, y north) into glTF's y-up frame: (x, z, -y)."""
    m = np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]], np.float64)
    return np.concatenate([rays[:, :3] @ m.T, rays[:, 3:] @ m.T], 1)


def save_rays(path, rays):
    np.ascontiguousarray(rays, dtype="<f4").tofile(path)


def load_rays(path):
    return np.fromfile(path, dtype="<f4").reshape(-1, 6)


# --------------------------------------------------------------------------------------------
# Peers, each in its own worker process
# --------------------------------------------------------------------------------------------

class Peer:
    """What both peers share: the scenes the casts use, and throwaway builds for timing. A
    peer's `build(**files)` returns (scene, times)."""

    def load(self, mesh, **kw):
        """Builds the scene that the casts use."""
        self.scenes[mesh], times = self.build(**kw)
        return times

    def rebuild(self, mesh, **kw):
        """A throwaway build of the same mesh, for the round's build time."""
        scene, times = self.build(**kw)
        del scene
        self.settle()
        return times

    def settle(self):
        """Waits for work a dropped scene left behind (none by default)."""


class MitsubaPeer(Peer):
    """Mitsuba 3, variant llvm_ad_rgb: Dr.Jit's LLVM backend, the scene an Embree 3 BVH (the
    wheel bundles libembree3)."""

    def __init__(self, threads):
        import drjit as dr
        import mitsuba as mi
        mi.set_variant("llvm_ad_rgb")
        mi.set_log_level(mi.LogLevel.Warn)
        # Before the first scene: Mitsuba sizes its Embree device from Dr.Jit's pool.
        dr.set_thread_count(threads)
        self.dr, self.mi = dr, mi
        # An LLVM too old for Dr.Jit aborts the process on the first kernel with a min or max;
        # compile one now, so that happens before the worker says it is ready.
        print(f"mitsuba worker: Dr.Jit uses LLVM {self.llvm()}", file=sys.stderr)
        probe = dr.minimum(mi.Float([1.0, 2.0, 3.0]), 2.0)
        dr.eval(probe)
        self.scenes, self.rays, self.last = {}, {}, {}

    def llvm(self):
        try:
            return ".".join(map(str, self.dr.detail.llvm_version()))
        except Exception:  # not in every Dr.Jit version
            return "(version unknown)"

    def versions(self):
        return {"mitsuba": self.mi.__version__, "drjit": self.dr.__version__, "llvm": self.llvm(),
                "drjit_threads": self.dr.thread_count()}

    def build(self, obj, **_):
        """Parses the OBJ (`load_dict` of the shape alone, timed as parse_s), then builds the
        scene from the parsed shape (timed as build_s: Embree geometry setup and the BVH
        commit, which Mitsuba does synchronously in the scene constructor, quality HIGH)."""
        dr, mi = self.dr, self.mi
        t0 = time.perf_counter()
        shape = mi.load_dict({"type": "obj", "filename": obj})
        dr.sync_thread()
        t1 = time.perf_counter()
        scene = mi.load_dict({"type": "scene", "m": shape})
        dr.sync_thread()
        t2 = time.perf_counter()
        return scene, {"parse_s": t1 - t0, "build_s": t2 - t1}

    def settle(self):
        self.dr.sync_thread()

    def prepare(self, key, rays):
        """Copies the rays into Dr.Jit arrays and evaluates them, so no cast times the copy."""
        dr, mi = self.dr, self.mi
        r = load_rays(rays)
        o = mi.Point3f(*(mi.Float(np.ascontiguousarray(r[:, k])) for k in range(3)))
        d = mi.Vector3f(*(mi.Float(np.ascontiguousarray(r[:, k])) for k in range(3, 6)))
        dr.make_opaque(o, d)
        dr.sync_thread()
        self.rays[key] = mi.Ray3f(o, d)
        return {}

    def cast(self, mesh, key, repeat):
        """The timed region: recording the intersection (a few Python-to-C++ calls that only
        build Dr.Jit's lazy trace), then dr.eval of the distances, which assembles the kernel's
        IR, finds it in Dr.Jit's kernel cache and runs it on Dr.Jit's thread pool (Embree's
        packet query, misses set to inf), and dr.sync_thread until it is done. Excluded:
        building the ray arrays (prepare) and reading the distances back. The first cast of a
        workload also compiles the kernel; the caller makes that one an untimed warm-up."""
        dr, scene, ray = self.dr, self.scenes[mesh], self.rays[key]
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            si = scene.ray_intersect_preliminary(ray, coherent=True)
            dr.eval(si.t)
            dr.sync_thread()
            times.append(time.perf_counter() - t0)
        self.last[key] = si.t
        return times

    def distances(self, key):
        return np.asarray(self.last[key].numpy(), np.float32)


class Open3DPeer(Peer):
    """Open3D's RaycastingScene, one triangle geometry (the wheel links Embree 4 in)."""

    def __init__(self, threads):
        import open3d as o3d
        self.o3d, self.threads = o3d, threads
        self.scenes, self.rays, self.last = {}, {}, {}
        self.one_ray = o3d.core.Tensor(np.array([[0, 0, 0, 1, 0, 0]], np.float32))

    def versions(self):
        return {"open3d": self.o3d.__version__}

    def build(self, vertices, triangles, **_):
        """Timed: RaycastingScene, add_triangles and a first cast of one ray, which commits
        the scene (Embree builds its BVH then). Excluded: reading the arrays from disk."""
        o3d = self.o3d
        v = o3d.core.Tensor(np.load(vertices).astype(np.float32))
        t = o3d.core.Tensor(np.load(triangles).astype(np.uint32))
        t0 = time.perf_counter()
        scene = o3d.t.geometry.RaycastingScene(nthreads=self.threads)
        scene.add_triangles(v, t)
        scene.cast_rays(self.one_ray, nthreads=self.threads)
        t1 = time.perf_counter()
        return scene, {"build_s": t1 - t0}

    def prepare(self, key, rays):
        """The rays as an N x 6 float32 tensor, made once, outside every timed region."""
        self.rays[key] = self.o3d.core.Tensor(np.ascontiguousarray(load_rays(rays)))
        return {}

    def cast(self, mesh, key, repeat):
        """The timed region: cast_rays, which returns t_hit (inf for a miss) and also fills
        the geometry and primitive ids, barycentrics and normals of each hit."""
        scene, rays = self.scenes[mesh], self.rays[key]
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            ans = scene.cast_rays(rays, nthreads=self.threads)
            times.append(time.perf_counter() - t0)
        self.last[key] = ans["t_hit"]
        return times

    def distances(self, key):
        return np.asarray(self.last[key].numpy(), np.float32)


PEERS = {"mitsuba": MitsubaPeer, "open3d": Open3DPeer}
WORKER_OPS = ("load", "rebuild", "prepare", "cast")


def worker_main(kind, threads):
    """A peer's worker: JSON requests on stdin, one JSON reply per line on the original stdout
    (anything the libraries print goes to stderr instead)."""
    reply = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)

    def send(obj):
        reply.write(json.dumps(obj) + "\n")

    try:
        peer = PEERS[kind](threads)
    except Exception as e:  # an ImportError, or the LLVM library Dr.Jit cannot find
        send({"error": "import", "detail": f"{type(e).__name__}: {e}"})
        return 2
    send({"ok": peer.versions()})
    for line in sys.stdin:
        req = json.loads(line)
        op = req.pop("op")
        if op == "quit":
            break
        try:
            if op == "distances":
                out = req.pop("out")
                np.save(out, peer.distances(**req))
                send({"ok": out})
            elif op in WORKER_OPS:
                send({"ok": getattr(peer, op)(**req)})
            else:
                send({"error": "request", "detail": f"unknown request {op!r}"})
        except Exception:
            send({"error": "exception", "detail": traceback.format_exc()})
    return 0


class Worker:
    """The main process's handle on a peer's worker process."""

    def __init__(self, kind, threads):
        self.kind = kind
        self.proc = subprocess.Popen(
            [sys.executable, str(Path(__file__).resolve()), "--worker", kind, "--threads", str(threads)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1)
        self.versions = None

    def ready(self):
        """Waits for the worker's greeting; exits with status 2 when it cannot start."""
        kind = self.kind
        line = self.proc.stdout.readline()
        hello = json.loads(line) if line else {
            "error": "died", "detail": f"it exited with status {self.proc.wait()} while starting "
                                       "(see its messages above)"}
        if "error" in hello:
            self.close()
            print(f"peers.py: the {kind} worker cannot start: {hello['detail']}\n\n{INSTALL}",
                  file=sys.stderr)
            sys.exit(2)
        self.versions = hello["ok"]

    def _read(self):
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"the {self.kind} worker exited (status {self.proc.wait()})")
        return json.loads(line)

    def __call__(self, op, **kw):
        self.proc.stdin.write(json.dumps(dict(op=op, **kw)) + "\n")
        self.proc.stdin.flush()
        ans = self._read()
        if "error" in ans:
            raise RuntimeError(f"{self.kind} worker, {op}: {ans['detail']}")
        return ans["ok"]

    def close(self):
        try:
            self.proc.stdin.write('{"op": "quit"}\n')
            self.proc.stdin.close()
        except (BrokenPipeError, OSError, ValueError):
            pass
        self.proc.wait(timeout=60)


# --------------------------------------------------------------------------------------------
# rangesim
# --------------------------------------------------------------------------------------------

def rangesim_cast(exe, mesh, rays, out, repeat, image_width, threads):
    """One `rangesim cast` process: its JSON line (build_s, cast_s per repeat)."""
    cmd = [str(exe), "--quiet", "cast", str(mesh), "--rays", str(rays), "--out", str(out),
           "--backend", "cpu", "--repeat", str(repeat),
           "--image-width", str(image_width), "--tile-width", str(TILE_WIDTH)]
    env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
    res = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({res.returncode}):\n{res.stderr}")
    lines = [ln for ln in res.stdout.splitlines() if ln.startswith("{")]
    if not lines:
        raise RuntimeError(f"{' '.join(cmd)} printed no JSON line:\n{res.stdout}")
    return json.loads(lines[-1])


def rangesim_info(exe, mesh):
    res = subprocess.run([str(exe), "--quiet", "info", str(mesh)], capture_output=True, text=True, check=True)
    return json.loads(res.stdout)


def check_room(exe, glb, obj, triangles, wl, threads):
    """The OBJ written from the glb must be the mesh rangesim reads from the glb itself: the
    same triangle count and bounds (`rangesim info`), and the same distances for the room's
    camera rays (which see the transformed furniture, not only the walls)."""
    a, b = rangesim_info(exe, glb), rangesim_info(exe, obj)
    same_bounds = all(np.allclose(a[k], b[k], rtol=0, atol=1e-5) for k in ("bounds_min", "bounds_max"))
    if a["triangles"] != triangles or b["triangles"] != triangles or not same_bounds:
        raise RuntimeError(
            f"{glb} -> {obj}: rangesim reads {a['triangles']} triangles, bounds {a['bounds_min']} .. "
            f"{a['bounds_max']} from the glb, {b['triangles']}, {b['bounds_min']} .. {b['bounds_max']} "
            f"from the OBJ; the OBJ has {triangles}")
    out = Path(wl["out"]).with_suffix(".glb.f32")
    rangesim_cast(exe, glb, wl["rays"], out, 1, wl["image_width"], threads)
    rangesim_cast(exe, obj, wl["rays"], wl["out"], 1, wl["image_width"], threads)
    hm, dd = compare(np.fromfile(out, "<f4"), np.fromfile(wl["out"], "<f4"))
    if hm.sum() + dd.sum() > TARGET * wl["count"]:
        raise RuntimeError(f"{glb} -> {obj}: rangesim's distances differ for {int(hm.sum() + dd.sum())} "
                           f"of the {wl['count']} camera rays")
    return {"triangles": triangles, "bounds_min": a["bounds_min"], "bounds_max": a["bounds_max"],
            "camera_rays_differing": int(hm.sum() + dd.sum())}


# --------------------------------------------------------------------------------------------
# The run
# --------------------------------------------------------------------------------------------

def prepare_inputs(work, rangesim, extra, threads):
    """Writes the meshes (OBJ, plus .npy arrays for Open3D) and the ray files into `work`;
    returns (meshes, workloads, extra workloads)."""
    meshes, workloads, checks = {}, [], []

    def add_mesh(name, verts, tris, comment):
        obj = work / f"{name}.obj"
        if comment is not None:
            write_obj(obj, verts, tris, comment)
        np.save(work / f"{name}.vertices.npy", verts)
        np.save(work / f"{name}.triangles.npy", tris.astype(np.uint32))
        meshes[name] = {"obj": str(obj), "vertices": str(work / f"{name}.vertices.npy"),
                        "triangles": str(work / f"{name}.triangles.npy"), "count": len(tris),
                        "bounds": [verts.min(0).tolist(), verts.max(0).tolist()]}
        return meshes[name]

    def add_rays(mesh, kind, rays, label, image_width, into):
        key = f"{mesh}-{kind}"
        path = work / f"{key}.rays"
        save_rays(path, rays)
        into.append({"key": key, "mesh": mesh, "kind": kind, "label": label, "rays": str(path),
                     "count": len(rays), "image_width": image_width,
                     "out": str(work / f"{key}.rangesim.f32")})

    # Room: glTF's y-up frame as stored; poses are set in the z-up world (x east, y north,
    # floor z = 0) of scenes/room.toml and turned into the file's frame.
    glb = REPO / "scenes" / "room.glb"
    verts, tris = read_glb(glb)
    room = add_mesh("room", verts, tris, f"{glb.name}, node transforms applied, y up as stored")
    n = f"{room['count']:,}"
    # The camera of scenes/room.toml's `front` sensor at standing height: near the south-west
    # corner, looking north-east across the table and chairs towards the shelf and the doorway.
    cam = camera_rays([0.8, 0.8, 1.5], look(30.0, -12.0), [0, 0, 1])
    add_rays("room", "camera", zup_to_yup(cam), f"{n}-triangle room, 640×480 camera", CAMERA_W, workloads)
    room["check"] = check_room(rangesim, glb, room["obj"], room["count"], workloads[-1], threads)
    scan = scan_rays([3.0, 2.0, 1.8])  # the middle of the room's 6 x 4 m floor
    add_rays("room", "scan", zup_to_yup(scan),
             "same room, HDL-64E-like scan (64 × 2048, azimuth-major)", SCAN_BEAMS, workloads)

    # Terrain, z up, centred on the origin; the camera 2 m and the scanner 1.8 m above the
    # ground at the centre.
    verts, tris = make_terrain()
    terrain = add_mesh("terrain", verts, tris, "ridged heightfield, 200 m x 200 m, z up")
    ground = float(terrain_height(np.array(0.0), np.array(0.0)))
    n = f"{terrain['count']:,}"
    cam = camera_rays([0.0, 0.0, ground + 2.0], look(20.0, -10.0), [0, 0, 1])
    add_rays("terrain", "camera", cam, f"{n}-triangle terrain with ridges, camera", CAMERA_W, workloads)
    scan = scan_rays([0.0, 0.0, ground + 1.8])
    add_rays("terrain", "scan", scan, "same terrain, scan", SCAN_BEAMS, workloads)

    # Extra meshes: a camera outside the bounding box looking at its centre.
    for i, path in enumerate(extra):
        if Path(path).suffix.lower() != ".obj":
            raise SystemExit(f"peers.py: --mesh {path}: an OBJ file is needed (all three tools read it)")
        verts, tris = read_obj(path)
        if len(tris) == 0:
            raise SystemExit(f"peers.py: --mesh {path}: no triangles")
        name = f"extra{i}"
        m = add_mesh(name, verts, tris, None)
        m["obj"] = str(Path(path).resolve())
        lo, hi = verts.min(0).astype(np.float64), verts.max(0).astype(np.float64)
        centre, radius = (lo + hi) / 2, np.linalg.norm(hi - lo) / 2
        view = unit([0.55, -0.62, 0.56])  # from about 34° above, off every axis
        up = [0, 0, 1] if abs(view[2]) < 0.9 else [0, 1, 0]
        rays = camera_rays(centre + 1.6 * radius * view, -view, up)
        label = f"{Path(path).name} ({len(tris):,} triangles), camera"
        add_rays(name, "camera", rays, label, CAMERA_W, checks)
    return meshes, workloads, checks


def mesh_files(m):
    """What a worker needs to load a mesh: the OBJ (Mitsuba) and the arrays (Open3D)."""
    return {k: m[k] for k in ("obj", "vertices", "triangles")}


def compare(a, b):
    """Rays whose hit/miss differ, and rays hit by both whose distances differ by more than
    REL_TOL relative."""
    ha, hb = np.isfinite(a), np.isfinite(b)
    both = ha & hb
    rel = np.abs(a[both].astype(np.float64) - b[both]) / np.maximum(np.abs(a[both]), np.abs(b[both]))
    dist = np.zeros_like(both)
    dist[np.flatnonzero(both)[rel > REL_TOL]] = True
    return ha != hb, dist


def cpu_model():
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def spread(values):
    return f"{max(values):.1f} [{min(values):.1f}–{max(values):.1f}]"


def fmt_count(n, total):
    return f"{n} ({n / total:.1e})" if n else "0"


def run(args):
    rangesim = Path(args.rangesim).resolve()
    if not rangesim.is_file():
        sys.exit(f"peers.py: no rangesim binary at {rangesim} "
                 "(build it with `cargo build --release`, or pass --rangesim)")
    rounds, repeat = (1, 1) if args.quick else (args.rounds, args.repeat)

    tmp = None
    if args.work:
        work = Path(args.work).resolve()
        work.mkdir(parents=True, exist_ok=True)
    else:
        tmp = tempfile.TemporaryDirectory(prefix="rangesim-peers-")
        work = Path(tmp.name)

    # The workers import their libraries while the inputs are written.
    workers = {k: Worker(k, args.threads) for k in ("mitsuba", "open3d")}
    try:
        t0 = time.perf_counter()
        meshes, workloads, checks = prepare_inputs(work, rangesim, args.mesh, args.threads)
        print(f"inputs in {work} ({time.perf_counter() - t0:.1f} s)", file=sys.stderr)
        for w in workers.values():
            w.ready()
        raw = {"load": {}, "rebuild": {}, "warmup": {}, "cast": {}, "rangesim": {}}
        # Load every mesh and ray set once; the first (compiling) cast of each workload is a
        # warm-up, untimed.
        for kind, w in workers.items():
            raw["load"][kind] = {name: w("load", mesh=name, **mesh_files(m)) for name, m in meshes.items()}
            raw["warmup"][kind] = {}
            for wl in workloads + checks:
                w("prepare", key=wl["key"], rays=wl["rays"])
                raw["warmup"][kind][wl["key"]] = w("cast", mesh=wl["mesh"], key=wl["key"], repeat=1)[0]

        for tool in tools(args):
            raw["cast"][tool] = {wl["key"]: [] for wl in workloads}
            raw["rebuild"][tool] = {name: [] for name in ("room", "terrain")}
        for r in range(rounds):
            print(f"round {r + 1}/{rounds}", file=sys.stderr)
            for kind, w in workers.items():
                for name in ("room", "terrain"):
                    m = meshes[name]
                    raw["rebuild"][kind][name].append(w("rebuild", mesh=name, **mesh_files(m)))
            for wl in workloads:
                ans = rangesim_cast(rangesim, meshes[wl["mesh"]]["obj"], wl["rays"], wl["out"],
                                    repeat, wl["image_width"], args.threads)
                raw["cast"]["rangesim"][wl["key"]].append(ans["cast_s"])
                raw["rebuild"]["rangesim"][wl["mesh"]].append({"build_s": ans["build_s"]})
                raw["rangesim"].setdefault("backend", ans.get("backend"))
                if args.baseline:
                    ans = rangesim_cast(Path(args.baseline).resolve(), meshes[wl["mesh"]]["obj"], wl["rays"],
                                        wl["out"] + ".baseline", repeat, wl["image_width"], args.threads)
                    raw["cast"]["baseline"][wl["key"]].append(ans["cast_s"])
                    raw["rebuild"]["baseline"][wl["mesh"]].append({"build_s": ans["build_s"]})
                for kind in ("mitsuba", "open3d"):
                    raw["cast"][kind][wl["key"]].append(
                        workers[kind]("cast", mesh=wl["mesh"], key=wl["key"], repeat=repeat))

        # Accuracy: the last casts' distances.
        for wl in checks:
            rangesim_cast(rangesim, meshes[wl["mesh"]]["obj"], wl["rays"], wl["out"], 1,
                          wl["image_width"], args.threads)
        dist = {}
        for wl in workloads + checks:
            d = {"rangesim": np.fromfile(wl["out"], "<f4")}
            for kind, w in workers.items():
                out = str(work / f"{wl['key']}.{kind}.npy")
                w("distances", key=wl["key"], out=out)
                d[kind] = np.load(out)
            dist[wl["key"]] = d
        versions = {k: w.versions for k, w in workers.items()}
    finally:
        for w in workers.values():
            w.close()

    versions["rangesim"] = subprocess.run([str(rangesim), "--version"], capture_output=True,
                                          text=True).stdout.strip()
    report(args, rounds, repeat, meshes, workloads, checks, raw, dist, versions)
    if tmp is not None:
        tmp.cleanup()


def report(args, rounds, repeat, meshes, workloads, checks, raw, dist, versions):
    print(f"CPU: {cpu_model()} ({os.cpu_count()} logical CPUs); threads per tool: {args.threads}")
    mitsuba = versions["mitsuba"]
    print(f"rangesim: {versions['rangesim']} ({Path(args.rangesim).name}, backend "
          f"{raw['rangesim'].get('backend')}); Mitsuba {mitsuba['mitsuba']} (llvm_ad_rgb, Dr.Jit "
          f"{mitsuba['drjit']}, LLVM {mitsuba['llvm']}); Open3D {versions['open3d']['open3d']}; "
          f"numpy {np.__version__}; Python {platform.python_version()}")
    for name, m in meshes.items():
        lo, hi = (", ".join(f"{v:.2f}" for v in b) for b in m["bounds"])
        note = ""
        if "check" in m:
            note = (f"; rangesim reads the same count and bounds from scenes/room.glb, and its "
                    f"distances for the camera rays differ in {m['check']['camera_rays_differing']}")
        print(f"mesh {name}: {m['count']:,} triangles, bounds ({lo}) .. ({hi}), {Path(m['obj']).name}{note}")
    print()

    # Throughput: per round each tool's best of its `repeat` casts; the table gives the best
    # round and, in brackets, the slowest and the fastest.
    print(f"Mrays/s, best of {rounds} round(s) (each round the best of {repeat} cast(s)); "
          f"[slowest–fastest round]")
    print()
    cols = tools(args)
    extra = " | rangesim ÷ baseline" if args.baseline else ""
    print("| workload | " + " | ".join(TOOL_HEADERS[t] for t in cols) + f" | rangesim ÷ best{extra} |")
    print("|---|" + "---:|" * (len(cols) + 1 + bool(args.baseline)))
    mrays = {}
    for wl in workloads:
        row = {}
        for tool in cols:
            row[tool] = [wl["count"] / min(samples) / 1e6 for samples in raw["cast"][tool][wl["key"]]]
        mrays[wl["key"]] = row
        best_peer = max(max(row["open3d"]), max(row["mitsuba"]))
        ratio = max(row["rangesim"]) / best_peer
        vs = f" | {max(row['rangesim']) / max(row['baseline']):.2f}×" if args.baseline else ""
        print(f"| {wl['label']} | " + " | ".join(spread(row[t]) for t in cols) + f" | {ratio:.2f}×{vs} |")
    print()

    # Builds: best of the rounds, milliseconds.
    print(f"Build (ms, best of {rounds}): Open3D = RaycastingScene + add_triangles + the committing "
          f"first cast; Mitsuba = the scene from the parsed shape (Embree BVH, quality high), OBJ "
          f"parse apart; rangesim = build_s (BVH + packing, load excluded)")
    print()
    extra = " rangesim baseline |" if args.baseline else ""
    print(f"| mesh | triangles | Open3D / Embree | Mitsuba scene (OBJ parse) | rangesim |{extra}")
    print("|---|---:|---:|---:|---:|" + "---:|" * bool(args.baseline))
    builds = {}
    for name in ("room", "terrain"):
        o3 = min(b["build_s"] for b in raw["rebuild"]["open3d"][name]) * 1e3
        mi_b = min(b["build_s"] for b in raw["rebuild"]["mitsuba"][name]) * 1e3
        mi_p = min(b["parse_s"] for b in raw["rebuild"]["mitsuba"][name]) * 1e3
        rs = min(b["build_s"] for b in raw["rebuild"]["rangesim"][name]) * 1e3
        builds[name] = {"open3d_ms": o3, "mitsuba_ms": mi_b, "mitsuba_parse_ms": mi_p, "rangesim_ms": rs}
        base = ""
        if args.baseline:
            builds[name]["baseline_ms"] = min(b["build_s"] for b in raw["rebuild"]["baseline"][name]) * 1e3
            base = f" {builds[name]['baseline_ms']:.1f} |"
        print(f"| {name} | {meshes[name]['count']:,} | {o3:.1f} | {mi_b:.1f} ({mi_p:.0f}) | {rs:.1f} |{base}")
    print()

    # Accuracy.
    print(f"Accuracy: rays whose hit/miss differ, and rays hit by both whose distances differ by "
          f"more than {REL_TOL:g} relative (count, fraction); target ≤ {TARGET:g} of the rays")
    print()
    print("| workload | rays | rangesim hits | hit/miss vs Open3D | distance vs Open3D "
          "| hit/miss vs Mitsuba | distance vs Mitsuba | Open3D vs Mitsuba (both) |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    accuracy, notes = {}, []
    for wl in workloads + checks:
        d = dist[wl["key"]]
        n = wl["count"]
        rs = d["rangesim"]
        res = {"rays": n, "rangesim_hits": int(np.isfinite(rs).sum())}
        cells = []
        for peer in ("open3d", "mitsuba"):
            hm, dd = compare(rs, d[peer])
            res[peer] = {"hit_miss": int(hm.sum()), "distance": int(dd.sum())}
            cells += [fmt_count(int(hm.sum()), n), fmt_count(int(dd.sum()), n)]
            bad = np.flatnonzero(hm | dd)
            if len(bad):
                notes.append(f"{wl['label']}, rangesim vs {TOOL_HEADERS[peer]}: "
                             + "; ".join(where(wl, i, rs[i], d[peer][i]) for i in bad[:4])
                             + ("; …" if len(bad) > 4 else ""))
        hm, dd = compare(d["open3d"], d["mitsuba"])
        res["open3d_vs_mitsuba"] = {"hit_miss": int(hm.sum()), "distance": int(dd.sum())}
        cells.append(fmt_count(int(hm.sum() + dd.sum()), n))
        accuracy[wl["key"]] = res
        print(f"| {wl['label']} | {n:,} | {res['rangesim_hits']:,} | " + " | ".join(cells) + " |")
    for note in notes:
        print(f"\n- {note}")

    if args.json:
        doc = {
            "cpu": cpu_model(), "logical_cpus": os.cpu_count(), "threads": args.threads,
            "rounds": rounds, "repeat": repeat, "versions": versions, "rangesim": str(args.rangesim),
            "meshes": {k: {"triangles": m["count"], "bounds": m["bounds"], "obj": Path(m["obj"]).name,
                           **({"glb_check": m["check"]} if "check" in m else {})}
                       for k, m in meshes.items()},
            "workloads": [{k: wl[k] for k in ("key", "mesh", "kind", "label", "count")} for wl in workloads],
            "cast_s": raw["cast"], "mrays_per_s": mrays, "load_s": raw["load"], "build_s": raw["rebuild"],
            "warmup_cast_s": raw["warmup"], "build_best_ms": builds, "accuracy": accuracy,
        }
        Path(args.json).write_text(json.dumps(doc, indent=1) + "\n")


def tools(args):
    """The timed tools: the peers, rangesim and, with --baseline, a second rangesim binary."""
    return TOOLS + ("baseline",) * bool(args.baseline)


def where(wl, i, a, b):
    """Where ray i of a workload points, and the two distances."""
    if wl["kind"] == "camera":
        pos = f"pixel ({i % CAMERA_W}, {i // CAMERA_W})"
    else:
        az, beam = divmod(int(i), SCAN_BEAMS)
        pos = f"azimuth {az} ({az * 360 / SCAN_AZIMUTHS:g}°), beam {beam}"
    return f"ray {i}, {pos}: {a:.6g} vs {b:.6g}"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rangesim", default=str(REPO / "target" / "release" / "rangesim"),
                    help="the rangesim binary (default: target/release/rangesim of the repository)")
    ap.add_argument("--baseline", metavar="BINARY",
                    help="a second rangesim binary (an earlier build) timed in the same rounds, "
                         "with the ratio of the two")
    ap.add_argument("--work", help="folder for the meshes, rays and distances (default: a temporary one)")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved rounds (default 5)")
    ap.add_argument("--repeat", type=int, default=3, help="casts per tool, round and workload (default 3)")
    ap.add_argument("--threads", type=int, default=2,
                    help="threads for every tool: Dr.Jit's pool, Open3D's nthreads, "
                         "RAYON_NUM_THREADS (default 2)")
    ap.add_argument("--mesh", action="append", default=[], metavar="FILE.obj",
                    help="an extra mesh for the accuracy check (repeatable)")
    ap.add_argument("--json", help="also write every raw timing to this file")
    ap.add_argument("--quick", action="store_true", help="1 round, 1 cast: a smoke test")
    ap.add_argument("--worker", choices=sorted(PEERS), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if np is None:
        print(f"peers.py: cannot import numpy ({NUMPY_ERROR})\n\n{INSTALL}", file=sys.stderr)
        sys.exit(2)
    if args.worker:
        sys.exit(worker_main(args.worker, args.threads))
    run(args)


if __name__ == "__main__":
    main()
