"""encode@<shard>: data/traj/<shard>.zarr -> data/emb/<shard>.zarr (frozen features + SSD).

Depends only on its own trajectory shard and the `encode` params: adding a shard encodes only
that shard, and nothing computed over the whole dataset (centring, thresholds) happens here.
"""

from __future__ import annotations

import time
from pathlib import Path

from stages.common import emb_path, limit_threads, params_of, require_writable, shard_names, stage, traj_path


def _prepared_batches(traj, encoder, batch: int):
    """(start, stop, model input) per batch. A background thread reads the next batch and
    preprocesses it while the current one runs through the model (torch releases the GIL), as a
    data loader would. Frames are read in whole Zarr chunks, each decompressed once, however the
    batch size falls across chunk boundaries."""
    from concurrent.futures import ThreadPoolExecutor

    import numpy as np

    from minav_core import store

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


@stage
def main(shard: str, params: Path = Path("params.yaml")) -> None:
    import numpy as np
    from tqdm import tqdm

    from minav_core import store
    from minav_core.encoders import load_encoder

    p = params_of(params)

    limit_threads(p)
    if shard not in shard_names(p):
        raise ValueError(f"{params}: shard '{shard}' is not listed in collect.shards or ingest.shards ({', '.join(shard_names(p))})")
    require_writable(emb_path(shard))
    traj = store.open_trajectory_shard(traj_path(shard))
    encoder = load_encoder(p.encode)
    n, dim, batch = len(traj), encoder.info["dim"], p.encode.batch_size
    emb = np.empty((n, dim), dtype=np.float16)
    ssd = np.empty(n, dtype=np.float32)
    start_time = time.perf_counter()
    with tqdm(total=n, desc=f"encode@{shard}", unit="img", leave=False) as bar:
        for start, stop, x in _prepared_batches(traj, encoder, batch):
            emb[start:stop], ssd[start:stop] = encoder.encode_preprocessed(x)
            bar.update(stop - start)
    seconds = time.perf_counter() - start_time
    attrs = {"encoder": encoder.info, "shard": shard, "n_frames": n,
             **{k: encoder.info[k] for k in ("id", "revision", "dim", "input_height", "input_width",
                                              "feature", "precision")}}
    out = store.write_embedding_shard(emb_path(shard), emb, ssd, attrs)
    info = encoder.info
    print(f"encode@{shard}: {n} frames -> {out} (dim {dim}, {info['id']}, {info['feature']}, {info['precision']} "
          f"on {encoder.device.type}) in {seconds:.1f} s, {n / max(seconds, 1e-9):.0f} images/s; "
          f"SSD {np.min(ssd, initial=np.inf):.4g}..{np.max(ssd, initial=-np.inf):.4g}")
