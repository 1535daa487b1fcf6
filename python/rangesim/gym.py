"""A Gymnasium environment: a differential-drive robot in a rangesim scene.

    import rangesim.gym
    env = rangesim.gym.DiffDriveEnv(scene, goal=(3.0, 1.0), start=(0.8, 0.8, 0.0))
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(np.array([0.3, 0.0], np.float32))

The scene (a `rangesim.Scene`, or a path to a scene file) carries the robot's sensors: a planar
lidar (`lidar`, its `range` image is the scan) and a wheel odometry (`odometry`), both
mounted on the rig, whose frame is the robot's (x forward, z up). Each step renders them with
`Scene.render_at` at the pose the action leads to, one frame period (`[trajectory] rate_hz`)
later: the odometry's encoders integrate the motion between the two poses as they would along a
trajectory, and the scan sees the robot move on at the commanded velocity over its sweep.

- action: (v, ω), float32, within ±`max_speed` m/s and ±`max_turn` rad/s; the robot follows the
  arc of a unicycle at that twist for one frame period.
- observation: `scan` (float32, the lidar's ranges in m, no return → its maximum range) and
  `odometry` (float32 x, y, yaw, v, ω: the wheel odometry's estimate in its own frame and the
  twist it measured).
- reward: the step's progress towards `goal` (m), less `step_cost`; `goal_reward` on reaching the
  goal (within `goal_tolerance`), minus `collision_penalty` on a collision. Either ends the
  episode; `max_steps` truncates it.
- collisions: before the robot moves, three rays are cast along the motion (from its centre and
  its two sides, `radius` m out, at `cast_height` m); a hit closer than the step's length plus the
  radius is a collision, and the robot stays where it was.

`info` holds the true pose (x, y, yaw), the distance to the goal and whether the step collided.
"""

from __future__ import annotations

import math

import numpy as np

try:
    import gymnasium
    from gymnasium import spaces
except ImportError as e:  # pragma: no cover: the message is the point
    raise ImportError("rangesim.gym needs Gymnasium: pip install gymnasium") from e

from . import Scene

__all__ = ["DiffDriveEnv", "unicycle"]


def unicycle(x, y, yaw, v, w, dt):
    """The pose after `dt` s at forward speed `v` (m/s) and turn rate `w` (rad/s): the exact arc."""
    if abs(w) < 1e-9:
        return x + v * dt * math.cos(yaw), y + v * dt * math.sin(yaw), yaw
    r = v / w
    yaw1 = yaw + w * dt
    return x + r * (math.sin(yaw1) - math.sin(yaw)), y - r * (math.cos(yaw1) - math.cos(yaw)), yaw1


def _pose(x, y, yaw, z=0.0):
    return ([x, y, z], [0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)])


