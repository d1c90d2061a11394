"""Autonomous collection through any `Robot` (a live driver, or the simulator) -> one shard.

The noise plan and the per-step loop are the simulator collection's own (`episode_noise`,
`drive` in minav_core.collect): pink-uniform (or the configured kind) noise at control_hz,
one independent sequence per episode and action dimension, all from the shard seed. A live
robot is not reset between episodes: an episode is a stretch of `collect.episode_steps`
steps of continuous driving under one noise sequence. Smoothing to smooth_hz and the
collision guard happen inside the robot's `step` (DriverRobot: on its own range sensor).
Where the robot gives odometry, the shard's odometry row t is what it reports once it has
observed frame t + 1: the motion from frame t to frame t + 1 (the last row: after one more
observation, or zeros where that fails), continuous across the episodes.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from minav_core import store
from minav_core.collect import Exploration, drive, episode_noise, package_version, shard_steps
from minav_core.config import Params
from minav_core.drivers.base import DriverError


class ObservedOdometry:
    """The robot, with its odometry noted after each observation (the motion since the previous frame)."""

    def __init__(self, robot):
        self.robot = robot
        self.after_frame: list = []  # [k]: the robot's odometry after observing frame k (None: it gives none)

    def observe(self) -> np.ndarray:
        frame = self.robot.observe()
        self.after_frame.append(getattr(self.robot, "odometry", None))
        return frame

    def __getattr__(self, name):  # send, step, pose, executed: the robot's own
        return getattr(self.robot, name)

    def rows(self, n: int) -> np.ndarray | None:
        """float32 [n, 3] row t: the motion from frame t to t + 1; None where the robot gave no odometry."""
        gives = all(m is not None for m in self.after_frame[1:])
        if gives and len(self.after_frame) <= n:  # frame n was not observed: observe it now, for the last row
            try:
                self.observe()
            except (KeyboardInterrupt, DriverError):
                self.after_frame.append(np.zeros(3))  # the last row stays unknown: zeros
        moves = self.after_frame[1:n + 1]
        if len(moves) < n or any(m is None for m in moves):
            return None
        return np.asarray(moves, dtype=np.float32).reshape(n, 3)


def collect_with_robot(robot, params: Params, seed: int, minutes: float,
                       progress: Callable[[int], None] | None = None) -> tuple[Exploration, str | None]:
    """Drive `robot` with exploration noise for `minutes` robot-minutes; pose is kept where the robot knows it.

    -> (the data, None) or, when an operator's Ctrl-C or a driver failure cut the run short,
    (the episodes completed before it, the reason). With no episode completed the error propagates."""
    n_steps = shard_steps(minutes, params.robot.control_hz)
    robot = ObservedOdometry(robot)
    _, noises = episode_noise(params.collect, seed, n_steps)
    cam = params.camera
    frames = np.empty((n_steps, cam.height, cam.width, 3), dtype=np.uint8)
    actions = np.empty((n_steps, 3), dtype=np.float32)
    pose = np.empty((n_steps, 3), dtype=np.float32) if robot.pose is not None else None
    ends: list[int] = []
    start, stopped = 0, None
    try:
        for noise in noises:
            stop = start + len(noise)
            drive(robot, noise, frames[start:stop], actions[start:stop], None if pose is None else pose[start:stop])
            ends.append(stop)
            start = stop
            if progress is not None:
                progress(len(noise))
    except (KeyboardInterrupt, DriverError) as exc:
        if not ends:
            raise
        # robot time is expensive: keep the episodes already completed
        stopped = str(exc) or type(exc).__name__
    n = ends[-1]
    data = Exploration(frames[:n], actions[:n], None if pose is None else pose[:n], np.asarray(ends, np.int64),
                       robot.rows(n))
    return data, stopped


def driver_shard_attrs(params: Params, name: str, seed: int, minutes: float, robot_description: str) -> dict:
    r, cam, col = params.robot, params.camera, params.collect
    return {
        "format": "minav-trajectory/1",
        "kind": "driver",
        "shard": name,
        "robot": {"kind": robot_description, **r.model_dump()},
        "camera": cam.model_dump(),
        "control_hz": r.control_hz,
        "action_ranges": {"vx": [0.0, r.vx_max], "vy": [-r.vy_max, r.vy_max], "wz": [-r.w_max, r.w_max]},
        "actions": "executed command after the collision guard, normalized to [-1,1]^3 = [vx, vy, wz]; "
                   "frame t is observed before action t",
        "noise": {"kind": col.noise, "seed": seed, "beta": col.beta, "ou_theta": col.ou_theta,
                  "ou_sigma": col.ou_sigma},
        "episode_steps": col.episode_steps,
        "episode_start": "continue",  # a live robot drives on across its episodes
        "minutes": minutes,
        "image_size": [cam.height, cam.width],
        "package_version": package_version(),
    }


def write_driver_shard(path, data: Exploration, params: Params, name: str, seed: int, minutes: float,
                       robot_description: str):
    return store.write_trajectory_shard(path, data.frames, data.actions, data.episode_ends, data.pose,
                                        driver_shard_attrs(params, name, seed, minutes, robot_description),
                                        chunk_rows=params.collect.frame_chunk, odometry=data.odometry)
