"""Import a plain folder: <frames_dir>/<timestamp_ns>.png|.jpg plus a CSV of timestamped commands.

The CSV has a time column, `t` (seconds) or `t_ns` (integer nanoseconds, the frames'
clock), and `vx`, `vy` (m/s), `wz` (rad/s). Only frames that land on a policy tick are read.
An optional odometry CSV (`ingest.odometry_csv`) has the same time column and the robot's
odometry poses `x`, `y` (m), `yaw` (rad); without it the folder imports without odometry.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from minav_core.config import Params
from minav_core.importers.align import NS, align_streams
from minav_core.importers.errors import BadCommandsError, EmptySourceError, IngestError
from minav_core.importers.images import encoded_image_to_rgb
from minav_core.importers.odometry import OdometryTrack
from minav_core.importers.shard import ImportedLog, decode_frames, imported_log

FRAME_SUFFIXES = (".png", ".jpg", ".jpeg")
VELOCITY_COLUMNS = ("vx", "vy", "wz")
POSE_COLUMNS = ("x", "y", "yaw")
NS_LOOKING_T = 1e10  # a t (seconds) column beyond this is 317 years: nanoseconds under the wrong name


def is_folder_log(path: Path, params: Params) -> bool:
    return path.is_dir() and (path / params.ingest.commands_csv).is_file()


def list_frames(frames_dir: Path) -> tuple[np.ndarray, list[Path]]:
    """Frame files sorted by the nanosecond timestamp in their name."""
    if not frames_dir.is_dir():
        raise EmptySourceError(f"{frames_dir}: frames folder not found (ingest.frames_dir)")
    files = [p for p in frames_dir.iterdir() if p.suffix.lower() in FRAME_SUFFIXES]
    if not files:
        raise EmptySourceError(f"{frames_dir}: no .png/.jpg frames")
    bad = [p.name for p in files if not p.stem.isdigit()]
    if bad:
        raise IngestError(f"{frames_dir / bad[0]}: frame names must be <timestamp_ns>{bad[0][-4:]}")
    stamps = np.array([int(p.stem) for p in files], dtype=np.int64)
    order = np.argsort(stamps, kind="stable")
    return stamps[order], [files[i] for i in order]


def read_timed_csv(path: Path, columns: tuple[str, ...], what: str) -> tuple[np.ndarray, np.ndarray]:
    """A CSV of a time column (t in seconds or t_ns) and `columns` -> (times int64 [M] ns,
    values float64 [M, len(columns)]), sorted by time; `what` names its rows in errors."""
    try:
        table = pd.read_csv(path)
    except Exception as exc:  # empty file, broken quoting, binary data
        raise BadCommandsError(f"{path}: not a readable CSV ({type(exc).__name__}: {exc})") from None
    time_cols = [c for c in ("t", "t_ns") if c in table.columns]
    missing = [c for c in columns if c not in table.columns]
    if len(time_cols) != 1 or missing:
        raise BadCommandsError(f"{path}: expected columns t (seconds) or t_ns, and {', '.join(columns)}; "
                               f"got {', '.join(map(str, table.columns)) or 'none'}")
    if table.empty:
        raise EmptySourceError(f"{path}: no {what} rows")
    cols = [time_cols[0], *columns]
    values = table[cols].apply(pd.to_numeric, errors="coerce")
    bad_rows = np.flatnonzero(values.isna().any(axis=1).to_numpy())
    if bad_rows.size:
        raise BadCommandsError(f"{path}: row {bad_rows[0] + 2} has a missing or non-numeric value in {', '.join(cols)}")
    t = values[time_cols[0]].to_numpy()
    if time_cols[0] == "t" and len(t) > 1 and (np.abs(t).max() > NS_LOOKING_T or np.median(np.diff(np.sort(t))) > 1e5):
        # seconds since 1970 stay below 1e10 until 2286 and rows are not a day apart: these are nanoseconds
        raise BadCommandsError(f"{path}: column t looks like nanoseconds (up to {np.abs(t).max():.4g}, rows "
                               f"{np.median(np.diff(np.sort(t))):.3g} apart); name it t_ns (t is in seconds)")
    times = np.round(t * NS).astype(np.int64) if time_cols[0] == "t" else t.astype(np.int64)
    order = np.argsort(times, kind="stable")
    return times[order], values[list(columns)].to_numpy(np.float64)[order]


def read_commands_csv(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """-> (times int64 [M] ns, velocities float64 [M, 3]), sorted by time."""
    return read_timed_csv(path, VELOCITY_COLUMNS, "command")


def read_odometry_csv(path: Path) -> OdometryTrack | None:
    """The odometry CSV's poses (t or t_ns, x, y, yaw), or None where the folder has no such file."""
    if not path.is_file():
        return None
    times, poses = read_timed_csv(path, POSE_COLUMNS, "odometry")
    return OdometryTrack.from_samples(times, poses, str(path))


def import_folder(path: str | Path, params: Params) -> ImportedLog:
    path = Path(path)
    cfg = params.ingest
    frames_dir, csv_path = path / cfg.frames_dir, path / cfg.commands_csv
    frame_ns, files = list_frames(frames_dir)
    cmd_ns, cmd_vel = read_commands_csv(csv_path)
    odometry_path = path / cfg.odometry_csv if cfg.odometry_csv else None
    odometry = None if odometry_path is None else read_odometry_csv(odometry_path)
    alignment = align_streams(
        frame_ns, cmd_ns, cmd_vel, rate_hz=params.robot.control_hz, tolerance_s=cfg.match_tolerance,
        max_gap_s=cfg.max_gap, min_steps=cfg.min_episode_steps,
        frames_label=f"{frames_dir}", commands_label=f"{csv_path}", odometry=odometry)
    images = ((str(files[i]), lambda f=files[i]: encoded_image_to_rgb(f.read_bytes())) for i in alignment.frame_index)
    frames = decode_frames(images, len(alignment.frame_index), params, f"read {frames_dir}")
    source = {"kind": "folder", "path": str(path), "frames_dir": cfg.frames_dir, "commands_csv": cfg.commands_csv,
              "time": "file-name timestamps and the CSV time column"}
    where = f"{odometry_path}: not found (ingest.odometry_csv)" if odometry_path else f"{path}: ingest.odometry_csv is null"
    return imported_log(frames, alignment, source, odometry, params, where, cmd_vel)
