"""The valid goal set and the similarity thresholds that belong to an encoder (paper IV-B, IV-C).

- `valid_goals`: frames whose SSD exceeds a threshold, absolute or the `ssd_quantile` lowest
  fraction rejected (G = {o : sigma_spa(o) > delta_SSD}).
- `embedding_center` / `apply_center`: subtract the dataset-mean embedding and renormalize. Random
  and self-supervised features share a large common component; removing it spreads cosine
  similarity over [-1, 1] so that it ranks places instead of saying "all frames look alike".
- `calibrate_thresholds`: reward / success thresholds from the data alone, no pose needed:
  pairs of frames `near_steps` apart in one episode stand for "same place", pairs at least
  `far_steps` apart or from different episodes for "elsewhere" (see the function for the rule).
- `threshold_precision_recall`: in simulation, how well a threshold on cosine similarity picks out
  pairs that are truly near (within a distance and a heading) on all pairs of a random subset.

Inputs are numpy; `apply_center` also takes torch tensors so learning code can use it as is.
"""

from __future__ import annotations

import numpy as np

from minav_core.config import GoalsConfig

CALIBRATION_PAIRS = 100_000  # pairs sampled per kind (near, far) for calibration
PAIR_CHUNK = 16_384  # pairs gathered at once when computing row-wise cosines


# ---------------------------------------------------------------- valid goal set
def ssd_threshold(ssd: np.ndarray, cfg: GoalsConfig) -> float:
    """The SSD threshold: `cfg.ssd_threshold`, or the largest of the `ssd_quantile * N` lowest values
    (so that `ssd > threshold` rejects exactly that many when values are distinct)."""
    if cfg.ssd_threshold is not None:
        return float(cfg.ssd_threshold)
    ranked = np.sort(np.asarray(ssd, dtype=np.float32))
    k = int(np.floor(cfg.ssd_quantile * ranked.size))
    return float(ranked[k - 1]) if k > 0 else float(np.nextafter(ranked[0], np.float32(-np.inf)))


def valid_goals(ssd: np.ndarray, cfg: GoalsConfig) -> np.ndarray:
    """Global indices int64 [G] of frames with SSD above the threshold; ValueError if none is left."""
    ssd = np.asarray(ssd, dtype=np.float32)
    if ssd.size == 0:
        raise ValueError("filter_goals: no frames to choose goals from")
    threshold = ssd_threshold(ssd, cfg)
    index = np.flatnonzero(ssd > threshold).astype(np.int64)
    if index.size == 0:
        raise ValueError(f"filter_goals.ssd_threshold: {threshold:g} rejects every frame "
                         f"(SSD spans {ssd.min():.4g}..{ssd.max():.4g}; lower it or use ssd_quantile)")
    return index


# ---------------------------------------------------------------- centring
def embedding_center(emb: np.ndarray, chunk: int = 65_536) -> np.ndarray:
    """Mean embedding float32 [D], accumulated in float64 over row chunks (emb may be float16)."""
    total = np.zeros(emb.shape[1], dtype=np.float64)
    for start in range(0, emb.shape[0], chunk):
        total += emb[start:start + chunk].sum(axis=0, dtype=np.float64)
    return (total / max(1, emb.shape[0])).astype(np.float32)


def apply_center(emb, center):
    """(emb - center) / ||emb - center||, row-wise; numpy arrays or torch tensors (same type back).
    A zero center only renormalizes."""
    if isinstance(emb, np.ndarray):
        x = emb.astype(np.float32) - np.asarray(center, dtype=np.float32)
        return x / np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), 1e-12)
    import torch

    x = emb.float() - torch.as_tensor(center, dtype=torch.float32, device=emb.device)
    return x / torch.linalg.vector_norm(x, dim=-1, keepdim=True).clamp_min(1e-12)


# ---------------------------------------------------------------- pairs
def episode_ids(episode_ends: np.ndarray, n: int) -> np.ndarray:
    """Episode number of every frame int64 [N] from cumulative ends."""
    return np.searchsorted(np.asarray(episode_ends), np.arange(n), side="right").astype(np.int64)


def _rows(emb: np.ndarray, index: np.ndarray, center: np.ndarray | None) -> np.ndarray:
    rows = np.asarray(emb[index], dtype=np.float32)
    return rows if center is None else apply_center(rows, center)


def pair_cosine(emb: np.ndarray, i: np.ndarray, j: np.ndarray, center: np.ndarray | None = None) -> np.ndarray:
    """cos(emb[i], emb[j]) float32 [P] for unit-norm rows (centred first when `center` is given),
    gathered in chunks so the whole centred matrix is never materialized."""
    out = np.empty(i.size, dtype=np.float32)
    for s in range(0, i.size, PAIR_CHUNK):
        a, b = _rows(emb, i[s:s + PAIR_CHUNK], center), _rows(emb, j[s:s + PAIR_CHUNK], center)
        out[s:s + PAIR_CHUNK] = np.einsum("pd,pd->p", a, b)
    return out


