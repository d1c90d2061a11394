"""Turn an aligned log into a trajectory shard (frames, normalized actions, episodes, odometry, no pose)."""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from minav_core import store
from minav_core.config import Params
from minav_core.importers.align import Alignment
from minav_core.importers.commands import out_of_range_fraction
from minav_core.importers.odometry import OdometryTrack, frame_odometry, no_odometry_warning
from minav_core.control import velocity_to_action


@dataclass
class ImportedLog:
    frames: np.ndarray  # uint8 [N, H, W, 3], fitted to the camera size
    alignment: Alignment  # tick times, held velocities, episode ends
    source: dict = field(default_factory=dict)  # where it came from: kind, path, topics or files
    odometry: np.ndarray | None = None  # float32 [N, 3] row t: the motion from frame t to t + 1; None: none recorded
    continuous: bool = False  # the odometry runs unbroken across every episode end: one drive
    warnings: list[str] = field(default_factory=list)  # one line each, for the stage to print


def imported_log(frames: np.ndarray, alignment: Alignment, source: dict, track: OdometryTrack | None,
                 params: Params, where: str) -> ImportedLog:
    """The log with its odometry rows (importers/odometry.py) where `track` is given, else with
    the warning that map mode cannot use it; `where` names the source in that warning."""
    if track is None:
        return ImportedLog(frames, alignment, source | {"odometry": None}, warnings=[no_odometry_warning(where)])
    a = alignment
    rows, continuous = frame_odometry(track, a.frame_ns, a.tick_ns, a.episode_ends, 1.0 / params.robot.control_hz,
                                      params.ingest.max_gap)
    return ImportedLog(frames, alignment, source | {"odometry": track.source}, rows, continuous)


def _package_version() -> str:
    try:
        return version("minav")
    except PackageNotFoundError:
        return "unknown"


def shard_attrs(log: ImportedLog, params: Params, clipped_fraction: float) -> dict:
    a, r, cam, ing = log.alignment, params.robot, params.camera, params.ingest
    return {
        "kind": "imported",
        "source": log.source,
        "robot": {"vx_max": r.vx_max, "vy_max": r.vy_max, "w_max": r.w_max,
                  "control_hz": r.control_hz, "smooth_hz": r.smooth_hz},
        "control_hz": r.control_hz,
        "action_ranges": {"vx": [0.0, r.vx_max], "vy": [-r.vy_max, r.vy_max], "wz": [-r.w_max, r.w_max]},
        "image_size": [cam.height, cam.width],
        "fit": ing.fit,
        "match_tolerance_s": ing.match_tolerance,
        "max_gap_s": ing.max_gap,
        "start_ns": int(a.tick_ns[0]),
        "end_ns": int(a.tick_ns[-1]),
        "ticks_total": a.ticks_total,
        "ticks_without_frame": a.ticks_without_frame,
        "ticks_stale_command": a.ticks_stale_command,
        "ticks_without_odometry": a.ticks_without_odometry,
        # one drive: the map chains the odometry across the episode ends (dataset.py track_end)
        "episode_start": "continue" if log.continuous else "separate",
        "clipped_fraction": clipped_fraction,
        "noise": None,  # recorded data: whatever drove the robot is unknown to the importer
        "package_version": _package_version(),
    }


def write_imported_shard(out: str | Path, log: ImportedLog, params: Params) -> dict:
    """Write data/traj/<name>.zarr atomically; return a short summary for the stage's last line."""
    v = log.alignment.velocity
    actions = velocity_to_action(v[:, 0], v[:, 1], v[:, 2], params.robot)
    clipped = out_of_range_fraction(v, params.robot)
    attrs = shard_attrs(log, params, clipped)
    store.write_trajectory_shard(out, log.frames, actions, log.alignment.episode_ends, None, attrs,
                                 chunk_rows=params.collect.frame_chunk, odometry=log.odometry)
    return {"frames": int(len(actions)), "episodes": int(len(log.alignment.episode_ends)),
            "minutes": len(actions) / params.robot.control_hz / 60.0, "clipped_fraction": clipped,
            "odometry": log.source.get("odometry"), "continuous": log.continuous}
