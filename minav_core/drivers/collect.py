"""Autonomous collection through any `Robot` (a live driver, or the simulator) -> one shard.

The noise plan and the per-step loop are the simulator collection's own (`episode_noise`,
`drive` in minav_core.collect): pink-uniform (or the configured kind) noise at control_hz,
one independent sequence per episode and action dimension, all from the shard seed. A live
robot is not reset between episodes: an episode is a stretch of `collect.episode_steps`
steps of continuous driving under one noise sequence. Smoothing to smooth_hz and the
collision guard happen inside the robot's `step` (DriverRobot: on its own range sensor).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from minav_core import store
from minav_core.collect import Exploration, drive, episode_noise, package_version, shard_steps
from minav_core.config import Params
from minav_core.drivers.base import DriverError


def collect_with_robot(robot, params: Params, seed: int, minutes: float,
                       progress: Callable[[int], None] | None = None) -> tuple[Exploration, str | None]:
    """Drive `robot` with exploration noise for `minutes` robot-minutes; pose is kept where the robot knows it.

    -> (the data, None) or, when an operator's Ctrl-C or a driver failure cut the run short,
    (the episodes completed before it, the reason). With no episode completed the error propagates."""
    n_steps = shard_steps(minutes, params.robot.control_hz)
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
    data = Exploration(frames[:n], actions[:n], None if pose is None else pose[:n], np.asarray(ends, np.int64))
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
                                        chunk_rows=params.collect.frame_chunk)
