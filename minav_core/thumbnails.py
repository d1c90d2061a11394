"""Thumbnails: where the colours of a frame lie, a second descriptor for placing goal images.

The place encoder is trained to ignore small changes of view (its positives are frames a few
steps apart, pretrain/), so of the recorded frames most similar to a goal image the nearest is
often not the first. A thumbnail keeps the layout the encoder lets go of: the image averaged
down to size x size pixels, each channel's mean removed (the overall tint), unit norm. The
localizer re-ranks a goal image's most similar frames by both cosines (localize.py).
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F


def thumbnails(frames: np.ndarray, size: int, batch: int = 512) -> torch.Tensor:
    """uint8 [B, H, W, 3] -> float32 [B, 3 * size * size], unit norm."""
    frames = np.asarray(frames)
    if frames.dtype != np.uint8 or frames.ndim != 4 or frames.shape[3] != 3:
        raise ValueError(f"thumbnails: frames must be uint8 [B, H, W, 3], got {frames.dtype} {list(frames.shape)}")
    out = [torch.zeros(0, 3 * size * size)]
    for a in range(0, len(frames), batch):
        x = torch.from_numpy(np.ascontiguousarray(frames[a:a + batch])).permute(0, 3, 1, 2).float()
        t = F.adaptive_avg_pool2d(x, size)
        out.append(F.normalize((t - t.mean(dim=(2, 3), keepdim=True)).flatten(1), dim=1))
    return torch.cat(out)
