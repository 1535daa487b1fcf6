"""The closed loop's speed, from Python (a release wheel installed):

    python benches/closed_loop.py

- the room's frames by `render(i)` and by `render_at` at the same poses, times and velocities,
  taken in turn (18 pairs), best and median of each;
- the Gymnasium environment of python/examples/wall_follow.py (a 541-beam planar scan and a
  wheel odometry): steps per second over three runs of 2000 steps, the policy included, and
  its `render_at` alone.
"""

import statistics
import sys
import time
from pathlib import Path

import numpy as np

import rangesim
import rangesim.gym

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python/examples"))
from wall_follow import ROBOT, wall_follow  # noqa: E402


def main():
    a = rangesim.Scene(ROOT / "scenes/room.toml", backend="cpu")
    b = rangesim.Scene(ROOT / "scenes/room.toml", backend="cpu")
    poses, times, velocities = a.poses, a.times, a.velocities
    by_render, by_render_at = [], []
    for _ in range(6):
        for i in range(a.frames):
            t0 = time.perf_counter()
            a.render(i)
            t1 = time.perf_counter()
            b.render_at(poses[i], time=times[i], velocity=velocities[i])
            t2 = time.perf_counter()
            by_render.append(t1 - t0)
            by_render_at.append(t2 - t1)
        b.reset()
    ms = lambda v: f"{min(v) * 1e3:.1f} ms (median {statistics.median(v) * 1e3:.1f})"
    print(f"room frame: render {ms(by_render)}, render_at {ms(by_render_at)}; render_at / render "
          f"{min(by_render_at) / min(by_render):.3f} (minima), "
          f"{statistics.median(by_render_at) / statistics.median(by_render):.3f} (medians)")

    scene = rangesim.Scene.from_dict(ROBOT, base=ROOT / "scenes", backend="cpu")
    env = rangesim.gym.DiffDriveEnv(scene, goal=(5.0, 3.3), start=(0.8, 0.8, 0.0), max_steps=10**9)
    n = 2000
    for _ in range(3):
        obs, _ = env.reset(seed=0)
        t0 = time.perf_counter()
        for _ in range(n):
            obs, _, terminated, _, _ = env.step(np.array(wall_follow(obs["scan"]), np.float32))
            if terminated:
                obs, _ = env.reset(seed=0)
        steps = time.perf_counter() - t0
        scene.reset()
        t0 = time.perf_counter()
        for k in range(n):
            scene.render_at(([0.8 + 1e-4 * k, 0.8, 0.0], [0.0, 0.0, 0.0, 1.0]), sensors=["scan", "odom"])
        alone = time.perf_counter() - t0
        print(f"environment: {n / steps:.0f} steps/s ({steps / n * 1e3:.2f} ms a step, policy included); "
              f"render_at of the scan and the odometry alone {alone / n * 1e3:.2f} ms")


if __name__ == "__main__":
    main()
