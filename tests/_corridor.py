"""A synthetic corridor written through minav_core.store, for the relabel and TD3+BC tests.

A point moves along x in [0, 1] by 0.04 * a_0 per step (a_1, a_2 have no effect) under
uniform random actions. Its "embedding" is a unit-norm bank of Gaussian bumps over x, so
cosine similarity falls off with distance; pose = (5 x metres, 0, 0). Frames are 1x1 pixels
(training never reads them).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import yaml

from minav_core import store
from minav_core.config import load_params

STEP = 0.04  # corridor units per step at |a_0| = 1
METRES = 5.0  # corridor length in metres (pose x)
CENTRES = np.linspace(0, 1, 16)
WIDTH = 0.1
# The train settings the corridor tests are written for: image features and the similarity
# reward (the corridor has no map), 4-frame states and one-step TD. The shipped defaults
# (TrainConfig()) are map mode, 8 frames and 4-step TD; a test's `train` overrides these.
TRAIN = {"mode": "image", "reward": "similarity", "history": 4, "n_step": 1}
# The record of the bumps "encoder" (embedding shards, goal stats and so checkpoints carry it as
# they carry a real encoder's info; nothing rebuilds it from this).
ENCODER = {"kind": "builtin", "id": "corridor-bumps", "revision": None, "seed": 0, "sha256": "0" * 64,
           "dim": len(CENTRES), "feature": "mean", "grid": 1, "input_height": 1, "input_width": 1, "ssd_crop": 1.0,
           "precision": "fp32", "patch_size": [1, 1], "patch_grid": [1, 1]}


def features(x: np.ndarray) -> np.ndarray:
    f = np.exp(-((np.asarray(x)[..., None] - CENTRES) ** 2) / (2 * WIDTH**2))
    return (f / np.linalg.norm(f, axis=-1, keepdims=True)).astype(np.float32)


def rollout(rng: np.random.Generator, episodes: int, length: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    actions = rng.uniform(-1, 1, (episodes, length, 3)).astype(np.float32)
    x = np.empty((episodes, length))
    x[:, 0] = rng.uniform(0.05, 0.95, episodes)
    for t in range(1, length):
        x[:, t] = np.clip(x[:, t - 1] + STEP * actions[:, t - 1, 0], 0, 1)
    ends = np.arange(1, episodes + 1) * length
    return x.reshape(-1), actions.reshape(-1, 3), ends


def write_corridor(root: Path, shards: dict[str, int], length: int = 100, seed: int = 0,
                   goal_filter=lambda x: np.ones_like(x, bool), reward_threshold: float = 0.9,
                   center: np.ndarray | None = None, train: dict | None = None, distance: dict | None = None) -> Path:
    """Write shards {name: episodes}, data/goals/ and params.yaml under root; return the params path."""
    rng = np.random.default_rng(seed)
    xs = []
    for name, episodes in shards.items():
        x, actions, ends = rollout(rng, episodes, length)
        pose = np.stack([x * METRES, np.zeros_like(x), np.zeros_like(x)], axis=1)
        odometry = np.zeros_like(pose)  # its exact motion to the next frame (heading +x throughout)
        odometry[:-1, 0] = np.diff(pose[:, 0])
        frames = np.zeros((len(x), 1, 1, 3), np.uint8)
        store.write_trajectory_shard(root / f"data/traj/{name}.zarr", frames, actions, ends, pose, {"world": "corridor"},
                                     odometry=odometry)
        store.write_embedding_shard(root / f"data/emb/{name}.zarr", features(x), np.ones(len(x), np.float32),
                                    ENCODER)
        xs.append(x)
    x = np.concatenate(xs)
    (root / "data/goals").mkdir(parents=True, exist_ok=True)
    np.savez(root / "data/goals/goals.npz", goal_index=np.flatnonzero(goal_filter(x)).astype(np.int64),
             center=np.zeros(len(CENTRES), np.float32) if center is None else center.astype(np.float32))
    (root / "data/goals/stats.json").write_text(json.dumps(
        {"reward_threshold": reward_threshold, "success_threshold": reward_threshold, "encoder": ENCODER}))
    params = {"collect": {"shards": [{"name": n, "seed": i, "minutes": 1} for i, n in enumerate(shards)]},
              "train": TRAIN | (train or {}), "distance": distance or {}}
    path = root / "params.yaml"
    path.write_text(yaml.safe_dump(params))
    return path


def corridor_x(root: Path, params_path: Path) -> np.ndarray:
    """Positions of all frames in global order (from the stored pose)."""
    params = load_params(params_path)
    return np.concatenate([store.open_trajectory_shard(root / f"data/traj/{s.name}.zarr").pose[:, 0] / METRES
                           for s in params.collect.shards])
