"""The encode stage's work: every frame of a trajectory shard through the frozen encoder -> its
embedding shard (features + SSD), the next batch read and preprocessed while one runs."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from minav_core import store


@dataclass
class EncodedShard:
    path: Path  # the embedding shard written
    n_frames: int
    seconds: float  # wall time of the encoding (the model loaded and the shard opened before)
    ssd: np.ndarray  # per frame


def prepared_batches(traj, encoder, batch: int):
    """(start, stop, model input) per batch. A background thread reads the next batch and
    preprocesses it while the current one runs through the model (torch releases the GIL), as a
    data loader would. Frames are read in whole Zarr chunks, each decompressed once, however the
    batch size falls across chunk boundaries."""
    from concurrent.futures import ThreadPoolExecutor

    chunk = int(traj.frames.chunks[0])
    cached: dict = {"first": -1, "frames": None}  # the last chunk read (used by the worker thread only)

    def frames_of(start: int, stop: int) -> np.ndarray:
        parts = []
        while start < stop:
            first = start // chunk * chunk
            if cached["first"] != first:
                cached.update(first=first, frames=store.read_frames(traj, first, min(len(traj), first + chunk)))
            take = min(stop, first + chunk)
            parts.append(cached["frames"][start - first:take - first])
            start = take
        return parts[0] if len(parts) == 1 else np.concatenate(parts)

    def prepare(start: int, stop: int):
        return encoder.preprocess(frames_of(start, stop))

    bounds = [(s, min(len(traj), s + batch)) for s in range(0, len(traj), batch)]
    with ThreadPoolExecutor(max_workers=1) as pool:
        pending = pool.submit(prepare, *bounds[0]) if bounds else None
        for k, (start, stop) in enumerate(bounds):
            x = pending.result()
            if k + 1 < len(bounds):
                pending = pool.submit(prepare, *bounds[k + 1])
            yield start, stop, x


def encode_shard(traj, encoder, out: Path, shard: str, batch: int,
                 progress: Callable[[int], None] = lambda frames: None) -> EncodedShard:
    """Encode the opened trajectory shard `traj` (store.open_trajectory_shard) in batches of
    `batch` frames; write the float16 features, SSD and the encoder's description to the
    embedding shard `out` (atomically). `progress(frames)` after each batch."""
    n, dim = len(traj), encoder.info["dim"]
    emb = np.empty((n, dim), dtype=np.float16)
    ssd = np.empty(n, dtype=np.float32)
    start_time = time.perf_counter()
    for start, stop, x in prepared_batches(traj, encoder, batch):
        emb[start:stop], ssd[start:stop] = encoder.encode_preprocessed(x)
        progress(stop - start)
    seconds = time.perf_counter() - start_time
    attrs = {"encoder": encoder.info, "shard": shard, "n_frames": n,
             **{k: encoder.info[k] for k in ("id", "revision", "dim", "input_height", "input_width",
                                              "feature", "precision")}}
    return EncodedShard(store.write_embedding_shard(out, emb, ssd, attrs), n, seconds, ssd)
