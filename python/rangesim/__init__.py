"""rangesim: range-sensor simulation with exact ground truth, straight into numpy.

    import rangesim
    scene = rangesim.Scene("scenes/room.toml")         # loads and checks the scene, builds the rig
    frame = scene.render(0)                           # {sensor: {product: ndarray}}
    depth = frame["front"]["depth"]                   # float32 H x W, metres (REP 118 NaN/inf)
    points = frame["top"]["points"]                   # structured: x y z intensity ring time return
                                                      #   label instance vx vy vz radial_velocity
    for i, frame in scene: ...                        # every frame in order
    scene.write("out", bag=True)                      # what `rangesim render --bag` writes

Closed loop (`rangesim.gym` holds a Gymnasium environment built on it):

    scene = rangesim.Scene.from_toml(text, base="scenes")   # or Scene.from_dict(d): the file's schema
    frame = scene.render_at(pose, time=None, sensors=None, velocity=None)
        # the next frame of a path the caller builds: pose a 4 x 4 matrix, tx ty tz qx qy qz qw
        # or (translation, quaternion xyzw); time default the last call's + 1 / rate_hz; the
        # sensors with state go on from the last call as along a trajectory of those poses;
        # velocity (linear, angular), world frame, the rig's over the frame's own sweep
        # (default: its last step's)
    scene.set_object_pose("walker", pose, velocity=None)   # an [[object]], for the next call
    distances, instance = scene.cast(origins, directions)  # against the scene as last placed
    scene.reset()                                           # render_at's path anew
    port = scene.serve(port=8765)   # stream every frame captured from now on to Foxglove, live

Products per sensor kind, named as the files are (`<frame>_<product>.<ext>`):

- camera: depth, range, intensity (float32 H x W), normal (float32 H x W x 3, optical frame),
  depth_mm, material (uint16 H x W), and the ground truth: semantic, instance (uint16 H x W:
  class and instance ids), velocity (float32 H x W x 3, optical frame, m/s), flow (float32
  H x W x 2, px to the next frame);
- lidar: points, range, intensity (float32 rings x columns, highest ring on top), and range2,
  intensity2 with dual returns;
- sonar: range (float32 1 x N: the filtered readings, +inf no echo), echo (float32 N x bins,
  the envelopes), ranges (per transducer: angle, reading, true distance, echo count, and the
  class and instance of the surface the reading came from);
- structured_light: ir, depth_mm (uint16), depth (float32), valid (bool);
- tof: depth, amplitude (float32), depth_mm, confidence (uint16);
- stereo: left, right, depth_mm (uint16), disparity, depth (float32), valid (bool);
- and the three depth cameras the camera's ground truth (semantic, instance, velocity, flow);
- light_striper: image (uint16 H x W; with a coloured laser the RGB camera's linear colour,
  float32 H x W x 3), and as
  {column: array} as the CSVs have them: profile (stripe, kind, line, u_px, v_px, x_m, y_m,
  z_m, range_m, contrast, height_m, segment, class), segments, floor and, for a grid,
  crossings;
- ir_proximity: voltage, distance (+inf out of range or no reading), true_depth, signal,
  measured_at, class, instance (float64, one per transducer), readings (the same with the
  sensor's parameters).

With `[[object]]` entries a frame also has `objects`: the frame's objects.json as a dict (per
object its instance, class, 3D box in the world and per sensor, velocity and hits).

Scan matching on a finished run (what `rangesim match` does) and ICP on arrays:

    r = rangesim.match_run("out/room_matching", "planar", odometry="odom")
    r["metrics"]["icp"]["ate_aligned"]["rmse"]        # metrics.json as a dict
    r["icp"], r["odometry"], r["truth"]               # float64 N x 8: t x y z qx qy qz qw
    m = rangesim.icp(source, target, np.eye(4), max_correspondence=0.3, metric="point_to_plane")
    m["transformation"]                               # 4 x 4, source into the target frame

Rendering, casting and matching release the GIL. Bad scenes and parameters raise ValueError, missing
files FileNotFoundError (an OSError), with the messages the CLI prints.
"""

import numpy as _np

