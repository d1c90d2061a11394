"""Turn an aligned log into a trajectory shard (frames, normalized actions, episodes, odometry, no pose)."""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Callable, Iterable

import numpy as np
from tqdm import tqdm

from minav_core import store
from minav_core.config import Params
from minav_core.importers.align import Alignment, drop_ticks
from minav_core.importers.commands import out_of_range_fraction
from minav_core.importers.errors import UnreadableImageError
from minav_core.importers.images import fit_frame
from minav_core.importers.odometry import OdometryTrack, frame_odometry, no_odometry_warning
from minav_core.control import velocity_to_action


@dataclass
class DecodedFrames:
    frames: np.ndarray  # uint8 [N, H, W, 3] fitted to the camera size (rows in `unreadable` left black)
    unreadable: list[int] = field(default_factory=list)  # rows whose image would not decode (skipped)
    first_unreadable: str = ""  # where the first of them is, and why
    source_sizes: list[list[int]] = field(default_factory=list)  # the distinct [height, width] decoded


def decode_frames(images: Iterable[tuple[str, Callable[[], np.ndarray]]], n: int, params: Params,
                  desc: str) -> DecodedFrames:
    """The `n` (where, decode) pairs of the ticks' frames, in row order, decoded to RGB and fitted by
    `fit_frame`. An UnreadableImageError stops the import with its `where`, or with
    ingest.bad_frames: skip, is counted and its row left for `imported_log` to drop."""
    cam, cfg = params.camera, params.ingest
    out = DecodedFrames(np.empty((n, cam.height, cam.width, 3), dtype=np.uint8))
    sizes: set[tuple[int, int]] = set()
    for row, (where, decode) in enumerate(tqdm(images, total=n, desc=desc, unit="frame", leave=False)):
        try:
            rgb = decode()
        except UnreadableImageError as exc:
            if cfg.bad_frames == "stop":
                raise UnreadableImageError(f"{where}: {exc} (ingest.bad_frames: skip imports without it)") from None
            out.unreadable.append(row)
            out.first_unreadable = out.first_unreadable or f"{where}: {exc}"
            out.frames[row] = 0
            continue
        sizes.add(tuple(int(v) for v in rgb.shape[:2]))
        out.frames[row] = fit_frame(rgb, cam.width, cam.height, cfg.fit)
    out.source_sizes = [list(hw) for hw in sorted(sizes)]
    return out


@dataclass
class ImportedLog:
    frames: np.ndarray  # uint8 [N, H, W, 3], fitted to the camera size
    alignment: Alignment  # tick times, held velocities, episode ends
    source: dict = field(default_factory=dict)  # where it came from: kind, path, topics or files, image sizes
    odometry: np.ndarray | None = None  # float32 [N, 3] row t: the motion from frame t to t + 1; None: none recorded
    continuous: bool = False  # the odometry runs unbroken across every episode end: one drive
    warnings: list[str] = field(default_factory=list)  # one line each, for the stage to print
    raw_clipped_fraction: float = 0.0  # of the recorded command messages, those outside the robot's ranges
    frames_unreadable: int = 0  # frames skipped as undecodable (ingest.bad_frames: skip)


def imported_log(decoded: DecodedFrames, alignment: Alignment, source: dict, track: OdometryTrack | None,
                 params: Params, where: str, raw_commands: np.ndarray) -> ImportedLog:
    """The log without its unreadable frames' ticks (`drop_ticks`), with its odometry rows
    (importers/odometry.py) where `track` is given, else with the warning that map mode cannot use
    it (`where` names the source there); `raw_commands` [M, 3] are the recorded velocities."""
    frames, warnings = decoded.frames, []
    if decoded.unreadable:
        alignment, kept = drop_ticks(alignment, decoded.unreadable, params.ingest.min_episode_steps)
        if not len(kept):
            raise UnreadableImageError(f"{decoded.first_unreadable}; with the {len(decoded.unreadable)} unreadable "
                                       f"frames skipped no {params.ingest.min_episode_steps} consecutive ticks remain")
        frames = frames[kept]
        warnings.append(f"skipped {len(decoded.unreadable)} unreadable frame(s), their ticks end episodes "
                        f"(ingest.bad_frames: skip); the first: {decoded.first_unreadable}")
    source = source | {"image_sizes": decoded.source_sizes}
    log = ImportedLog(frames, alignment, source, warnings=warnings,
                      raw_clipped_fraction=out_of_range_fraction(raw_commands, params.robot),
                      frames_unreadable=len(decoded.unreadable))
    if track is None:
        log.source["odometry"] = None
        log.warnings.append(no_odometry_warning(where))
        return log
    a = alignment
    log.odometry, log.continuous = frame_odometry(track, a.frame_ns, a.tick_ns, a.episode_ends,
                                                  1.0 / params.robot.control_hz, params.ingest.max_gap)
    log.source["odometry"] = track.source
    return log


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
        # clipped: the recorded command messages outside the ranges; the tick averages' share beside it
        "clipped_fraction": log.raw_clipped_fraction,
        "clipped_tick_fraction": clipped_fraction,
        "frames_unreadable": log.frames_unreadable,
        "source_image_size": (log.source.get("image_sizes") or [None])[0],  # [h, w] of the first decoded size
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
            "minutes": len(actions) / params.robot.control_hz / 60.0, "clipped_fraction": log.raw_clipped_fraction,
            "odometry": log.source.get("odometry"), "continuous": log.continuous}
