"""Zarr v3 shard stores: one immutable store per data shard, written atomically.

A shard is written under `<name>.tmp` beside its final path and renamed when complete,
so a killed run never leaves a half shard under the final name; the rerun removes the
stale temporary and starts afresh. Every writer seals its store last, and every open checks
that seal and that each chunk is present (`shard_check`), so a lost chunk is named, not read
as zeros. Readers validate the layout and raise `StoreError` with one line naming the file and
what was expected.
"""

from __future__ import annotations

import contextlib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np
import zarr
from zarr.codecs import ZstdCodec

from minav_core import shard_check
from minav_core.atomic import atomic_dir  # noqa: F401  (re-exported: store.atomic_dir)

# zstd level 1: about the default level's size on disk, at less CPU per frame (docs/decisions.md)
FRAME_CODEC = ZstdCodec(level=1)


class StoreError(ValueError):
    """A shard that is missing, truncated or laid out wrongly."""


def _time_chunked(group: zarr.Group, name: str, shape: tuple, dtype, chunk_rows: int) -> zarr.Array:
    chunks = (max(1, min(chunk_rows, shape[0])),) + tuple(shape[1:])
    # every chunk is written, all-zero ones too, so that a missing chunk file means a lost one
    return group.create_array(name, shape=shape, dtype=dtype, chunks=chunks, compressors=FRAME_CODEC,
                              config={"write_empty_chunks": True})


def write_arrays(group: zarr.Group, arrays: dict[str, np.ndarray], chunk_rows: int) -> None:
    """Write flat time-major arrays, chunked along time only (a few MB per chunk)."""
    for name, value in arrays.items():
        value = np.ascontiguousarray(value)
        _time_chunked(group, name, value.shape, value.dtype, chunk_rows)[...] = value


class FrameStream:
    """Append frames to a preallocated time-chunked array; whole chunks are compressed and
    written on a background thread while the caller renders the next ones."""

    def __init__(self, array: zarr.Array, chunk_rows: int):
        self._array, self._rows = array, chunk_rows
        self._buffer = np.empty((chunk_rows,) + array.shape[1:], dtype=array.dtype)
        self._filled = 0  # rows in the buffer
        self._written = 0  # rows handed to the writer thread
        self._pool = ThreadPoolExecutor(max_workers=1)
        self._pending = []

    def append(self, block: np.ndarray) -> None:
        while len(block):
            take = min(len(block), self._rows - self._filled)
            self._buffer[self._filled:self._filled + take] = block[:take]
            self._filled += take
            block = block[take:]
            if self._filled == self._rows:
                self._flush()

    def _flush(self) -> None:
        start, rows = self._written, self._buffer[:self._filled].copy()
        while len(self._pending) >= 2:  # bound the memory held by chunks waiting to be written
            self._pending.pop(0).result()
        self._pending.append(self._pool.submit(self._array.__setitem__, slice(start, start + len(rows)), rows))
        self._written += len(rows)
        self._filled = 0

    def close(self) -> int:
        """Write what is buffered, wait for the writer, return the number of rows written."""
        if self._filled:
            self._flush()
        for future in self._pending:
            future.result()
        self._pool.shutdown()
        return self._written


def _open_group(path: Path) -> zarr.Group:
    if not path.exists():
        raise StoreError(f"{path}: shard not found")
    try:
        group = zarr.open_group(str(path), mode="r", zarr_format=3)
    except Exception as exc:  # zarr raises several types for a broken store
        raise StoreError(f"{path}: not a readable Zarr v3 group ({type(exc).__name__}: {exc})") from None
    why = shard_check.problem(group, path)  # the writer's mark, shapes, dtypes, every chunk present
    if why:
        raise StoreError(f"{path}: {why}")
    return group


def _require(group: zarr.Group, path: Path, name: str, dtype: str, ndim: int) -> zarr.Array:
    if name not in group:
        raise StoreError(f"{path}: missing array '{name}'")
    arr = group[name]
    if str(arr.dtype) != dtype or arr.ndim != ndim:
        raise StoreError(f"{path}: array '{name}' is {arr.dtype} with {arr.ndim} dims, expected {dtype} with {ndim}")
    return arr


