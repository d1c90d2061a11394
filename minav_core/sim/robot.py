"""The robot: a velocity-commanded planar base with an egocentric RGB camera.

Action. The policy sends a = [a_x, a_y, a_z] in [-1, 1]^3 at `control_hz` (2 Hz). In the
robot frame it means vx = (a_x + 1) / 2 * vx_max in [0, vx_max] (a_x = -1 stops),
vy = a_y * vy_max, wz = a_z * w_max (`action_to_velocity`).

One step (1 / control_hz seconds):
1. Collision guard: a fan of `guard_rays` MuJoCo rays over `guard_fov_deg` around the
   commanded translation's direction, at body height, skipping the robot's own geoms. If the
   nearest hit is closer than guard_distance + radius, translation is stopped for this step:
   the command's vx and vy become 0 and the smoothed ones are zeroed (a hard stop, as a
   LiDAR safety layer does); turning goes on.
   The guard is never part of the observation. It runs once per step, so when
   vx_max / control_hz < guard_distance a straight drive stops before touching a wall;
   walls block the body physically in any case.
2. Smoothing: the command is upsampled to `smooth_hz` by a first-order filter,
   v <- v + alpha * (command - v) with alpha = 1 - exp(-1 / (smooth_hz * smooth_tau)).
3. Physics: the smoothed robot-frame velocity is the target of three velocity servos with
   site transmission in the robot frame (surge, sway, yaw rate), stepped at physics_dt.

Recorded action. `executed` is the command after the guard, normalized back to [-1, 1]^3:
the sent action clipped to [-1, 1] with a_x = -1 and a_y = 0 wherever the guard stopped translation.
Frame t is observed (`observe`) before action t is applied (`step`).

`SimBatch` holds n MjData on one MjModel and one mujoco.Renderer (batched evaluation);
`SimRobot` is the single-robot view on a batch of one, implementing the `Robot` protocol
that a real robot driver can implement too.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import mujoco  # the package __init__ has chosen MUJOCO_GL by now
import numpy as np

from ..control import (VelocitySmoother, action_to_velocity, guard_limit, motion_direction, step_timing,  # noqa: F401
                       velocity_to_action)
from .odometer import WheelOdometer, wheel_motion
from .world import ROBOT_GROUP, SOLID_GROUP, World, robot_body_height


@runtime_checkable
class Robot(Protocol):
    """What the navigation stack needs from a robot, simulated or real."""

    def observe(self) -> np.ndarray:
        """The current egocentric RGB frame, uint8 [H, W, 3]."""

    def send(self, action: np.ndarray) -> None:
        """Set the normalized velocity command [vx, vy, wz] in [-1, 1]^3 (held until the next send)."""

    def step(self) -> None:
        """Advance one policy period (1 / control_hz) under the current command."""

    @property
    def pose(self) -> np.ndarray | None:
        """Ground-truth (x, y, yaw) where known (simulation), else None."""

    @property
    def executed(self) -> np.ndarray:
        """float32 [3]: the command the last step actually executed (after the guard), normalized."""

    @property
    def odometry(self) -> np.ndarray | None:
        """The robot's own motion estimate over the last step (dx, dy, dyaw in the axes of the
        pose before it), as its wheel odometry reports it; None where it has none."""


class SimBatch:
    """n simulated robots in one building, rendered by one renderer."""

    def __init__(self, world: World, robot_cfg, camera_cfg, n: int = 1):
        if n < 1:
            raise ValueError(f"SimBatch needs at least one robot, got n={n}")
        self.world, self.robot_cfg, self.camera_cfg, self.n = world, robot_cfg, camera_cfg, n
        self.ticks, self.substeps = step_timing(robot_cfg)
        self.smoother = VelocitySmoother(robot_cfg, n)
        self.model = mujoco.MjModel.from_xml_string(world.mjcf(robot_cfg, camera_cfg))
        self.data = [mujoco.MjData(self.model) for _ in range(n)]
        self._scratch = mujoco.MjData(self.model)  # for goal images at arbitrary poses
        self.renderer = mujoco.Renderer(self.model, camera_cfg.height, camera_cfg.width)
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        self._view = mujoco.MjvOption()
        self._view.geomgroup[ROBOT_GROUP] = 0
        self._view.sitegroup[:] = 0
        self._camera = self.model.camera("ego").id
        self._body = self.model.body("robot").id
        # guard fan, relative to the heading
        half = math.radians(robot_cfg.guard_fov_deg) / 2
        self._fan = np.linspace(-half, half, robot_cfg.guard_rays) if robot_cfg.guard_rays > 1 else np.zeros(1)
        self._ray_z = robot_body_height(world.wall_height)
        self._ray_groups = np.zeros(6, dtype=np.uint8)
        self._ray_groups[SOLID_GROUP] = 1
        self._ray_geom = np.zeros(len(self._fan), dtype=np.int32)
        self._ray_dist = np.zeros(len(self._fan), dtype=np.float64)
        self.executed = np.zeros((n, 3), dtype=np.float32)
        self.odometer: WheelOdometer | None = None  # set by the caller: the robots' wheel odometers
        self.odometry = np.zeros((n, 3))  # their readings of the last step (zero without an odometer)
        self.guard_hits = np.zeros(n, dtype=bool)  # diagnostics: where the guard stopped the last step
        self._frames: np.ndarray | None = None  # render cache, cleared by step/reset ...
        self._rendered = np.zeros(n, dtype=bool)  # ... and which of its rows hold this step's frame

    # ------------------------------------------------------------ state
    def reset(self, poses: np.ndarray) -> None:
        poses = np.asarray(poses, dtype=float).reshape(self.n, 3)
        for d, p in zip(self.data, poses):
            mujoco.mj_resetData(self.model, d)
            d.qpos[:3] = p
            mujoco.mj_forward(self.model, d)
        self.smoother.reset()
        self.executed[:] = 0.0
        self.odometry[:] = 0.0
        self.guard_hits[:] = False
        self._frames = None

    @property
    def poses(self) -> np.ndarray:
        """float [n, 3] ground-truth (x, y, yaw), yaw wrapped to [-pi, pi)."""
        q = np.array([d.qpos[:3] for d in self.data])
        q[:, 2] = (q[:, 2] + np.pi) % (2 * np.pi) - np.pi
        return q

    # ------------------------------------------------------------ sensing
    def _render(self, d: mujoco.MjData, out: np.ndarray) -> None:
        self.renderer.update_scene(d, camera=self._camera, scene_option=self._view)
        self.renderer.render(out=out)

    def observe(self, rows: np.ndarray | None = None) -> np.ndarray:
        """uint8 [n, H, W, 3]: each robot's current ego frame, or [len(rows), H, W, 3] for the
        robots `rows` only (the others are not rendered: the evaluator's finished robots).
        Each robot is rendered at most once per step."""
        if self._frames is None:
            self._frames = np.empty((self.n, self.camera_cfg.height, self.camera_cfg.width, 3), dtype=np.uint8)
            self._rendered[:] = False
        wanted = np.arange(self.n) if rows is None else np.asarray(rows, dtype=np.int64)
        for i in wanted[~self._rendered[wanted]]:
            self._render(self.data[i], self._frames[i])
        self._rendered[wanted] = True
        return self._frames if rows is None else self._frames[wanted]

    def render_at(self, poses: np.ndarray) -> np.ndarray:
        """uint8 [m, H, W, 3]: the ego view from arbitrary poses (goal images); robots untouched."""
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        frames = np.empty((len(poses), self.camera_cfg.height, self.camera_cfg.width, 3), dtype=np.uint8)
        d = self._scratch
        for p, out in zip(poses, frames):
            d.qpos[:3] = p
            d.qvel[:] = 0.0
            mujoco.mj_kinematics(self.model, d)
            mujoco.mj_camlight(self.model, d)
            self._render(d, out)
        return frames

    def nearest_ahead(self, direction: np.ndarray | None = None) -> np.ndarray:
        """float [n]: distance to the nearest obstacle in the guard fan around `direction` [n]
        (rad from each heading; default ahead), inf beyond the guard limit."""
        limit = guard_limit(self.robot_cfg)
        nearest = np.full(self.n, np.inf)
        direction = np.zeros(self.n) if direction is None else direction
        for i, d in enumerate(self.data):
            x, y, yaw = d.qpos[:3]
            angles = yaw + direction[i] + self._fan
            dirs = np.column_stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)]).ravel()
            mujoco.mj_multiRay(self.model, d, np.array([x, y, self._ray_z]), dirs, self._ray_groups, 1,
                               self._body, self._ray_geom, self._ray_dist, None, len(angles), limit)
            hits = self._ray_dist[self._ray_geom >= 0]
            if hits.size:
                nearest[i] = hits.min()
        return nearest

    # ------------------------------------------------------------ acting
    def step(self, actions: np.ndarray) -> None:
        """Apply normalized actions [n, 3] for one policy period (guard, smoothing, physics)."""
        actions = np.clip(np.asarray(actions, dtype=float).reshape(self.n, 3), -1.0, 1.0)
        command = np.column_stack(action_to_velocity(actions, self.robot_cfg))
        self.guard_hits = self.smoother.guard(command, self.nearest_ahead(motion_direction(command)))
        self.executed = velocity_to_action(command[:, 0], command[:, 1], command[:, 2], self.robot_cfg)
        ramp = self.smoother.advance(command, self.ticks)  # smoothed targets of every tick: [n, ticks, 3]
        if self.odometer is not None:  # the wheels report the targets they were driven at
            self.odometry = self.odometer.read(wheel_motion(ramp, 1.0 / self.robot_cfg.smooth_hz))
        for d, targets in zip(self.data, ramp):
            for target in targets:
                d.ctrl[:3] = target
                mujoco.mj_step(self.model, d, nstep=self.substeps)
        self._frames = None

    def close(self) -> None:
        self.renderer.close()

    def __enter__(self) -> "SimBatch":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class SimRobot:
    """One simulated robot: the `Robot` protocol on a SimBatch of one, with a wheel odometer
    when `odometer` (an OdometerConfig) is given, its draws seeded by `odometer_seed`."""

    def __init__(self, world: World, robot_cfg, camera_cfg, odometer=None, odometer_seed=0):
        self.batch = SimBatch(world, robot_cfg, camera_cfg, n=1)
        if odometer is not None:
            self.batch.odometer = WheelOdometer(odometer, [odometer_seed], 1.0 / robot_cfg.control_hz)
        self._command = np.zeros(3)

    def reset(self, pose: np.ndarray) -> None:
        self.batch.reset(np.asarray(pose, dtype=float)[None])
        self._command = np.zeros(3)

    def observe(self) -> np.ndarray:
        return self.batch.observe()[0]

    def send(self, action: np.ndarray) -> None:
        self._command = np.asarray(action, dtype=float).reshape(3)

    def step(self) -> None:
        self.batch.step(self._command[None])

    @property
    def pose(self) -> np.ndarray:
        return self.batch.poses[0]

    @property
    def executed(self) -> np.ndarray:
        """float32 [3]: the command executed in the last step (after the guard), normalized."""
        return self.batch.executed[0]

    @property
    def odometry(self) -> np.ndarray | None:
        """The wheel odometer's reading of the last step (None without an odometer)."""
        return None if self.batch.odometer is None else self.batch.odometry[0].copy()

    def frame_size(self) -> tuple[int, int]:
        """(height, width) of its rendered frames: the camera of params.yaml."""
        cam = self.batch.camera_cfg
        return cam.height, cam.width

    def odometry_missing(self) -> str | None:
        """Why the robot gives no odometry, else None (the check `minav navigate` runs first)."""
        return None if self.batch.odometer is not None else "the simulated robot has no wheel odometer"

    def close(self) -> None:
        self.batch.close()

    def __enter__(self) -> "SimRobot":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
