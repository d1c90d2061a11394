"""Autonomous data collection: noise-driven episodes in the simulated building -> one shard.

A shard of budget `minutes` has N = round(minutes * 60 * control_hz) policy steps, cut into
episodes of `collect.episode_steps` (the last one shorter). Each episode starts at a random
free pose (clearance: the robot radius), or with `collect.episode_start: continue` only the
shard's first does and every later one drives on from where the last ended, as a real robot
does (its odometry then runs on across the episodes: the map chains them). With
`collect.shard_start: continue` the shards are one drive too: each shard's first episode starts
where the shard before it in collect.shards ended (`shard_starts` replays the drive without
rendering), so no one carries the robot between shards. Each episode follows its own noise
sequence, one independent sequence per action dimension. All randomness derives from the shard
seed: SeedSequence(seed) spawns one stream for the reset poses and one per episode for the noise.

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
    end_pose: np.ndarray | None = None  # float64 [3] where the last step left the robot


@dataclass(frozen=True)
class ShardStart:
    """Where a shard's drive begins: `pose` (x, y, yaw), or None for its own random free pose;
    `after`: the shard whose end that pose is (None: the robot was set down there)."""

    shard: str
    pose: tuple[float, float, float] | None = None
    after: str | None = None

    def to_json(self) -> dict:
        return {"shard": self.shard, "after": self.after, "pose": None if self.pose is None else list(self.pose)}

    @classmethod
    def from_json(cls, raw: dict, source: str) -> "ShardStart":
        """Read back to_json's dict; a malformed one raises ValueError naming `source`."""
        pose = raw.get("pose") if isinstance(raw, dict) else "missing"
        if (not isinstance(raw, dict) or not isinstance(raw.get("shard"), str)
                or not (raw.get("after") is None or isinstance(raw["after"], str))
                or not (pose is None or (isinstance(pose, list) and len(pose) == 3
                                         and all(isinstance(v, (int, float)) for v in pose)))):
            raise ValueError(f"{source}: expected {{shard: name, after: name or null, pose: [x, y, yaw] or null}}, "
                             f"got {raw!r}")
        return cls(raw["shard"], None if pose is None else tuple(float(v) for v in pose), raw["after"])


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
            progress: Callable[[int], None] | None = None, frame_sink=None, odometer=None,
            start_pose=None) -> Exploration:
    """Noise-driven episodes in the simulator for `n_steps` policy steps, from a random free pose
    (each, or only the first: collect_cfg.episode_start; the first at `start_pose`, an (x, y, yaw), if given), read by
    the wheel odometer of `odometer` (an OdometerConfig; None: exact wheel motion); frames are
    rendered only if asked. With `frame_sink` (e.g. `store.FrameStream`) each episode's frames are
    appended to it instead of being kept in memory (then `Exploration.frames` is None)."""
    from .sim.robot import SimRobot  # mujoco only where the simulator is used

    pose_rng, noises = episode_noise(collect_cfg, seed, n_steps)
    start_poses = world.sample_free_poses(pose_rng, len(noises), clearance=robot_cfg.radius)
    if start_pose is not None:
        start_poses[0] = start_pose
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
        end_pose = np.asarray(robot.pose, dtype=np.float64).copy()
    return Exploration(None if frame_sink is not None else frames, actions, pose, ends, odometry, end_pose)


def shard_starts(world, params) -> list[ShardStart]:
    """Each shard's start, in collect.shards order. collect.shard_start continue: the first shard at
    its own random pose, every later one where the one before it ended (its drive replayed without
    frames; the physics does not depend on rendering); random: each at its own random pose."""
    starts, end, before = [], None, None
    for k, shard in enumerate(params.collect.shards):
        chained = params.collect.shard_start == "continue" and before is not None
        start = ShardStart(shard.name, tuple(float(v) for v in end), before) if chained else ShardStart(shard.name)
        starts.append(start)
        if params.collect.shard_start == "continue" and k + 1 < len(params.collect.shards):
            end = explore(world, params.robot, params.camera, params.collect, shard.seed,
                          shard_steps(shard.minutes, params.robot.control_hz), with_frames=False,
                          start_pose=start.pose).end_pose
        before = shard.name
    return starts


def package_version() -> str:
    try:
        return metadata.version("minav")
    except metadata.PackageNotFoundError:  # running from a source tree
        from . import __version__

        return __version__


def write_shard_starts(folder: str | Path, starts: list[ShardStart]) -> None:
    """One <shard>.json per start in `folder`, replaced as a whole (atomic_dir)."""
    import json

    from .atomic import atomic_dir

    with atomic_dir(folder) as tmp:
        for start in starts:
            (tmp / f"{start.shard}.json").write_text(json.dumps(start.to_json()) + "\n")


def read_shard_start(path: str | Path, shard: str) -> ShardStart:
    """The start `write_shard_starts` wrote for `shard`; a missing, malformed or other shard's file
    raises ValueError naming `path`."""
    import json

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: missing: the starts stage writes each shard's start (dvc repro starts)")
    try:
        raw = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not JSON ({exc.msg}, line {exc.lineno})") from None
    start = ShardStart.from_json(raw, str(path))
    if start.shard != shard:
        raise ValueError(f"{path}: the start of shard {start.shard!r}, expected {shard!r}")
    return start


def shard_attrs(world, params, shard, start: ShardStart | None = None) -> dict:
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
        "after": None if start is None else start.after,  # the shard whose end this one drives on from
        "odometer": {"kind": "sim-wheel", **params.odometer.model_dump()},
        "minutes": shard.minutes,
        "image_size": [cam.height, cam.width],
        "package_version": package_version(),
        "mujoco_version": mujoco.__version__,
    }


def collect_shard(path: str | Path, params, shard, start: ShardStart | None = None,
                  progress: Callable[[int], None] | None = None) -> Exploration:
    """Collect shard `shard` (a ShardConfig) of `params` from `start` (None: its own random pose) and
    write it atomically to `path`."""
    from .sim.world import World

    world = World.from_config(params.world)
    n_steps = shard_steps(shard.minutes, params.robot.control_hz)
    cam = params.camera
    with stream_trajectory_shard(path, n_steps, cam.height, cam.width, params.collect.frame_chunk) as out:
        data = explore(world, params.robot, cam, params.collect, shard.seed, n_steps, progress=progress,
                       frame_sink=out.frames, odometer=params.odometer,
                       start_pose=None if start is None else start.pose)
        out.finish(data.actions, data.episode_ends, data.pose, shard_attrs(world, params, shard, start),
                   odometry=data.odometry)
    return data