class DiffDriveEnv(gymnasium.Env):
    """A differential-drive robot that drives to a goal among a scene's walls (see the module)."""

    metadata = {"render_modes": []}

    def __init__(self, scene, goal, start=(0.0, 0.0, 0.0), lidar="scan", odometry="odom", max_speed=0.5,
                 max_turn=1.5, radius=0.2, cast_height=0.1, goal_tolerance=0.3, goal_reward=10.0,
                 collision_penalty=10.0, step_cost=0.01, max_steps=500, backend="cpu"):
        self.scene = scene if isinstance(scene, Scene) else Scene(scene, backend=backend)
        by_name = {s["name"]: s for s in self.scene.sensors}
        for name, kind in ((lidar, "lidar"), (odometry, "odometry")):
            if by_name.get(name, {}).get("kind") != kind:
                have = ", ".join(f"{s['name']} ({s['kind']})" for s in self.scene.sensors)
                raise ValueError(f"the scene has no {kind} named {name!r}; its sensors: {have}")
        if by_name[lidar]["derived"]["rings"] != 1:
            raise ValueError(f"sensor {lidar!r}: a planar lidar (one ring) is the robot's scan")
        self.lidar, self.odometry = lidar, odometry
        self.max_range = float(by_name[lidar]["parameters"]["max_range_m"])
        beams = int(by_name[lidar]["derived"]["columns"])
        self.dt = 1.0 / self.scene.rate_hz
        self.goal = np.asarray(goal, dtype=np.float64)
        self.start = tuple(float(v) for v in start)
        self.max_speed, self.max_turn = float(max_speed), float(max_turn)
        self.radius, self.cast_height = float(radius), float(cast_height)
        self.goal_tolerance, self.goal_reward = float(goal_tolerance), float(goal_reward)
        self.collision_penalty, self.step_cost = float(collision_penalty), float(step_cost)
        self.max_steps = int(max_steps)
        self.action_space = spaces.Box(np.array([-max_speed, -max_turn], np.float32),
                                       np.array([max_speed, max_turn], np.float32), dtype=np.float32)
        self.observation_space = spaces.Dict({
            "scan": spaces.Box(0.0, self.max_range, (beams,), np.float32),
            "odometry": spaces.Box(-np.inf, np.inf, (5,), np.float32),
        })
        self.pose = self.start
        self.time = 0.0
        self.steps = 0

    def _observe(self, twist):
        x, y, yaw = self.pose
        frame = self.scene.render_at(_pose(x, y, yaw), time=self.time, sensors=[self.lidar, self.odometry],
                                     velocity=twist)
        scan = frame[self.lidar]["range"][0]
        scan = np.where(np.isfinite(scan), np.clip(scan, 0.0, self.max_range), self.max_range).astype(np.float32)
        o = frame[self.odometry]["odometry"]
        odom = np.array([o["odom"]["x_m"], o["odom"]["y_m"], o["odom"]["yaw_rad"], o["twist"]["linear_x_m_s"],
                         o["twist"]["angular_z_rad_s"]], np.float32)
        return {"scan": scan, "odometry": odom}

    def _info(self, collided):
        x, y, yaw = self.pose
        return {"pose": np.array([x, y, yaw]), "distance_to_goal": self._distance(), "collided": collided}

    def _distance(self):
        return float(np.hypot(self.pose[0] - self.goal[0], self.pose[1] - self.goal[1]))

    def _collides(self, x1, y1):
        x0, y0, _ = self.pose
        step = math.hypot(x1 - x0, y1 - y0)
        if step < 1e-9:
            return False
        d = np.array([(x1 - x0) / step, (y1 - y0) / step, 0.0])
        side = np.array([-d[1], d[0], 0.0]) * self.radius
        centre = np.array([x0, y0, self.cast_height])
        origins = np.stack([centre, centre + side, centre - side]).astype(np.float32)
        directions = np.repeat(d[None].astype(np.float32), 3, axis=0)
        distances, _ = self.scene.cast(origins, directions)
        return bool(np.min(distances) < step + self.radius)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.scene.reset()
        self.pose, self.time, self.steps = self.start, 0.0, 0
        return self._observe((np.zeros(3), np.zeros(3))), self._info(False)

    def step(self, action):
        v, w = np.clip(np.asarray(action, np.float64), self.action_space.low, self.action_space.high)
        before = self._distance()
        x, y, yaw = unicycle(*self.pose, v, w, self.dt)
        collided = self._collides(x, y)
        if not collided:
            self.pose = (x, y, yaw)
        self.time += self.dt
        self.steps += 1
        yaw = self.pose[2]
        moving = not collided
        twist = (np.array([v * math.cos(yaw), v * math.sin(yaw), 0.0]) * moving, np.array([0.0, 0.0, w]) * moving)
        obs = self._observe(twist)
        after = self._distance()
        reached = after < self.goal_tolerance
        reward = before - after - self.step_cost
        reward += self.goal_reward if reached else 0.0
        reward -= self.collision_penalty if collided else 0.0
        return obs, float(reward), bool(reached or collided), self.steps >= self.max_steps, self._info(collided)
