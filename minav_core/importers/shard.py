"""Turn an aligned log into a trajectory shard (frames, normalized actions, episodes, no pose)."""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from minav_core import store
from minav_core.config import Params
from minav_core.importers.align import Alignment
from minav_core.importers.commands import out_of_range_fraction
from minav_core.control import velocity_to_action


@dataclass
class ImportedLog:
    frames: np.ndarray  # uint8 [N, H, W, 3], fitted to the camera size
    alignment: Alignment  # tick times, held velocities, episode ends
    source: dict = field(default_factory=dict)  # where it came from: kind, path, topics or files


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
                                 chunk_rows=params.collect.frame_chunk)
    return {"frames": int(len(actions)), "episodes": int(len(log.alignment.episode_ends)),
            "minutes": len(actions) / params.robot.control_hz / 60.0, "clipped_fraction": clipped}
