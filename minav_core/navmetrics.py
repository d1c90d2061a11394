"""Navigation metrics over a set of episodes (numpy; scipy for the rank correlation).

For N episodes with success S_i in {0, 1}:
- success rate  SR  = mean S_i
- STL (success weighted by time length, the paper's eq.)
      STL = mean S_i * T*_i / max(T_i, T*_i)
  T_i is the episode's completion time, T*_i a reference time. In simulation T*_i is the
  shortest path from start to goal for the robot's disk (`World.shortest_path_length`) driven
  at the maximum surge speed: T*_i = l*_i / vx_max.
- SPL (success weighted by path length, Anderson et al. 2018)
      SPL = mean S_i * l*_i / max(p_i, l*_i)
  p_i is the path length the robot travelled, l*_i the shortest-path length.
- mean time: mean T_i over successful episodes (NaN when none succeeded), as the paper's
  table reports the completion time of successes.
- the Spearman ceiling of success rates measured over n episodes each (`spearman_ceiling`):
  how well a ranker that knew every checkpoint's true rate would correlate with them.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import spearmanr


def _as_arrays(success, value, reference) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    s = np.asarray(success, dtype=bool).reshape(-1)
    v = np.asarray(value, dtype=np.float64).reshape(-1)
    r = np.asarray(reference, dtype=np.float64).reshape(-1)
    if not (s.shape == v.shape == r.shape):
        raise ValueError(f"navmetrics: success, value and reference must have the same length, "
                         f"got {s.size}, {v.size}, {r.size}")
    if np.any(r < 0) or np.any(v < 0):
        raise ValueError("navmetrics: times and path lengths must be non-negative")
    return s, v, r


def _weighted(success, value, reference) -> float:
    s, v, r = _as_arrays(success, value, reference)
    if s.size == 0:
        return float("nan")
    denom = np.maximum(v, r)
    # A zero reference and zero value (start on the goal) counts as a perfect ratio.
    ratio = np.divide(r, denom, out=np.ones_like(r), where=denom > 0)
    return float(np.mean(s * ratio))


def success_rate(success) -> float:
    s = np.asarray(success, dtype=bool).reshape(-1)
    return float(s.mean()) if s.size else float("nan")


def stl(success, time, ref_time) -> float:
    """Success weighted by time length: mean S_i * T*_i / max(T_i, T*_i)."""
    return _weighted(success, time, ref_time)


def spl(success, path_len, shortest) -> float:
    """Success weighted by path length: mean S_i * l*_i / max(p_i, l*_i)."""
    return _weighted(success, path_len, shortest)


def mean_success_time(success, time) -> float:
    """Mean completion time of the successful episodes (NaN when there are none)."""
    s = np.asarray(success, dtype=bool).reshape(-1)
    t = np.asarray(time, dtype=np.float64).reshape(-1)
    return float(t[s].mean()) if s.any() else float("nan")


def path_length(xy: np.ndarray) -> np.ndarray:
    """Length of polylines xy [..., T, 2] (metres), summed over consecutive steps -> [...]."""
    xy = np.asarray(xy, dtype=np.float64)
    return np.linalg.norm(np.diff(xy, axis=-2), axis=-1).sum(axis=-1)


def spearman_ceiling(rates, episodes: int, draws: int = 2000, seed: int = 0) -> float | None:
    """The median Spearman correlation between success rates `rates` (one per checkpoint, each
    measured over `episodes` episodes) and binomial redraws of them with as many episodes: what
    a ranker that knew the true rates would score against rates measured this way, taking the
    measured rates for the true ones. Close checkpoints measured over few episodes cap it well
    below 1, so a ranking's Spearman reads against this, not against 1. The measured rates
    spread wider than the true ones (they carry the noise), so it reads a little high. None
    when undefined: under two checkpoints, or all rates equal."""
    p = np.asarray(rates, dtype=np.float64).reshape(-1)
    if p.size < 2 or np.ptp(p) == 0:
        return None
    if episodes < 1 or p.min() < 0 or p.max() > 1:
        raise ValueError(f"spearman_ceiling needs rates in [0, 1] and at least one episode, got {p.tolist()} over {episodes}")
    redraws = np.random.default_rng(seed).binomial(episodes, p, size=(draws, p.size)) / episodes
    rho = [spearmanr(p, r).statistic if np.ptp(r) > 0 else np.nan for r in redraws]  # a constant redraw ranks nothing
    return float(np.nanmedian(rho))
