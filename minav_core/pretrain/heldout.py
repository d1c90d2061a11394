"""Place recognition on held-out worlds: does cosine similarity mean "same place"?

View sets (rendered with `SimBatch.render_at` at the pipeline's camera): a database of `n_db`
views at uniform random free poses and headings, and `n_query` queries, each a database view
perturbed by up to `offset` metres and `yaw_deg` degrees. Embeddings are centred on the
database mean and renormalized first (`goals.apply_center`), as the pipeline does before every
cosine similarity.

Metrics per world (distances are Euclidean, in metres):
- recall@1: the top-1 database view of a query (by cosine) is near it: within `near_m` and
  `near_deg` of the query's pose (`goals.pose_near`).
- AUC: the probability that a near pair (< near_m and < near_deg) has a higher cosine than a far
  pair (> far_m), over all pairs of views (Mann-Whitney U / n_near n_far).
- cosine vs distance: mean cosine of pairs within `near_deg` heading, per distance bin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import mannwhitneyu

from minav_core.goals import apply_center, embedding_center, pose_near

DISTANCE_BINS = np.arange(0.0, 6.01, 0.25)  # metres, edges of the cosine-vs-distance curve


@dataclass
class ViewSet:
    world: str
    frames: np.ndarray  # uint8 [n_db + n_query, H, W, 3]: the database, then the queries
    pose: np.ndarray  # float [n_db + n_query, 3] (x, y, yaw)
    n_db: int


def _perturb(world, rng: np.random.Generator, source: np.ndarray, offset: float, yaw_deg: float,
             clearance: float) -> np.ndarray:
    """One free pose per source pose, within `offset` metres (uniform on the disk) and +-yaw_deg."""
    out = np.empty_like(source)
    todo = np.arange(len(source))
    for _ in range(100):
        if todo.size == 0:
            return out
        r = offset * np.sqrt(rng.uniform(size=todo.size))
        a = rng.uniform(-np.pi, np.pi, size=todo.size)
        xy = source[todo, :2] + np.column_stack([r * np.cos(a), r * np.sin(a)])
        ok = world.is_free(xy, clearance)
        yaw = source[todo, 2] + np.deg2rad(rng.uniform(-yaw_deg, yaw_deg, size=todo.size))
        out[todo[ok]] = np.column_stack([xy[ok], yaw[ok]])
        todo = todo[~ok]
    out[todo] = source[todo]  # a pose boxed in by walls keeps its position
    return out


def render_views(name: str, world_cfg, robot_cfg, camera_cfg, n_db: int = 600, n_query: int = 200,
                 offset: float = 0.25, yaw_deg: float = 15.0, seed: int = 0) -> ViewSet:
    """The database and query views of one world (seeded)."""
    from minav_core.sim.robot import SimBatch
    from minav_core.sim.world import World

    world = World.from_config(world_cfg)
    rng = np.random.default_rng(seed)
    db = world.sample_free_poses(rng, n_db, clearance=robot_cfg.radius)
    query = _perturb(world, rng, db[rng.choice(n_db, n_query, replace=False)], offset, yaw_deg, robot_cfg.radius)
    pose = np.concatenate([db, query])
    with SimBatch(world, robot_cfg, camera_cfg, n=1) as sim:
        frames = sim.render_at(pose)
    return ViewSet(name, frames, pose, n_db)


def place_metrics(emb: np.ndarray, views: ViewSet, near_m: float = 0.5, near_deg: float = 45.0,
                  far_m: float = 2.0) -> dict:
    """recall@1, AUC and the cosine-vs-distance curve of one world's embeddings [n_db + n_query, D]."""
    e = apply_center(np.asarray(emb, dtype=np.float32), embedding_center(emb[:views.n_db]))
    pose, n_db = views.pose, views.n_db
    sim = e @ e.T
    top = np.argmax(sim[n_db:, :n_db], axis=1)
    recall = float(pose_near(pose[n_db:], pose[top], near_m, near_deg).mean())
    i, j = np.triu_indices(len(e), k=1)
    cos = sim[i, j]
    dist = np.hypot(*(pose[i, :2] - pose[j, :2]).T)
    near = pose_near(pose[i], pose[j], near_m, near_deg)
    far = dist > far_m
    u = mannwhitneyu(cos[near], cos[far], alternative="greater").statistic
    auc = float(u / (near.sum() * far.sum()))
    aligned = pose_near(pose[i], pose[j], np.inf, near_deg)
    which = np.digitize(dist[aligned], DISTANCE_BINS) - 1
    counts = np.bincount(which, minlength=len(DISTANCE_BINS))[:len(DISTANCE_BINS) - 1]
    sums = np.bincount(which, weights=cos[aligned], minlength=len(DISTANCE_BINS))[:len(DISTANCE_BINS) - 1]
    curve = np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)
    return {"recall_at_1": recall, "auc": auc, "near_pairs": int(near.sum()), "far_pairs": int(far.sum()),
            "curve": curve, "curve_counts": counts}


