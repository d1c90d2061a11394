"""Run-time pose on a map of recorded frames: odometry predicts, image retrieval corrects.

The map is the recorded frames' embeddings (centred, unit norm) and their map poses
(minav_core/posegraph.py). A robot starts at the map pose of its most similar recorded
frame. Each step its odometry moves the estimate; the `top_k` most similar recorded frames
whose map positions lie within `gate` metres of that prediction correct it by `gain` of the
difference to their mean pose, weighted by softmax(cosine / `correction_temperature`) (0: to
the one nearest the prediction alone): one recorded view is a noisy guess of where the robot
stands, and the similar views around it average that noise down. A robot that finds no such
frame `max_misses` steps in a row is lost and restarts from its most similar frame alone. Retrieval by itself (gain 1,
top_k 1, no odometry) is the special case the estimate falls back to.

A goal image is placed where its recorded frame lies: of its `goal_candidates` most similar
frames, the one whose embedding cosine plus `goal_thumbnail_weight` times thumbnail cosine
(thumbnails.py) is highest; without thumbnails, the most similar. With `goal_average_radius`
> 0 the goal's position is the mean of the candidates lying within that radius of the best
one's map position, weighted by softmax(score / `goal_average_temperature`), and its heading
the best one's: neighbouring recorded views of one place score alike, and their weighted mean
lies nearer the goal than any one of them.
"""

from __future__ import annotations

import torch

from minav_core.config import MapConfig
from minav_core.posegraph import compose, wrap


class MapLocalizer:
    """Pose estimates [n, 3] (float64) of n robots on one map, updated per row."""

    def __init__(self, bank: torch.Tensor, poses: torch.Tensor, n: int, cfg: MapConfig = MapConfig(),
                 thumbs: torch.Tensor | None = None):
        if bank.ndim != 2 or poses.shape != (bank.shape[0], 3):
            raise ValueError(f"map: {bank.shape[0]} embeddings need poses of shape [{bank.shape[0]}, 3], got {list(poses.shape)}")
        if thumbs is not None and (thumbs.ndim != 2 or thumbs.shape[0] != bank.shape[0]):
            raise ValueError(f"map: {bank.shape[0]} embeddings need thumbnails [{bank.shape[0]}, T], got {list(thumbs.shape)}")
        self.bank, self.poses, self.cfg = bank.float(), poses.double(), cfg
        self.thumbs = None if thumbs is None else thumbs.float()
        self.estimate = torch.zeros(n, 3, dtype=torch.float64)
        self.misses = torch.zeros(n, dtype=torch.long)

    def similar(self, feat: torch.Tensor, k: int):
        """The k most similar recorded frames (cosines [B, k] `.values`, frame indices `.indices`), most similar first."""
        return (feat.float() @ self.bank.T).topk(min(k, self.bank.shape[0]), dim=1)

    def candidates(self, feat: torch.Tensor) -> torch.Tensor:
        """Map poses [B, k, 3] of the top_k most similar recorded frames, most similar first."""
        return self.poses[self.similar(feat, self.cfg.top_k).indices]

    def retrieve(self, feat: torch.Tensor) -> torch.Tensor:
        """The map pose of the most similar recorded frame [B, 3] (goal images, restarts)."""
        return self.candidates(feat)[:, 0]

    def place(self, feat: torch.Tensor, thumb: torch.Tensor | None = None) -> torch.Tensor:
        """The map pose [B, 3] of goal images (embeddings [B, D], thumbnails [B, T] or None)."""
        if thumb is None or self.thumbs is None or self.cfg.goal_candidates == 1:
            return self.retrieve(feat)
        top = self.similar(feat, self.cfg.goal_candidates)
        score = top.values + self.cfg.goal_thumbnail_weight * torch.einsum("bt,bkt->bk", thumb.float(), self.thumbs[top.indices])
        cand = self.poses[top.indices]  # [B, K, 3]
        best = cand[torch.arange(len(cand)), score.argmax(dim=1)]
        if self.cfg.goal_average_radius == 0:
            return best
        near = (cand[..., :2] - best[:, None, :2]).norm(dim=2) <= self.cfg.goal_average_radius  # the best one always
        w = torch.softmax(score.double() / self.cfg.goal_average_temperature, dim=1) * near
        return torch.cat([(w[..., None] * cand[..., :2]).sum(1) / w.sum(1, keepdim=True), best[:, 2:]], dim=1)

    def reset(self, rows: torch.Tensor, feat: torch.Tensor) -> torch.Tensor:
        self.estimate[rows] = self.retrieve(feat)
        self.misses[rows] = 0
        return self.estimate[rows]

    def update(self, rows: torch.Tensor, feat: torch.Tensor, odometry: torch.Tensor) -> torch.Tensor:
        """Move rows by their odometry [B, 3] (relative motions in their own axes), correct by
        the images' features [B, D]; returns their estimates [B, 3]."""
        pred = compose(self.estimate[rows], odometry.double())
        top = self.similar(feat, self.cfg.top_k)
        cand = self.poses[top.indices]  # [B, k, 3], most similar first
        gap = (cand[..., :2] - pred[:, None, :2]).norm(dim=2)
        inside = gap <= self.cfg.gate
        hit = inside.any(dim=1)
        target = self._target(pred, cand, top.values, gap, inside)
        step = torch.cat([target[:, :2] - pred[:, :2], wrap(target[:, 2:] - pred[:, 2:])], 1)
        corrected = pred + self.cfg.gain * step
        corrected[:, 2] = wrap(corrected[:, 2])
        misses = torch.where(hit, 0, self.misses[rows] + 1)
        lost = misses >= self.cfg.max_misses
        est = torch.where(hit[:, None], corrected, pred)
        est[lost] = cand[lost, 0]
        self.estimate[rows], self.misses[rows] = est, torch.where(lost, 0, misses)
        return est

    def _target(self, pred, cand, cosine, gap, inside) -> torch.Tensor:
        """The pose [B, 3] a correction moves toward: the candidates within the gate averaged by
        softmax(cosine / correction_temperature), or at temperature 0 the one nearest the prediction."""
        rows = torch.arange(len(pred))
        if self.cfg.correction_temperature == 0:
            return cand[rows, gap.argmin(dim=1)]
        w = torch.softmax(cosine.double() / self.cfg.correction_temperature, dim=1) * inside
        w = w / w.sum(1, keepdim=True).clamp_min(1e-300)  # rows without a candidate inside are not corrected
        turn = wrap(cand[..., 2] - pred[:, None, 2])
        yaw = pred[:, 2] + torch.atan2((w * turn.sin()).sum(1), (w * turn.cos()).sum(1))
        return torch.cat([(w[..., None] * cand[..., :2]).sum(1), yaw[:, None]], dim=1)
