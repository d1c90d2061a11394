"""Autonomous data collection: noise-driven episodes in the simulated building -> one shard.

A shard of budget `minutes` has N = round(minutes * 60 * control_hz) policy steps, cut into
episodes of `collect.episode_steps` (the last one shorter). Each episode starts at a random
free pose (clearance: the robot radius), or with `collect.episode_start: continue` only the
shard's first does and every later one drives on from where the last ended, as a real robot
does (its odometry then runs on across the episodes: the map chains them). Each follows its
own noise sequence, one independent sequence per action dimension. All randomness derives
from the shard seed: SeedSequence(seed) spawns one stream for the reset poses and one per
episode for the noise.

Per step t: frame t and pose t are recorded, then noise action t is sent, and the command
actually executed after the collision guard (normalized to [-1, 1]^3) is recorded as
action t, and the wheel odometer's reading of that step (sim/odometer.py, seeded by
odometer.seed and the shard seed) as odometry t: the motion from frame t to frame t + 1
in frame t's axes. Frames stream into the shard's temporary store while they are rendered
(`store.stream_trajectory_shard`); it is renamed into place only when complete.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Callable

import numpy as np

from .noise import make_noise
from .store import stream_trajectory_shard


@dataclass
class Exploration:
    frames: np.ndarray | None  # uint8 [N, H, W, 3], None when collected without images
    actions: np.ndarray  # float32 [N, 3] executed commands in [-1, 1]
    pose: np.ndarray  # float32 [N, 3] (x, y, yaw) at each frame
    episode_ends: np.ndarray  # int64 [E], cumulative
    odometry: np.ndarray | None = None  # float32 [N, 3] the odometer's (dx, dy, dyaw) from frame t to t + 1


def shard_steps(minutes: float, control_hz: float) -> int:
    return max(1, int(round(minutes * 60.0 * control_hz)))


def episode_lengths(n_steps: int, episode_steps: int) -> np.ndarray:
    n_full, rest = divmod(n_steps, episode_steps)
    return np.array([episode_steps] * n_full + ([rest] if rest else []), dtype=np.int64)


def episode_noise(collect_cfg, seed: int, n_steps: int) -> tuple[np.random.Generator, list[np.ndarray]]:
    """(generator for the reset poses, one float32 [length, 3] noise sequence per episode), from the shard seed."""
    lengths = episode_lengths(n_steps, collect_cfg.episode_steps)
    pose_seq, *noise_seqs = np.random.SeedSequence(seed).spawn(1 + len(lengths))
    noises = [make_noise(collect_cfg.noise, int(length), 3, np.random.default_rng(seq), beta=collect_cfg.beta,
                         ou_theta=collect_cfg.ou_theta, ou_sigma=collect_cfg.ou_sigma)
              for length, seq in zip(lengths, noise_seqs)]
    return np.random.default_rng(pose_seq), noises


def drive(robot, noise: np.ndarray, frames: np.ndarray | None, actions: np.ndarray, pose: np.ndarray | None,
          odometry: np.ndarray | None = None) -> None:
    """One episode on any `Robot`: per step record frame t and pose t, send command t, step, record the
    executed action t and the odometry of the step. `frames` / `pose` / `odometry` may be None (not recorded)."""
    for t, command in enumerate(noise):
        if frames is not None:
            frames[t] = robot.observe()
        if pose is not None:
            pose[t] = robot.pose
        robot.send(command)
        robot.step()
        actions[t] = robot.executed
        if odometry is not None:
            odometry[t] = robot.odometry


def explore(world, robot_cfg, camera_cfg, collect_cfg, seed: int, n_steps: int, *, with_frames: bool = True,
            progress: Callable[[int], None] | None = None, frame_sink=None, odometer=None) -> Exploration:
    """Noise-driven episodes in the simulator for `n_steps` policy steps, from a random free pose
    (each, or only the first: collect_cfg.episode_start), read by the wheel odometer of `odometer`
    (an OdometerConfig; None: exact wheel motion); frames are rendered only if asked. With
    `frame_sink` (e.g. `store.FrameStream`) each episode's frames are appended to it instead of
    being kept in memory (then `Exploration.frames` is None)."""
    from .sim.robot import SimRobot  # mujoco only where the simulator is used

    pose_rng, noises = episode_noise(collect_cfg, seed, n_steps)
    start_poses = world.sample_free_poses(pose_rng, len(noises), clearance=robot_cfg.radius)
    lengths = np.array([len(noise) for noise in noises], dtype=np.int64)
    ends = np.cumsum(lengths)
    frame_rows = int(lengths.max()) if frame_sink is not None else n_steps
    frames = (np.empty((frame_rows, camera_cfg.height, camera_cfg.width, 3), dtype=np.uint8)
              if with_frames or frame_sink is not None else None)
    actions = np.empty((n_steps, 3), dtype=np.float32)
    pose = np.empty((n_steps, 3), dtype=np.float32)
    odometry = np.empty((n_steps, 3), dtype=np.float32)
    if odometer is None:
        from .config import OdometerConfig

        odometer = OdometerConfig(error_scale=0.0)
    with SimRobot(world, robot_cfg, camera_cfg, odometer=odometer, odometer_seed=[odometer.seed, seed]) as robot:
        for k, (noise, begin, end, start_pose) in enumerate(zip(noises, ends - lengths, ends, start_poses)):
            if k == 0 or collect_cfg.episode_start == "random":
                robot.reset(start_pose)
            episode_frames = None if frames is None else (
                frames[:len(noise)] if frame_sink is not None else frames[begin:end])
            drive(robot, noise, episode_frames, actions[begin:end], pose[begin:end], odometry[begin:end])
            if frame_sink is not None:
                frame_sink.append(episode_frames)
            if progress is not None:
                progress(len(noise))
    return Exploration(None if frame_sink is not None else frames, actions, pose, ends, odometry)


def package_version() -> str:
    try:
        return metadata.version("minav")
    except metadata.PackageNotFoundError:  # running from a source tree
        from . import __version__

        return __version__


def shard_attrs(world, params, shard) -> dict:
    """What a reader needs to interpret a shard without the params file."""
    import mujoco

    r, cam, col = params.robot, params.camera, params.collect
    return {
        "format": "minav-trajectory/1",
        "shard": shard.name,
        "world": world.describe(),
        "robot": {"kind": "sim-planar-base", **r.model_dump()},
        "camera": {"name": "ego", **cam.model_dump()},
        "control_hz": r.control_hz,
        "action_ranges": {"vx": [0.0, r.vx_max], "vy": [-r.vy_max, r.vy_max], "wz": [-r.w_max, r.w_max]},
        "actions": "executed command after the collision guard, normalized to [-1,1]^3 = [vx, vy, wz]; "
                   "frame t is observed before action t",
        "noise": {"kind": col.noise, "seed": shard.seed, "beta": col.beta, "ou_theta": col.ou_theta,
                  "ou_sigma": col.ou_sigma},
        "episode_steps": col.episode_steps,
        "episode_start": col.episode_start,
        "odometer": {"kind": "sim-wheel", **params.odometer.model_dump()},
        "minutes": shard.minutes,
        "image_size": [cam.height, cam.width],
        "package_version": package_version(),
        "mujoco_version": mujoco.__version__,
    }


def collect_shard(path: str | Path, params, shard, progress: Callable[[int], None] | None = None) -> Exploration:
    """Collect shard `shard` (a ShardConfig) of `params` and write it atomically to `path`."""
    from .sim.world import World

    world = World.from_config(params.world)
    n_steps = shard_steps(shard.minutes, params.robot.control_hz)
    cam = params.camera
    with stream_trajectory_shard(path, n_steps, cam.height, cam.width, params.collect.frame_chunk) as out:
        data = explore(world, params.robot, cam, params.collect, shard.seed, n_steps, progress=progress,
                       frame_sink=out.frames, odometer=params.odometer)
        out.finish(data.actions, data.episode_ends, data.pose, shard_attrs(world, params, shard), odometry=data.odometry)
    return data
