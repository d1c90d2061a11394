"""Batch augmentation of uint8 frames: a random resized crop and lighting changes, in torch.

The output is uint8 frames again, so the encoder sees them through exactly the preprocessing
of the encode stage (`encoders.features.to_model_input`). Lighting is not a parameter of the
simulated worlds; brightness, contrast and per-channel gain stand in for it here.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from minav_core.pretrain.config import AugmentConfig


def _uniform(n: int, lo: float, hi: float, gen: torch.Generator, *shape: int) -> torch.Tensor:
    return lo + (hi - lo) * torch.rand(n, *shape, generator=gen)


def augment_frames(frames: torch.Tensor, cfg: AugmentConfig, gen: torch.Generator, group: int = 1) -> torch.Tensor:
    """uint8 [B,H,W,3] -> uint8 [B,H,W,3], an independent draw per run of `group` consecutive frames
    (group 2: both frames of a motion pair get the same crop and light, so only their motion differs)."""
    if frames.shape[0] % group:
        raise ValueError(f"augment_frames: {frames.shape[0]} frames do not split into groups of {group}")
    b = frames.shape[0] // group
    x = frames.permute(0, 3, 1, 2).float().div_(255.0)
    # random resized crop: side fraction s = sqrt(area), centre anywhere the crop stays inside
    side = _uniform(b, cfg.crop_scale, 1.0, gen).sqrt()
    shift = (1.0 - side)[:, None] * _uniform(b, -1.0, 1.0, gen, 2)
    theta = torch.zeros(b, 2, 3)
    theta[:, 0, 0] = theta[:, 1, 1] = side
    theta[:, :, 2] = shift
    contrast = _uniform(b, 1 - cfg.contrast, 1 + cfg.contrast, gen, 1, 1, 1)
    bright = _uniform(b, 1 - cfg.brightness, 1 + cfg.brightness, gen, 1, 1, 1)
    gain = _uniform(b, 1 - cfg.color, 1 + cfg.color, gen, 3, 1, 1)
    theta, contrast, bright, gain = (t.repeat_interleave(group, dim=0) for t in (theta, contrast, bright, gain))
    grid = F.affine_grid(theta, list(x.shape), align_corners=False)
    x = F.grid_sample(x, grid, mode="bilinear", padding_mode="border", align_corners=False)
    # lighting: contrast about the frame mean, brightness, light colour
    mean = x.mean(dim=(1, 2, 3), keepdim=True)
    x = ((x - mean) * contrast + mean) * bright * gain
    return x.clamp_(0.0, 1.0).mul_(255.0).round_().to(torch.uint8).permute(0, 2, 3, 1).contiguous()
