"""Dataset coverage (paper, section V-B): normalized entropies of binned data.

eta(z) = H(z_hat) / min(log2 K, log2 N), with H the Shannon entropy (bits) of the
histogram of z [N, P] on a regular grid. The grid spans the data range of each
dimension with bin width Delta = BIN_CONSTANT * range * N^(-1/P) (adaptive resolution,
Delta ~ N^(-1/P)), i.e. round(N^(1/P) / BIN_CONSTANT) bins per dimension and K bins in
all. With BIN_CONSTANT = 1 there are about as many bins as samples, so eta is near 1
only when the samples spread evenly over the whole box, and 0 when they pile into one bin.

States are the ground-truth positions (x, y) (P = 2), actions the 3-d normalized
commands (P = 3), and state-action pairs their concatenation (P = 5). An imported shard has
no ground truth: its states are the positions its own odometry integrates to (`odometry_track`,
drifting as the odometry does), so its entropies are its own, never pooled with another's frame.
"""

from __future__ import annotations

import numpy as np

BIN_CONSTANT = 1.0  # Delta = BIN_CONSTANT * range * N^(-1/P)


def normalized_entropy(z: np.ndarray) -> float:
    """eta(z) in [0, 1] for samples z [N, P] (or [N] for P = 1)."""
    z = np.asarray(z, dtype=np.float64)
    if z.ndim == 1:
        z = z[:, None]
    n, p = z.shape
    if n < 2:
        return 0.0
    bins = max(1, int(round(n ** (1.0 / p) / BIN_CONSTANT)))
    lo, hi = z.min(axis=0), z.max(axis=0)
    width = np.where(hi > lo, (hi - lo) / bins, 1.0)
    idx = np.clip(np.floor((z - lo) / width).astype(np.int64), 0, bins - 1)
    flat = np.ravel_multi_index(idx.T, (bins,) * p)
    counts = np.unique(flat, return_counts=True)[1]
    prob = counts / n
    entropy = float(-(prob * np.log2(prob)).sum())
    norm = min(p * np.log2(bins), np.log2(n))
    return 0.0 if norm <= 0 else float(np.clip(entropy / norm, 0.0, 1.0))


def coverage_metrics(pose: np.ndarray, actions: np.ndarray) -> dict[str, float]:
    """state_entropy over (x, y), action_entropy over the 3-d actions, state_action_entropy over both."""
    xy = np.asarray(pose, dtype=np.float64)[:, :2]
    a = np.asarray(actions, dtype=np.float64)
    return {
        "state_entropy": normalized_entropy(xy),
        "action_entropy": normalized_entropy(a),
        "state_action_entropy": normalized_entropy(np.concatenate([xy, a], axis=1)),
    }


def odometry_track(odometry: np.ndarray) -> np.ndarray:
    """A shard's odometry rows [N, 3] (row t: the motion from frame t to t + 1 in frame t's axes)
    -> the poses [N, 3] of its frames in one frame from frame 0, integrated through every row."""
    z = np.asarray(odometry, dtype=np.float64)
    pose = np.zeros((len(z), 3))
    for t in range(len(z) - 1):
        x, y, yaw = pose[t]
        c, s = np.cos(yaw), np.sin(yaw)
        pose[t + 1] = (x + c * z[t, 0] - s * z[t, 1], y + s * z[t, 0] + c * z[t, 1],
                       np.arctan2(np.sin(yaw + z[t, 2]), np.cos(yaw + z[t, 2])))
    return pose