def _read(arr: zarr.Array, path: Path, name: str) -> np.ndarray:
    try:
        return arr[...]
    except Exception as exc:
        raise StoreError(f"{path}: array '{name}' is truncated or corrupt ({type(exc).__name__})") from None


# ---------------------------------------------------------------- trajectories
@dataclass
class TrajectoryShard:
    """frames uint8 [N,H,W,3]; actions float32 [N,3] in [-1,1]; episode_ends int64 [E] cumulative;
    pose float32 [N,3] (x, y, yaw) or None for real robots (ground truth: measuring only);
    odometry float32 [N,3] the robot's own (dx, dy, dyaw) from frame t to t + 1 in frame t's
    axes, or None where it recorded none; attrs: free-form description."""

    path: Path
    frames: zarr.Array  # lazy: frames are large
    actions: np.ndarray
    episode_ends: np.ndarray
    pose: np.ndarray | None
    attrs: dict
    odometry: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.actions.shape[0])


def _optional(arrays: dict, **optional: np.ndarray | None) -> dict:
    """arrays with the optional float32 [N, 3] ones (pose, odometry) that are given."""
    return arrays | {k: np.asarray(v, dtype=np.float32) for k, v in optional.items() if v is not None}


def write_trajectory_shard(path: str | Path, frames: np.ndarray, actions: np.ndarray,
                           episode_ends: np.ndarray, pose: np.ndarray | None, attrs: dict,
                           chunk_rows: int = 256, odometry: np.ndarray | None = None) -> Path:
    path = Path(path)
    arrays = _optional({
        "frames": np.asarray(frames, dtype=np.uint8),
        "actions": np.asarray(actions, dtype=np.float32),
        "episode_ends": np.asarray(episode_ends, dtype=np.int64),
    }, pose=pose, odometry=odometry)
    _check_trajectory(path, arrays["frames"].shape, arrays["actions"], arrays["episode_ends"], arrays.get("pose"),
                      arrays.get("odometry"))
    with atomic_dir(path) as tmp:
        group = zarr.open_group(str(tmp), mode="w", zarr_format=3)
        write_arrays(group, arrays, chunk_rows)
        group.attrs.update(attrs)
        shard_check.seal(group)
    return path


class TrajectoryStream:
    """A trajectory shard written while it is collected: frames stream into `<path>.tmp`,
    the small arrays come at `finish`, and only then is the store renamed into place."""

    def __init__(self, tmp: Path, n: int, height: int, width: int, chunk_rows: int):
        self.path, self.n = tmp, n
        self.group = zarr.open_group(str(tmp), mode="w", zarr_format=3)
        frames = _time_chunked(self.group, "frames", (n, height, width, 3), np.uint8, chunk_rows)
        self.frames = FrameStream(frames, min(chunk_rows, n))
        self._chunk_rows = chunk_rows

    def finish(self, actions: np.ndarray, episode_ends: np.ndarray, pose: np.ndarray | None, attrs: dict,
               odometry: np.ndarray | None = None) -> None:
        written = self.frames.close()
        arrays = _optional({"actions": np.asarray(actions, np.float32), "episode_ends": np.asarray(episode_ends, np.int64)},
                           pose=pose, odometry=odometry)
        _check_trajectory(self.path, (written,) + self.group["frames"].shape[1:], arrays["actions"],
                          arrays["episode_ends"], arrays.get("pose"), arrays.get("odometry"))
        if written != self.n:
            raise StoreError(f"{self.path}: {written} frames streamed, {self.n} announced")
        write_arrays(self.group, arrays, self._chunk_rows)
        self.group.attrs.update(attrs)
        shard_check.seal(self.group)


@contextlib.contextmanager
def stream_trajectory_shard(path: str | Path, n: int, height: int, width: int,
                            chunk_rows: int = 256) -> Iterator[TrajectoryStream]:
    """Yield a `TrajectoryStream`; the shard appears at `path` only after `finish` and a clean exit."""
    path = Path(path)
    with atomic_dir(path) as tmp:
        stream = TrajectoryStream(tmp, n, height, width, chunk_rows)
        yield stream
        if "actions" not in stream.group:
            raise StoreError(f"{path}: stream closed without finish()")