def builtin_world_configs(names=("simple", "standard", "complex", "medium"), texture_seed: int = 0) -> dict:
    """The built-in worlds as the pipeline builds them (default texture seed)."""
    from minav_core.config import WorldConfig

    return {n: WorldConfig(name=n, texture_seed=texture_seed) for n in names}


def evaluate_encoder(encoder, view_sets: list[ViewSet]) -> dict:
    """Per-world metrics of a loaded FrameEncoder (the encode stage's path) and their means."""
    per_world = {views.world: place_metrics(encoder.encode(views.frames)[0], views) for views in view_sets}
    return {"worlds": per_world,
            "recall_at_1": float(np.mean([m["recall_at_1"] for m in per_world.values()])),
            "auc": float(np.mean([m["auc"] for m in per_world.values()]))}


def interleaved_throughput(encoders: dict, frames: np.ndarray, rounds: int = 3) -> dict[str, float]:
    """Median images/s per encoder over `rounds` rounds that visit every encoder in turn on the same
    frames, so a load change on a shared machine hits all encoders alike."""
    import time

    for enc in encoders.values():
        enc.encode(frames[:32])  # warm-up
    times: dict[str, list[float]] = {label: [] for label in encoders}
    for _ in range(rounds):
        for label, enc in encoders.items():
            t0 = time.perf_counter()
            enc.encode(frames)
            times[label].append(len(frames) / (time.perf_counter() - t0))
    return {label: float(np.median(v)) for label, v in times.items()}


def comparison_configs(model: str, random_dir: str, size: int) -> dict:
    """The encoders of the held-out table, by label: the encoder under test with each feature, a
    randomly initialised DINOv3 of the same configuration (saved in `random_dir`), random-cnn, thumbnail."""
    from minav_core.config import EncodeConfig

    common = dict(input_height=size, input_width=size, device="cpu", batch_size=128)
    return {
        "sim-encoder cls": EncodeConfig(model=model, feature="cls", **common),
        "sim-encoder mean": EncodeConfig(model=model, feature="mean", **common),
        "sim-encoder grid4": EncodeConfig(model=model, feature="grid", grid=4, **common),
        "random-init dinov3 cls": EncodeConfig(model=random_dir, feature="cls", **common),
        "random-init dinov3 grid4": EncodeConfig(model=random_dir, feature="grid", grid=4, **common),
        "random-cnn grid4": EncodeConfig(model="random-cnn", feature="grid", grid=4, **common),
        "thumbnail grid4": EncodeConfig(model="thumbnail", feature="grid", grid=4, **common),
    }


def reward_precision(encoder, explore_data) -> dict:
    """With a loaded FrameEncoder, on an exploration (frames, episode_ends, pose): the reward threshold
    that `calibrate_thresholds` derives without pose, and its precision / recall against true
    nearness (< 0.5 m, < 45 deg)."""
    from minav_core.config import GoalsConfig
    from minav_core.goals import calibrate_thresholds, threshold_precision_recall

    emb, _ = encoder.encode(explore_data.frames)
    center = embedding_center(emb)
    thresholds = calibrate_thresholds(emb, explore_data.episode_ends, GoalsConfig(), center=center)
    pr = threshold_precision_recall(emb, explore_data.pose, {"reward": thresholds["reward_threshold"]}, center=center)
    return {"reward_threshold": thresholds["reward_threshold"], "reward_precision": pr["reward_precision"],
            "reward_recall": pr["reward_recall"]}


