"""When a robot decides it has arrived, from what it knows at run time (never the truth).

Rules (the artifact's `arrival`):
- `map`: its localized map pose lies within `distance` metres and `heading_deg` of the map
  pose its goal image was placed at (localize.py `MapLocalizer.place`);
- `similarity`: the paper's proxy, S = mean cos(f_h, goal) over the newest frames >= the
  artifact's calibrated success threshold (image-mode artifacts, which have no map);
- `map_and_similarity`: both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from minav_core.checkpoint import CheckpointError
from minav_core.posegraph import wrap

RULES = ("map", "similarity", "map_and_similarity")


@dataclass(frozen=True)
class ArrivalRule:
    rule: str
    distance: float = 0.5  # metres (map rules)
    heading_deg: float = 45.0  # degrees (map rules)

    @classmethod
    def from_meta(cls, meta: dict | None, where: str) -> "ArrivalRule":
        """The rule of an artifact's config.json `arrival` (one line naming what is wrong)."""
        if meta is None:
            raise CheckpointError(f"{where}: config.json has no arrival rule (made before the policy decided its own arrival): "
                                  "re-ship it with `dvc repro ship`")
        try:
            rule = cls(str(meta["rule"]), float(meta.get("distance", 0.5)), float(meta.get("heading_deg", 45.0)))
        except (KeyError, TypeError, ValueError):
            raise CheckpointError(f"{where}: config.json arrival must be {{rule, distance, heading_deg}}, got {meta!r}") from None
        if rule.rule not in RULES or rule.distance <= 0 or not 0 < rule.heading_deg <= 180:
            raise CheckpointError(f"{where}: config.json arrival.rule must be one of {', '.join(RULES)} with distance > 0 "
                                  f"and heading_deg in (0, 180], got {meta!r}")
        return rule

    def to_meta(self) -> dict:
        return {"rule": self.rule, "distance": self.distance, "heading_deg": self.heading_deg}

    @property
    def uses_map(self) -> bool:
        return self.rule != "similarity"

    def arrived(self, similarity: torch.Tensor, threshold: float, here: torch.Tensor | None = None,
                goal: torch.Tensor | None = None) -> torch.Tensor:
        """bool [B]: similarity [B] to the goal image; here, goal: map poses [B, 3] (map rules)."""
        sees = similarity >= threshold
        if not self.uses_map:
            return sees
        near = (here[:, :2] - goal[:, :2]).norm(dim=1) <= self.distance
        near &= wrap(here[:, 2] - goal[:, 2]).abs() <= math.radians(self.heading_deg)
        return near & sees if self.rule == "map_and_similarity" else near