def near_far_pairs(episode_ends: np.ndarray, n: int, cfg: GoalsConfig,
                   rng: np.random.Generator) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """Index pairs ((i, i + near_steps) in one episode, (i, j) >= far_steps apart or across episodes)."""
    ep = episode_ids(episode_ends, n)
    first = np.arange(max(0, n - cfg.near_steps))
    first = first[ep[first] == ep[first + cfg.near_steps]]
    if first.size == 0:
        raise ValueError(f"filter_goals.near_steps: no episode is longer than {cfg.near_steps} steps")
    if first.size > CALIBRATION_PAIRS:
        first = np.sort(rng.choice(first, CALIBRATION_PAIRS, replace=False))
    i, j = rng.integers(0, n, size=(2, 2 * CALIBRATION_PAIRS))
    keep = (ep[i] != ep[j]) | (np.abs(i - j) >= cfg.far_steps)
    i, j = i[keep][:CALIBRATION_PAIRS], j[keep][:CALIBRATION_PAIRS]
    if i.size == 0:
        raise ValueError(f"filter_goals.far_steps: no frame pair is {cfg.far_steps} steps apart; "
                         "collect longer episodes or lower far_steps")
    return (first, first + cfg.near_steps), (i, j)


# ---------------------------------------------------------------- calibration
def calibrate_thresholds(emb: np.ndarray, episode_ends: np.ndarray, cfg: GoalsConfig,
                         center: np.ndarray | None = None, seed: int = 0) -> dict[str, float]:
    """Reward and success thresholds from the data alone, on cosine after `apply_center(., center)`.

    Rule: the reward threshold is the similarity that three in four "same place" pairs reach
    (their lower quartile, `cfg.calib_near_quantile`; the stacked similarity the reward scores is
    stricter than one frame's), but never below what only 1% of the "elsewhere"
    pairs exceed (their 99th percentile, `cfg.calib_far_quantile`): a reward then means "as alike as
    frames a moment apart", and is rarely given for frames from elsewhere. The success proxy uses
    the same rule one notch looser (`calib_success_near_quantile` of near pairs, and the far
    quantile halfway to 1 less, e.g. 0.98), so it is never above the reward threshold.
    Returns both thresholds and the quantiles they came from."""
    rng = np.random.default_rng(seed)
    (ni, nj), (fi, fj) = near_far_pairs(episode_ends, emb.shape[0], cfg, rng)
    near, far = pair_cosine(emb, ni, nj, center), pair_cosine(emb, fi, fj, center)
    far_success_q = cfg.calib_far_quantile - (1.0 - cfg.calib_far_quantile)
    stats = {
        "near_q_reward": float(np.quantile(near, cfg.calib_near_quantile)),
        "near_q_success": float(np.quantile(near, cfg.calib_success_near_quantile)),
        "far_q_reward": float(np.quantile(far, cfg.calib_far_quantile)),
        "far_q_success": float(np.quantile(far, max(0.0, far_success_q))),
        "near_median": float(np.median(near)),
        "far_median": float(np.median(far)),
        "n_near_pairs": int(near.size),
        "n_far_pairs": int(far.size),
    }
    reward = min(1.0, max(stats["near_q_reward"], stats["far_q_reward"]))
    success = min(reward, max(stats["near_q_success"], stats["far_q_success"]))
    return {"reward_threshold": reward, "success_threshold": success, **stats}


# ---------------------------------------------------------------- ground truth (simulation)
def pose_near(a: np.ndarray, b: np.ndarray, distance: float = 0.5, heading_deg: float = 45.0) -> np.ndarray:
    """bool [...]: poses (x, y, yaw) within `distance` metres and `heading_deg` of each other."""
    d = np.hypot(a[..., 0] - b[..., 0], a[..., 1] - b[..., 1])
    dyaw = np.abs(np.angle(np.exp(1j * (a[..., 2] - b[..., 2]))))
    return (d <= distance) & (dyaw <= np.deg2rad(heading_deg))


def threshold_precision_recall(emb: np.ndarray, pose: np.ndarray, thresholds: dict[str, float],
                               center: np.ndarray | None = None, n_frames: int = 3000, seed: int = 0,
                               distance: float = 0.5, heading_deg: float = 45.0) -> dict[str, float | int | None]:
    """Precision P(near | cos >= t) and recall P(cos >= t | near) of every named threshold, over all
    pairs i < j of a random subset of `n_frames` frames. None where undefined (nothing predicted/near)."""
    rng = np.random.default_rng(seed)
    pick = np.sort(rng.choice(emb.shape[0], min(n_frames, emb.shape[0]), replace=False))
    e = _rows(emb, pick, center)
    iu, ju = np.triu_indices(pick.size, k=1)
    cos = (e @ e.T)[iu, ju]
    truth = pose_near(pose[pick][iu], pose[pick][ju], distance, heading_deg)
    out: dict[str, float | int | None] = {"pose_pairs": int(cos.size), "pose_near_pairs": int(truth.sum())}
    for name, t in thresholds.items():
        said = cos >= t
        hits = int((said & truth).sum())
        out[f"{name}_precision"] = hits / int(said.sum()) if said.any() else None
        out[f"{name}_recall"] = hits / int(truth.sum()) if truth.any() else None
    return out