def heldout_table(model: str, params, labels: list[str] | None = None, speed_frames: int = 512,
                  speed_rounds: int = 3, log=print) -> tuple[list[dict], dict[str, np.ndarray]]:
    """Rows (one per encoder: mean and per-world recall@1 and AUC, images/s by `interleaved_throughput`
    on `speed_frames` views, reward precision on an exploration of `standard`) and mean
    cosine-vs-distance curves, on the built-in worlds and the procedural held-out worlds of `params`
    (PretrainParams; sizes from `params.heldout`)."""
    import tempfile

    from minav_core.collect import explore
    from minav_core.config import CollectConfig, ShardConfig
    from minav_core.encoders import load_encoder
    from minav_core.pretrain.train import build_model
    from minav_core.pretrain.worlds import world_config
    from minav_core.sim.world import World

    h = params.heldout
    worlds = {**builtin_world_configs(), **{f"procedural-{s}": world_config(s) for s in h.seeds}}
    view_sets = [render_views(name, cfg, params.robot, params.camera, h.n_db, h.n_query, h.offset, h.yaw_deg, seed=i)
                 for i, (name, cfg) in enumerate(worlds.items())]
    explore_data = None
    if h.explore_steps:  # seed 0 and the collect defaults: the first steps of the pipeline's shard s0
        collect_cfg = CollectConfig(shards=[ShardConfig(name="s0", seed=0, minutes=1)])
        explore_data = explore(World.from_config(worlds["standard"]), params.robot, params.camera, collect_cfg, 0,
                               h.explore_steps)
    rows, curves = [], {}
    with tempfile.TemporaryDirectory() as random_dir:
        build_model(params.model, seed=12345).save_pretrained(random_dir)
        configs = comparison_configs(model, random_dir, params.model.input_size)
        labels = labels or list(configs)
        for label in labels:
            if label not in configs:
                raise ValueError(f"heldout: unknown encoder label '{label}' (expected one of {', '.join(configs)})")
        encoders = {label: load_encoder(configs[label]) for label in labels}
        speed = interleaved_throughput(encoders, np.concatenate([v.frames for v in view_sets])[:speed_frames],
                                       speed_rounds)
        for label, encoder in encoders.items():
            res = evaluate_encoder(encoder, view_sets)
            row = {"encoder": label, "recall_at_1": res["recall_at_1"], "auc": res["auc"],
                   "images_per_s": speed[label], "dim": encoder.info["dim"]}
            for name, m in res["worlds"].items():
                row[f"recall_at_1/{name}"], row[f"auc/{name}"] = m["recall_at_1"], m["auc"]
            if explore_data is not None:
                row.update(reward_precision(encoder, explore_data))
            rows.append(row)
            curves[label] = np.nanmean([m["curve"] for m in res["worlds"].values()], axis=0)
            log(f"{label}: recall@1 {row['recall_at_1']:.3f}  AUC {row['auc']:.3f}  {row['images_per_s']:.0f} images/s")
    return rows, curves


def plot_curves(curves: dict[str, np.ndarray], path) -> None:
    """Mean cosine vs distance, one line per encoder."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    centres = 0.5 * (DISTANCE_BINS[:-1] + DISTANCE_BINS[1:])
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for label, curve in curves.items():
        ax.plot(centres, curve, marker="o", ms=3, label=label)
    ax.axvspan(0, 0.5, color="green", alpha=0.08, label="near (< 0.5 m)")
    ax.axvspan(2.0, centres[-1], color="red", alpha=0.05, label="far (> 2 m)")
    ax.set_xlabel("distance between views (m), headings within 45 deg")
    ax.set_ylabel("mean cosine (centred)")
    ax.set_title("Held-out worlds: cosine similarity vs distance")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
