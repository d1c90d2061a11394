"""encode@<shard>: data/traj/<shard>.zarr -> data/emb/<shard>.zarr (frozen features + SSD).

Depends only on its own trajectory shard and the `encode` params: adding a shard encodes only
that shard, and nothing computed over the whole dataset (centring, thresholds) happens here.
The encoding itself is minav_core/encode_shard.py's.
"""

from __future__ import annotations

from pathlib import Path

from stages.common import emb_path, limit_threads, params_of, require_writable, shard_names, stage, traj_path


@stage
def main(shard: str, params: Path = Path("params.yaml")) -> None:
    import numpy as np
    from tqdm import tqdm

    from minav_core import store
    from minav_core.encode_shard import encode_shard
    from minav_core.encoders import load_encoder

    p = params_of(params)

    limit_threads(p)
    if shard not in shard_names(p):
        raise ValueError(f"{params}: shard '{shard}' is not listed in collect.shards or ingest.shards "
                         f"({', '.join(shard_names(p))})")
    require_writable(emb_path(shard))
    traj = store.open_trajectory_shard(traj_path(shard))
    encoder = load_encoder(p.encode)
    with tqdm(total=len(traj), desc=f"encode@{shard}", unit="img", leave=False) as bar:
        done = encode_shard(traj, encoder, emb_path(shard), shard, p.encode.batch_size, progress=bar.update)
    n, ssd, info = done.n_frames, done.ssd, encoder.info
    print(f"encode@{shard}: {n} frames -> {done.path} (dim {info['dim']}, {info['id']}, {info['feature']}, "
          f"{info['precision']} "
          f"on {encoder.device.type}) in {done.seconds:.1f} s, {n / max(done.seconds, 1e-9):.0f} images/s; "
          f"SSD {np.min(ssd, initial=np.inf):.4g}..{np.max(ssd, initial=-np.inf):.4g}")
