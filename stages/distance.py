"""distance: learn the distance embedding of frames (minav_core/distance.py) -> data/distance/.

Reads data/emb, data/traj and data/goals (the reward threshold); writes data/distance/
(config.json + embedding.safetensors; "off" when distance.dim is 0 or train.mode is not image)
and metrics/distance.json. Its own stage, so that train parameters rerun train only.
"""

from __future__ import annotations

import sys
from pathlib import Path

from stages.common import DISTANCE_DIR, limit_threads, params_of, require_writable, stage, write_metrics

METRICS = Path("metrics/distance.json")


@stage
def main(params: Path = Path("params.yaml")) -> None:
    """Fit the distance embedding; save it and metrics/distance.json."""
    from tqdm import tqdm

    from minav_core.dataset import load_offline_data
    from minav_core.distance import fit_embedding, save_embedding
    from minav_core.device import resolve_device

    p = params_of(params)
    cfg = p.distance
    require_writable(DISTANCE_DIR, METRICS)
    limit_threads(p)
    if cfg.dim == 0 or p.train.mode != "image":
        save_embedding(DISTANCE_DIR, None, {})
        write_metrics(METRICS, {"dim": 0})
        print(f"distance: off ({'distance.dim is 0' if cfg.dim == 0 else f'train.mode is {p.train.mode}'})", file=sys.stderr)
        return
    data = load_offline_data(p).to(resolve_device(p.train.device, "train.device"))
    with tqdm(total=cfg.steps, desc="distance", unit="step", file=sys.stderr, mininterval=1.0) as bar:
        fit = fit_embedding(data, cfg, p.train, progress=bar.update)
    stats = {"dim": cfg.dim, "steps": cfg.steps, **{k: v for k, v in fit.stats.items() if v is not None}}
    save_embedding(DISTANCE_DIR, fit.embedding, stats)
    write_metrics(METRICS, stats)
    rho = fit.stats["embedding_distance_spearman"]
    print(f"distance: {cfg.steps} steps in {stats['embedding_seconds']:.0f} s, {data.feature_dim} -> {cfg.dim}"
          + ("" if rho is None else f"; Spearman V vs -true distance {rho:.2f} (poses measure only)"), file=sys.stderr)
