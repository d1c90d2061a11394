"""filter-goals: all embedding shards -> data/goals/ (valid goal set, centre, thresholds).

Everything computed over the whole dataset lives here, after the per-shard encode: the SSD
quantile, the centring mean and the calibrated similarity thresholds. Global frame indices run
over the shards in the order of `Params.shard_names()` (collect.shards, then ingest.shards).
"""

from __future__ import annotations

import json
from pathlib import Path

from stages.common import emb_path, params_of, require_writable, shard_names, stage, traj_path, write_metrics

GOALS_DIR = Path("data/goals")
METRICS = Path("metrics/goals.json")
HIST_PLOT = Path("plots/ssd_hist.png")
EXTREMES_PLOT = Path("plots/ssd_extremes.png")
SHEET_FRAMES = 8  # frames per row of the contact sheet


def _load_shards(names: list[str]):
    """Embedding and trajectory shards, checked against each other and for one common encoder."""
    from minav_core import store
    from minav_core.shard_dims import require_one_dim

    embs, trajs = [store.open_embedding_shard(emb_path(name)) for name in names], []
    for name, emb in zip(names, embs):
        traj = store.open_trajectory_shard(traj_path(name))
        if len(emb) != len(traj):
            raise ValueError(f"{emb.path}: {len(emb)} embeddings but {traj.path} has {len(traj)} frames; "
                             f"re-run encode for shard '{name}'")
        if emb.attrs.get("encoder") != embs[0].attrs.get("encoder"):
            mine, first = emb.attrs.get("encoder") or {}, embs[0].attrs.get("encoder") or {}
            keys = sorted(k for k in mine.keys() | first.keys() if mine.get(k) != first.get(k))
            raise ValueError(f"{emb.path}: encoder differs from {embs[0].path} in {', '.join(keys)}; "
                             "re-encode all shards with the same encode params")
        trajs.append(traj)
    require_one_dim(embs)  # one encoder's attrs can still come with different dims: before any concatenation
    return embs, trajs


@stage
def main(params: Path = Path("params.yaml")) -> None:
    import numpy as np

    from minav_core import goals, store

    p = params_of(params)
    cfg = p.filter_goals
    require_writable(GOALS_DIR, METRICS, HIST_PLOT, EXTREMES_PLOT)
    embs, trajs = _load_shards(shard_names(p))
    emb = np.concatenate([e.embeddings for e in embs])
    ssd = np.concatenate([e.ssd for e in embs])
    sizes = np.array([len(t) for t in trajs])
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    episode_ends = np.concatenate([t.episode_ends + o for t, o in zip(trajs, offsets)])

    goal_index = goals.valid_goals(ssd, cfg)
    ssd_threshold = goals.ssd_threshold(ssd, cfg)
    center = goals.embedding_center(emb) if cfg.center else np.zeros(emb.shape[1], np.float32)
    if cfg.calibrate:
        calib = goals.calibrate_thresholds(emb, episode_ends, cfg, center=center)
        thresholds = {"reward_threshold": calib.pop("reward_threshold"),
                      "success_threshold": calib.pop("success_threshold")}
    else:
        calib, thresholds = {}, {"reward_threshold": cfg.reward_threshold, "success_threshold": cfg.success_threshold}

    metrics = {"n_frames": int(emb.shape[0]), "n_goals": int(goal_index.size),
               "kept_fraction": goal_index.size / emb.shape[0], "ssd_threshold": ssd_threshold,
               **thresholds, **{f"calib_{k}": v for k, v in calib.items()}}
    if all(t.pose is not None for t in trajs):
        pose = np.concatenate([t.pose for t in trajs])
        named = {"reward": thresholds["reward_threshold"], "success": thresholds["success_threshold"]}
        metrics |= goals.threshold_precision_recall(
            emb, pose, named, center=center, distance=p.evaluate.success_distance,
            heading_deg=p.evaluate.success_heading_deg)

    stats = {**metrics, "encoder": embs[0].attrs.get("encoder"), "center": cfg.center,
             "calibrated": cfg.calibrate, "shards": shard_names(p), "shard_sizes": sizes.tolist()}
    with store.atomic_dir(GOALS_DIR) as tmp:
        np.savez(tmp / "goals.npz", goal_index=goal_index, center=center)
        (tmp / "stats.json").write_text(json.dumps(stats, indent=2) + "\n")
    write_metrics(METRICS, metrics)
    _plot_histogram(ssd, ssd_threshold, metrics["kept_fraction"])
    _plot_extremes(ssd, trajs, offsets)
    print(f"filter-goals: {goal_index.size}/{emb.shape[0]} frames kept ({metrics['kept_fraction']:.1%}) "
          f"at SSD > {ssd_threshold:.4g}; reward threshold {thresholds['reward_threshold']:.3f}, "
          f"success {thresholds['success_threshold']:.3f}" + (" (calibrated)" if cfg.calibrate else "")
          + (f"; reward precision {metrics['reward_precision']:.2f} recall {metrics['reward_recall']:.2f}"
             if metrics.get("reward_precision") is not None and metrics.get("reward_recall") is not None else ""))


def _plot_histogram(ssd, threshold: float, kept: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.hist(ssd, bins=80, color="#4c72b0")
    ax.axvline(threshold, color="#c44e52", lw=2, label=f"threshold {threshold:.4g} (keeps {kept:.1%})")
    ax.set_xlabel("SSD (spatial std of normalized patch embeddings)")
    ax.set_ylabel("frames")
    ax.legend()
    fig.tight_layout()
    HIST_PLOT.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(HIST_PLOT, dpi=100)
    plt.close(fig)


def _plot_extremes(ssd, trajs, offsets) -> None:
    """Contact sheet: the lowest-SSD frames (rejected first) above the highest-SSD frames."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    order = np.argsort(ssd, kind="stable")
    k = min(SHEET_FRAMES, order.size)
    rows = {"lowest SSD": order[:k], "highest SSD": order[::-1][:k]}
    fig, axes = plt.subplots(2, k, figsize=(1.6 * k, 3.8), squeeze=False)
    for r, (label, index) in enumerate(rows.items()):
        for c, g in enumerate(index):
            shard = int(np.searchsorted(offsets, g, side="right") - 1)
            ax = axes[r, c]
            ax.imshow(trajs[shard].frames[int(g - offsets[shard])])
            ax.set_title(f"{ssd[g]:.4g}", fontsize=8)
            ax.set_xticks([])
            ax.set_yticks([])
        axes[r, 0].set_ylabel(label, fontsize=9)
    fig.tight_layout()
    EXTREMES_PLOT.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(EXTREMES_PLOT, dpi=100)
    plt.close(fig)
