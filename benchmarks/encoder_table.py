"""Offline encoder comparison on simulator frames: how well does cosine similarity rank places?

Run by hand from the repo root (minutes on one core):

    MUJOCO_GL=egl .venv/bin/python benchmarks/encoder_table.py [--world medium --steps 3000]

Data: `--steps` frames of pink-uniform exploration in `--world` (episodes of 300 steps, the
collect code itself), the database. Queries: `--queries` database frames re-rendered from a
slightly perturbed pose (shift uniform in +-0.1 m per axis, turn uniform in +-10 deg).

Ground truth "near": within 0.5 m and 45 deg (the evaluation's success tolerance). Pose
distance for the rank correlation: d = |dxy| + 0.5 m * |dyaw| / 45 deg.

Columns, per encoder, on raw cosine and after centring by the database-mean embedding:
- R@1: the database frame most similar to a perturbed query is truly near the query, searching
  the database without the query's own stretch of trajectory (the source frame and everything
  within `EXCLUDE_STEPS` of it in its episode), over the queries that have a near frame left:
  recognizing a place seen at another time, which is what uniform goals from G ask for.
- rho: Spearman of cosine against -pose distance over random database pairs; rho<2m: the same
  over pairs less than 2 m apart (does cosine rank the neighbourhood?).
- AUC: cosine separating near pairs from pairs >= 2 m apart (all pairs of a `--subset`).
- AP: average precision of cosine as a detector of near pairs among all pairs of the subset
  (the area under the precision-recall curve: the threshold-free version of P and R).
- thr / P / R: the threshold calibrated without ground truth (`goals.calibrate_thresholds`,
  default filter_goals params) and its precision and recall against "near" on all pairs of
  a random subset of the same size (`goals.threshold_precision_recall`); P@0.8: precision of
  the paper's fixed 0.8.
- img/s: `FrameEncoder.encode` throughput on this machine, `--threads` torch threads, the
  `auto` precision (bf16 on AMX/AVX512-BF16 CPUs).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

NEAR_M, NEAR_DEG, FAR_M = 0.5, 45.0, 2.0
COLUMNS = ("R@1", "rho", "rho<2m", "AUC", "AP", "thr", "P", "R", "P@0.8")
EXCLUDE_STEPS = 40  # R@1 ignores database frames this close in time to the query's source


def explore_frames(world_name: str, steps: int, seed: int):
    from minav_core.collect import explore
    from minav_core.config import CameraConfig, CollectConfig, RobotConfig, ShardConfig, WorldConfig
    from minav_core.sim.world import World

    world = World.from_config(WorldConfig(name=world_name))
    collect = CollectConfig(shards=[ShardConfig(name="bench", seed=seed, minutes=1)], episode_steps=300)
    return world, explore(world, RobotConfig(), CameraConfig(), collect, seed, steps)


def perturbed_queries(world, pose: np.ndarray, n: int, rng: np.random.Generator):
    """(source database index [n], perturbed pose [n,3]) with the perturbed position on free floor."""
    from minav_core.config import RobotConfig

    src, out = [], []
    while sum(len(s) for s in src) < n:
        i = rng.integers(0, len(pose), size=2 * n)
        q = pose[i] + np.column_stack([rng.uniform(-0.1, 0.1, (2 * n, 2)),
                                       np.deg2rad(rng.uniform(-10, 10, 2 * n))])
        ok = world.is_free(q[:, :2], clearance=RobotConfig().radius)
        src.append(i[ok])
        out.append(q[ok])
    return np.concatenate(src)[:n], np.concatenate(out)[:n]


def random_dinov3(root: Path, size: str) -> Path:
    """A seeded random-init DINOv3 ViT (4 registers, patch 16) saved where from_pretrained reads it."""
    import torch
    from transformers import DINOv3ViTConfig, DINOv3ViTModel

    dims = {"tiny": dict(hidden_size=192, intermediate_size=768, num_attention_heads=3),
            "small": dict(hidden_size=384, intermediate_size=1536, num_attention_heads=6)}[size]
    path = root / f"dinov3-{size}-random"
    torch.manual_seed(0)
    config = DINOv3ViTConfig(**dims, num_hidden_layers=12, patch_size=16, num_register_tokens=4)
    DINOv3ViTModel(config).save_pretrained(path)
    return path


def encoder_specs(root: Path, input_size: int) -> list[tuple[str, dict]]:
    specs = []
    for size in ("tiny", "small"):
        path = str(random_dinov3(root, size))
        specs += [(f"DINOv3-{size} random, CLS", dict(model=path, feature="cls")),
                  (f"DINOv3-{size} random, mean patch", dict(model=path, feature="mean")),
                  (f"DINOv3-{size} random, patches 4x4", dict(model=path, feature="grid", grid=4))]
    specs += [("random-cnn, 4x4", dict(model="random-cnn", feature="grid", grid=4)),
              ("random-cnn, 2x2", dict(model="random-cnn", feature="grid", grid=2)),
              ("random-cnn seed 1, 2x2", dict(model="random-cnn", feature="grid", grid=2, seed=1)),
              ("random-cnn, 1x1 (mean)", dict(model="random-cnn", feature="mean")),
              ("thumbnail 8x8", dict(model="thumbnail", feature="grid", grid=8)),
              ("thumbnail 4x4", dict(model="thumbnail", feature="grid", grid=4))]
    return [(label, {**kw, "input_height": input_size, "input_width": input_size}) for label, kw in specs]


def place_metrics(db: np.ndarray, q: np.ndarray, db_pose: np.ndarray, q_pose: np.ndarray, src: np.ndarray,
                  ends: np.ndarray, center: np.ndarray | None, subset: np.ndarray) -> dict:
    from scipy.stats import mannwhitneyu, spearmanr

    from minav_core import goals
    from minav_core.config import GoalsConfig

    if center is not None:
        db, q = goals.apply_center(db, center), goals.apply_center(q, center)
    sims = q @ db.T
    ep = goals.episode_ids(ends, len(db))
    t = np.arange(len(db))
    own = (ep[None, :] == ep[src][:, None]) & (np.abs(t[None, :] - src[:, None]) <= EXCLUDE_STEPS)
    sims[own] = -np.inf
    near_any = (goals.pose_near(q_pose[:, None], db_pose[None, :], NEAR_M, NEAR_DEG) & ~own).any(axis=1)
    best = np.argmax(sims, axis=1)
    recall1 = goals.pose_near(q_pose, db_pose[best], NEAR_M, NEAR_DEG)[near_any].mean()

    e, p = db[subset], db_pose[subset]
    iu, ju = np.triu_indices(subset.size, k=1)
    cos = (e @ e.T)[iu, ju]
    dxy = np.hypot(*(p[iu, :2] - p[ju, :2]).T)
    dyaw = np.abs(np.angle(np.exp(1j * (p[iu, 2] - p[ju, 2]))))
    near = (dxy <= NEAR_M) & (dyaw <= np.deg2rad(NEAR_DEG))
    far = dxy >= FAR_M
    pick = np.random.default_rng(0).choice(cos.size, min(cos.size, 200_000), replace=False)
    dpose = dxy + NEAR_M * dyaw / np.deg2rad(NEAR_DEG)
    rho = spearmanr(cos[pick], -dpose[pick]).statistic
    close = np.flatnonzero(dxy < FAR_M)
    close = close[np.random.default_rng(1).choice(close.size, min(close.size, 200_000), replace=False)]
    rho_close = spearmanr(cos[close], -dpose[close]).statistic
    auc = mannwhitneyu(cos[near], cos[far]).statistic / (near.sum() * far.sum())
    hits = near[np.argsort(-cos, kind="stable")]
    ap = (np.cumsum(hits)[hits] / (np.flatnonzero(hits) + 1)).mean()

    calib = goals.calibrate_thresholds(db, ends, GoalsConfig())  # db is centred already when asked
    pr = goals.threshold_precision_recall(db, db_pose, {"reward": calib["reward_threshold"], "paper": 0.8},
                                          n_frames=subset.size, distance=NEAR_M, heading_deg=NEAR_DEG)
    return {"n_queries": int(near_any.sum()), "R@1": recall1, "rho": rho, "rho<2m": rho_close, "AUC": auc, "AP": ap,
            "thr": calib["reward_threshold"],
            "P": pr["reward_precision"], "R": pr["reward_recall"], "P@0.8": pr["paper_precision"]}


def _fmt(v) -> str:
    return "-" if v is None else f"{v:.2f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="medium")
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--queries", type=int, default=400)
    ap.add_argument("--subset", type=int, default=2000)
    ap.add_argument("--input", type=int, default=128, help="encoder input height = width")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--only", default="", help="comma-separated label substrings to run")
    args = ap.parse_args()

    import torch

    from minav_core import goals
    from minav_core.config import CameraConfig, EncodeConfig, RobotConfig
    from minav_core.encoders import load_encoder
    from minav_core.sim.robot import SimBatch

    torch.set_num_threads(args.threads)
    t0 = time.perf_counter()
    world, data = explore_frames(args.world, args.steps, args.seed)
    rng = np.random.default_rng(args.seed + 1)
    src, q_pose = perturbed_queries(world, data.pose.astype(np.float64), args.queries, rng)
    with SimBatch(world, RobotConfig(), CameraConfig(), 1) as sim:
        q_frames = sim.render_at(q_pose)
    subset = np.sort(rng.choice(len(data.pose), min(args.subset, len(data.pose)), replace=False))
    print(f"{args.world}: {len(data.pose)} frames in {len(data.episode_ends)} episodes, {len(src)} queries "
          f"({time.perf_counter() - t0:.0f} s to simulate); torch threads {args.threads}", flush=True)

    header = "| encoder | D | centred | " + " | ".join(COLUMNS) + " | img/s |"
    rows = [header, "|" + "---|" * (header.count("|") - 1)]
    with tempfile.TemporaryDirectory() as tmp:
        for label, kw in encoder_specs(Path(tmp), args.input):
            if args.only and not any(s in label for s in args.only.split(",")):
                continue
            enc = load_encoder(EncodeConfig(**kw))
            enc.encode(data.frames[:8])  # warm-up
            t = time.perf_counter()
            db, _ = enc.encode(data.frames)
            ips = len(db) / (time.perf_counter() - t)
            q, _ = enc.encode(q_frames)
            for centred in (False, True):
                center = goals.embedding_center(db) if centred else None
                m = place_metrics(db, q, data.pose, q_pose, src, data.episode_ends, center, subset)
                rows.append(f"| {label} | {enc.info['dim']} | {'yes' if centred else 'no'} | "
                            + " | ".join(_fmt(m[k]) for k in COLUMNS)
                            + f" | {ips:.0f} |")
                print(rows[-1], flush=True)
    print(f"\nR@1 over {m['n_queries']} of {len(src)} queries; precision {enc.precision}, "
          f"input {args.input}x{args.input}, {time.perf_counter() - t0:.0f} s total\n")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
