"""From a backbone's patch grid to the frame feature phi(o) and the SSD (paper IV-B)."""

from __future__ import annotations

import torch
import torch.nn.functional as F

# ImageNet statistics: DINOv2/DINOv3 were trained on inputs normalized with these.
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def to_model_input(frames: torch.Tensor, height: int, width: int) -> torch.Tensor:
    """uint8 [B,H,W,3] -> float [B,3,height,width]: bilinear antialiased resize, [0,1], ImageNet mean/std.

    The result is NCHW in channels-last memory (what oneDNN convolutions prefer on CPU), so the
    frames are converted and scaled in their own layout, without a transposing copy. On CPU the
    resize runs on uint8 (torch's fast channels-last path, as PIL does); on GPUs on floats."""
    x = frames.permute(0, 3, 1, 2)  # NCHW view of NHWC memory
    resize = x.shape[-2:] != (height, width)
    if resize and x.device.type == "cpu":
        x = F.interpolate(x, size=(height, width), mode="bilinear", antialias=True, align_corners=False)
    x = x.contiguous(memory_format=torch.channels_last).float()
    if resize and x.device.type != "cpu":
        x = F.interpolate(x, size=(height, width), mode="bilinear", antialias=True, align_corners=False)
        x = x.contiguous(memory_format=torch.channels_last)
    b, _, h, w = x.shape
    std = x.new_tensor(IMAGENET_STD)
    mean = x.new_tensor(IMAGENET_MEAN)
    # (x/255 - mean) / std in place on the NHWC memory seen as rows of w*3 values: a per-channel
    # broadcast over an innermost size-3 axis is several times slower than over whole rows
    rows = x.permute(0, 2, 3, 1).view(b * h, w * 3)
    rows.mul_((1.0 / (255.0 * std)).repeat(w)).sub_((mean / std).repeat(w))
    return x


def pooled_feature(patches: torch.Tensor, cls: torch.Tensor | None, feature: str, grid: int) -> torch.Tensor:
    """phi(o), L2-normalized float32 [B,D]: the CLS token, the mean patch token, or the patch grid
    average-pooled to grid x grid and flattened (channel-major)."""
    if feature == "cls":
        if cls is None:
            raise ValueError("encode.feature: 'cls' needs a model with a CLS token (use 'grid' or 'mean')")
        vec = cls.float()
    elif feature == "mean":
        vec = patches.mean(dim=(2, 3), dtype=torch.float32)
    else:  # pooled in the backbone's dtype (already rounded to it), then widened: far less to convert
        vec = F.adaptive_avg_pool2d(patches, grid).flatten(1).float()
    return F.normalize(vec, dim=1)


def crop_window(size: int, crop: float) -> slice:
    """The centred `crop` fraction of `size` positions (at least 2 where there are 2)."""
    keep = min(size, max(2, round(size * crop)))
    start = (size - keep) // 2
    return slice(start, start + keep)


def spatial_std(patches: torch.Tensor, crop: float) -> torch.Tensor:
    """SSD sigma_spa per frame, float32 [B]: L2-normalize every patch embedding, keep the centre
    `crop` fraction of the grid per side, std over spatial positions per channel, mean over channels."""
    h, w = patches.shape[-2:]
    crop_grid = patches[:, :, crop_window(h, crop), crop_window(w, crop)]  # crop first: fewer to normalize
    p = F.normalize(crop_grid.permute(0, 2, 3, 1).flatten(1, 2).float(), dim=2)  # [B, positions, C]
    # population std over positions, two-pass (torch's own std kernel is much slower on CPU)
    return (p - p.mean(dim=1, keepdim=True)).square().mean(dim=1).sqrt().mean(dim=1)
