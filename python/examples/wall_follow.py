"""Drives a differential-drive robot around the room with a wall-following policy, in the
Gymnasium environment `rangesim.gym.DiffDriveEnv`, and saves its path.

    python python/examples/wall_follow.py [OUT_DIR] [--steps N]

The robot carries a SICK LMS200-like planar lidar (270°) and wheel odometry. The policy keeps
the wall on its right at 0.5 m and turns left when something is ahead. It writes
`OUT_DIR/path.csv` (per step: time, true x y yaw, odometry x y yaw, reward) and
`OUT_DIR/path.png` (top view: the scan points in grey, the true path in blue, the odometry's
in red), and prints the steps per second.
"""

import argparse
import csv
import math
import time
from pathlib import Path

import numpy as np

import rangesim
import rangesim.gym

ROOT = Path(__file__).resolve().parents[2]

ROBOT = {
    "name": "robot",
    "mesh": [{"path": "room.glb"}],
    "sensor": [
        {"name": "scan", "kind": "lidar", "preset": "sick_lms200", "fov_deg": 270.0, "translation": [0.0, 0.0, 0.15]},
        {"name": "odom", "kind": "odometry"},
    ],
    "trajectory": {"rate_hz": 10.0},
}


def wall_follow(scan, fov_deg=270.0, keep_m=0.5, radius_m=0.2):
    """(v, ω) from a scan whose beams sweep −fov/2 … +fov/2 (counter-clockwise, 0 ahead): turn
    left while anything is in the robot's corridor less than 0.6 m ahead, else steer to keep
    the nearest thing on the right at `keep_m`."""
    angles = np.radians(np.linspace(-fov_deg / 2, fov_deg / 2, scan.size))
    forward, lateral = scan * np.cos(angles), scan * np.sin(angles)
    blocked = (forward > 0) & (forward < 0.6) & (np.abs(lateral) < radius_m + 0.1)
    if blocked.any():
        return 0.0, 1.0
    right = scan[(angles < -np.radians(45)) & (angles > -np.radians(135))].min()
    return 0.35, float(np.clip(-2.0 * (right - keep_m), -1.0, 1.0))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default="out/wall_follow")
    ap.add_argument("--steps", type=int, default=600)
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    scene = rangesim.Scene.from_dict(ROBOT, base=ROOT / "scenes", backend="cpu")
    env = rangesim.gym.DiffDriveEnv(scene, goal=(5.0, 3.3), start=(0.8, 0.8, 0.0), max_steps=args.steps)
    obs, info = env.reset(seed=0)
    rows, cloud = [], []
    t0 = time.perf_counter()
    for step in range(args.steps):
        v, w = wall_follow(obs["scan"])
        obs, reward, terminated, truncated, info = env.step(np.array([v, w], np.float32))
        x, y, yaw = info["pose"]
        rows.append([env.time, x, y, yaw, *obs["odometry"][:3], reward])
        if step % 5 == 0:
            a = np.radians(np.linspace(-135, 135, obs["scan"].size))
            r = obs["scan"]
            hit = r < env.max_range
            cloud.append(np.stack([x + r[hit] * np.cos(yaw + a[hit]), y + r[hit] * np.sin(yaw + a[hit])], 1))
        if terminated or truncated:
            break
    elapsed = time.perf_counter() - t0
    print(f"{len(rows)} steps in {elapsed:.2f} s: {len(rows) / elapsed:.0f} steps/s; "
          f"ended {'at the goal' if info['distance_to_goal'] < env.goal_tolerance else 'by a collision' if info['collided'] else 'after the last step'}")

    with open(out / "path.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t_s", "x_m", "y_m", "yaw_rad", "odom_x_m", "odom_y_m", "odom_yaw_rad", "reward"])
        w.writerows(rows)
    draw(out / "path.png", np.array(rows), np.concatenate(cloud) if cloud else np.zeros((0, 2)), env.start)
    print(f"wrote {out / 'path.csv'} and {out / 'path.png'}")


def draw(path, rows, cloud, start, px_per_m=100):
    """Top view: scan points grey, true path blue, odometry (in the world, from the start) red."""
    from PIL import Image, ImageDraw

    pts = np.concatenate([cloud, rows[:, 1:3]]) if len(cloud) else rows[:, 1:3]
    lo, hi = pts.min(0) - 0.2, pts.max(0) + 0.2
    size = ((hi - lo) * px_per_m).astype(int) + 1
    img = Image.new("RGB", tuple(size), "white")
    d = ImageDraw.Draw(img)
    to_px = lambda p: [((q[0] - lo[0]) * px_per_m, (hi[1] - q[1]) * px_per_m) for q in p]
    for q in to_px(cloud):
        d.point(q, fill=(150, 150, 150))
    x0, y0, yaw0 = start
    c, s = math.cos(yaw0), math.sin(yaw0)
    odom = np.stack([x0 + c * rows[:, 4] - s * rows[:, 5], y0 + s * rows[:, 4] + c * rows[:, 5]], 1)
    d.line(to_px(odom), fill=(220, 40, 40), width=2)
    d.line(to_px(rows[:, 1:3]), fill=(30, 80, 220), width=2)
    img.save(path)


if __name__ == "__main__":
    main()