from ._rangesim import Frames, Scene, __version__
from ._rangesim import cast as _cast
from ._rangesim import icp as _icp
from ._rangesim import match_run as _match_run

__all__ = ["Scene", "Frames", "cast", "icp", "match_run", "__version__"]


def cast(vertices, faces, origins, directions, query="closest", backend="auto"):
    """Casts rays against a triangle mesh on the fastest backend.

    vertices (V x 3), faces (F x 3 vertex indices), origins and directions (N x 3) in the mesh's
    own coordinates; directions that are not unit (beyond 1e-6) are normalised, unit ones are
    used as given, so the distances are those `rangesim cast` gives for the same float32 rays.
    query: "closest" or "any".
    Returns (distances float32 (N,), +inf for a miss; triangle index int64 (N,), -1 for a miss).
    """
    v = _np.ascontiguousarray(vertices, dtype=_np.float32)
    f = _np.asarray(faces)
    if f.size and (f.min() < 0 or f.max() > _np.iinfo(_np.uint32).max):
        raise ValueError("faces: vertex indices must be in 0..V-1")
    f = _np.ascontiguousarray(f, dtype=_np.uint32)
    o = _np.ascontiguousarray(origins, dtype=_np.float32)
    d = _np.asarray(directions, dtype=_np.float64)
    if d.ndim != 2 or d.shape[-1] != 3:
        raise ValueError(f"directions must be N x 3, got {d.shape}")
    norm = _np.linalg.norm(d, axis=1, keepdims=True)
    if _np.any(~(norm > 0)):
        raise ValueError("directions: every direction must be non-zero and finite")
    d = _np.where(_np.abs(norm - 1.0) <= 1e-6, _np.asarray(directions, dtype=_np.float32), d / norm)
    d = _np.ascontiguousarray(d, dtype=_np.float32)
    for name, a in (("vertices", v), ("faces", f), ("origins", o)):
        if a.ndim != 2:
            raise ValueError(f"{name} must be N x 3, got {a.shape}")
    return _cast(v, f, o, d, query=query, backend=backend)


def icp(source, target, init, max_correspondence, metric="point_to_point", planar=False, max_iterations=30,
        normal_radius=0.5, normal_max_nn=30):
    """Registers `source` (N x 3) onto `target` (M x 3) by ICP from the 4 x 4 `init`, as Open3D's
    `registration_icp` does (correspondences within `max_correspondence` m; fitness and inlier
    RMSE as it defines them; stops when both change by less than 1e-6 or after `max_iterations`).
    `metric`: "point_to_point" (closed-form SVD step) or "point_to_plane" (target normals from
    `normal_max_nn` neighbours within `normal_radius` m); `planar` matches in the x-y plane (x, y,
    yaw). Returns a dict: transformation (4 x 4), fitness, inlier_rmse, iterations; a match that
    fails raises RuntimeError saying why."""
    s = _np.ascontiguousarray(source, dtype=_np.float64)
    t = _np.ascontiguousarray(target, dtype=_np.float64)
    i = _np.ascontiguousarray(init, dtype=_np.float64)
    if s.ndim != 2 or t.ndim != 2 or i.ndim != 2:
        raise ValueError("source must be N x 3, target M x 3 and init 4 x 4")
    return _icp(s, t, i, float(max_correspondence), metric=metric, planar=planar, max_iterations=int(max_iterations),
                normal_radius=float(normal_radius), normal_max_nn=int(normal_max_nn))


def match_run(run_dir, lidar, odometry=None, mode="scan_to_map", metric="point_to_plane", voxel=None, backend="auto",
              scene=None):
    """Matches the scans of lidar `lidar` in the finished run `run_dir` by ICP, seeded by the
    odometry `odometry`, as `rangesim match` does, and writes `run_dir/match/`. Returns a dict:
    metrics (metrics.json), truth, icp and odometry (None without one) as float64 N x 8 TUM rows,
    fitness (float64 per frame). `scene`: the run's scene file, when its manifest's relative path
    does not reach it from the current folder."""
    return _match_run(str(run_dir), lidar, odometry=odometry, mode=mode, metric=metric, voxel=voxel, backend=backend,
                      scene=None if scene is None else str(scene))
