"""Time-contrastive learning over exploration trajectories, with no pose anywhere, and an optional
inverse-dynamics objective on the commanded actions.

Pairs: an anchor frame and a positive 1..K policy steps away in the same episode (K =
`positive_steps`; at 2 Hz and the default speeds that is up to ~0.5 m and ~45 deg, the
pipeline's "same place"). A batch draws its anchors from a few worlds, so most negatives
of an anchor are other places of its own world (hard) and the rest other worlds (easy).

Loss: symmetric InfoNCE (NT-Xent) over the 2B embeddings: each view must pick its partner
among the other 2B - 1 by cosine similarity / temperature. Frames of the anchor's own
episode within K steps are neither positive nor negative (masked), since they show the
same place.

The time-contrastive loss asks the CLS token to ignore one step's motion, and the policy then
cannot see what an action did (benchmarks/motion_probe.py: held-out R^2 of the action from two
consecutive CLS tokens about 0.2). The inverse-dynamics objective (`motion_pairs` > 0) asks the
same token to keep it: a small head reads the embeddings of frames t and t+1 of one episode and
regresses the commanded action a_t, which a real robot records too (no pose). Its loss is the
squared error per action dimension over that dimension's variance (1 - R^2 on the batch).
Measured once, it gave the token a little more turn and the policy no gain (pretrain/README.md).
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn


class PairSampler:
    """Draws (anchor, positive) frame indices, `pairs // worlds` anchors from each of `worlds` worlds."""

    def __init__(self, episode_ends: np.ndarray, episode_world: np.ndarray, positive_steps: int,
                 pairs: int, worlds: int, seed: int):
        ends = np.asarray(episode_ends, dtype=np.int64)
        starts = np.concatenate([[0], ends[:-1]])
        lengths = ends - starts
        self.episode = np.repeat(np.arange(len(ends)), lengths)  # episode id per frame
        self.start, self.end = np.repeat(starts, lengths), np.repeat(ends, lengths)  # [start, end) per frame
        frame_world = np.repeat(np.asarray(episode_world, dtype=np.int64), lengths)
        usable = lengths[self.episode] >= 2
        self.by_world = [np.flatnonzero((frame_world == w) & usable) for w in np.unique(frame_world)]
        self.has_next = np.flatnonzero(np.arange(len(self.end)) + 1 < self.end)  # frames t with t + 1 in their episode
        self.k, self.pairs, self.worlds = positive_steps, pairs, worlds
        self.rng = np.random.default_rng(seed)

    def sample(self) -> tuple[np.ndarray, np.ndarray]:
        pick = self.rng.choice(len(self.by_world), size=self.worlds, replace=False)
        per = self.pairs // self.worlds
        anchor = np.concatenate([self.rng.choice(self.by_world[w], size=per) for w in pick])
        # positive: uniform over the other frames of the episode within k steps of the anchor
        lo = np.maximum(self.start[anchor], anchor - self.k)
        hi = np.minimum(self.end[anchor] - 1, anchor + self.k)
        positive = lo + np.floor(self.rng.uniform(size=anchor.size) * (hi - lo)).astype(np.int64)
        positive += positive >= anchor  # skip the anchor itself
        return anchor, positive

    def sample_steps(self, n: int) -> np.ndarray:
        """n frames t, each with its successor t + 1 in the same episode, uniform over all worlds."""
        return self.rng.choice(self.has_next, size=n)


class InverseDynamicsHead(nn.Module):
    """[z_t, z_{t+1}] -> a_t (a two-layer MLP; trained with the encoder, not shipped)."""

    def __init__(self, dim: int, action_dim: int = 3, hidden: int = 256):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(2 * dim, hidden), nn.GELU(), nn.Linear(hidden, action_dim))

    def forward(self, z_now: torch.Tensor, z_next: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([z_now, z_next], dim=1))


def motion_loss(predicted: torch.Tensor, actions: torch.Tensor, variance: torch.Tensor) -> torch.Tensor:
    """Mean over action dimensions of squared error / that dimension's variance in the data."""
    return ((predicted - actions).pow(2).mean(0) / variance).mean()


def same_place_mask(index: torch.Tensor, episode: torch.Tensor, window: int) -> torch.Tensor:
    """bool [M,M]: frames of one episode at most `window` steps apart (the diagonal included)."""
    return (episode[:, None] == episode[None, :]) & ((index[:, None] - index[None, :]).abs() <= window)


def info_nce(z: torch.Tensor, index: torch.Tensor, episode: torch.Tensor, window: int,
             temperature: float) -> tuple[torch.Tensor, torch.Tensor]:
    """z [2B,D] unit norm (anchors then positives); index/episode [2B]. Returns (loss, top-1 accuracy)."""
    m = z.shape[0]
    b = m // 2
    partner = torch.cat([torch.arange(b, m), torch.arange(0, b)])
    logits = (z @ z.T) / temperature
    masked = same_place_mask(index, episode, window)
    masked[torch.arange(m), partner] = False  # the partner stays as the positive
    logits = logits.masked_fill(masked, float("-inf"))
    loss = F.cross_entropy(logits, partner)
    accuracy = (logits.detach().argmax(dim=1) == partner).float().mean()
    return loss, accuracy