def _check_trajectory(path: Path, frame_shape: tuple, actions: np.ndarray, ends: np.ndarray,
                      pose: np.ndarray | None, odometry: np.ndarray | None = None) -> None:
    n = frame_shape[0]
    if len(frame_shape) != 4 or frame_shape[3] != 3:
        raise StoreError(f"{path}: frames must be [N,H,W,3], got {list(frame_shape)}")
    if actions.shape != (n, 3):
        raise StoreError(f"{path}: actions must be [{n},3], got {list(actions.shape)}")
    for name, arr in (("pose", pose), ("odometry", odometry)):
        if arr is not None and arr.shape != (n, 3):
            raise StoreError(f"{path}: {name} must be [{n},3], got {list(arr.shape)}")
    if odometry is not None and not np.isfinite(odometry).all():
        raise StoreError(f"{path}: odometry holds non-finite values")
    if ends.ndim != 1 or ends.size == 0 or ends[-1] != n or np.any(np.diff(ends) <= 0) or ends[0] <= 0:
        raise StoreError(f"{path}: episode_ends must be increasing cumulative ends finishing at N={n}")


def open_trajectory_shard(path: str | Path) -> TrajectoryShard:
    path = Path(path)
    group = _open_group(path)
    frames = _require(group, path, "frames", "uint8", 4)
    actions = _read(_require(group, path, "actions", "float32", 2), path, "actions")
    ends = _read(_require(group, path, "episode_ends", "int64", 1), path, "episode_ends")
    pose, odometry = (_read(_require(group, path, k, "float32", 2), path, k) if k in group else None
                      for k in ("pose", "odometry"))
    _check_trajectory(path, frames.shape, actions, ends, pose, odometry)
    return TrajectoryShard(path, frames, actions, ends, pose, shard_check.user_attrs(group), odometry)


def read_frames(shard: TrajectoryShard, start: int, stop: int) -> np.ndarray:
    return _read_slice(shard.frames, shard.path, "frames", start, stop)


def _read_slice(arr: zarr.Array, path: Path, name: str, start: int, stop: int) -> np.ndarray:
    try:
        return arr[start:stop]
    except Exception as exc:
        raise StoreError(f"{path}: array '{name}' is truncated or corrupt ({type(exc).__name__})") from None


# ---------------------------------------------------------------- embeddings
@dataclass
class EmbeddingShard:
    """embeddings float16 [N,D], L2-normalized; ssd float32 [N]; attrs: encoder id, revision, dim, input size."""

    path: Path
    embeddings: np.ndarray
    ssd: np.ndarray
    attrs: dict

    def __len__(self) -> int:
        return int(self.embeddings.shape[0])


def write_embedding_shard(path: str | Path, embeddings: np.ndarray, ssd: np.ndarray, attrs: dict,
                          chunk_rows: int = 4096) -> Path:
    path = Path(path)
    emb = np.asarray(embeddings, dtype=np.float16)
    ssd = np.asarray(ssd, dtype=np.float32)
    if emb.ndim != 2 or ssd.shape != (emb.shape[0],):
        raise StoreError(f"{path}: embeddings must be [N,D] and ssd [N], got {list(emb.shape)} and {list(ssd.shape)}")
    with atomic_dir(path) as tmp:
        group = zarr.open_group(str(tmp), mode="w", zarr_format=3)
        write_arrays(group, {"embeddings": emb, "ssd": ssd}, chunk_rows)
        group.attrs.update(attrs)
        shard_check.seal(group)
    return path


def open_embedding_shard(path: str | Path) -> EmbeddingShard:
    path = Path(path)
    group = _open_group(path)
    emb = _read(_require(group, path, "embeddings", "float16", 2), path, "embeddings")
    ssd = _read(_require(group, path, "ssd", "float32", 1), path, "ssd")
    if ssd.shape[0] != emb.shape[0]:
        raise StoreError(f"{path}: ssd has {ssd.shape[0]} rows, embeddings {emb.shape[0]}")
    return EmbeddingShard(path, emb, ssd, shard_check.user_attrs(group))
