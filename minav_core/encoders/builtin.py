"""Built-in encoders that need no download: a seeded random conv net and a thumbnail.

Both follow the backbone protocol of `FrameEncoder`: `forward(x)` takes the ImageNet-normalized
input [B,3,H,W] and returns `BackboneOutput(patches [B,C,h,w], cls None, ssd_patches)`.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from minav_core.encoders.base import BackboneOutput
from minav_core.encoders.features import IMAGENET_MEAN, IMAGENET_STD


class RandomCNN(nn.Module):
    """Three seeded random conv layers (He init, stride 2 each): a [B,128,H/8,W/8] feature map whose
    positions act as patch embeddings, for the pooled feature and for SSD alike."""

    patch_size = (8, 8)  # total stride
    revision = "random-cnn/1"

    def __init__(self, seed: int):
        super().__init__()
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            self.net = nn.Sequential(
                nn.Conv2d(3, 32, 5, stride=2, padding=2), nn.ReLU(),
                nn.Conv2d(32, 64, 3, stride=2, padding=1), nn.ReLU(),
                nn.Conv2d(64, 128, 3, stride=2, padding=1), nn.ReLU(),
            )
            for layer in self.net:
                if isinstance(layer, nn.Conv2d):
                    nn.init.kaiming_normal_(layer.weight, nonlinearity="relu")
                    nn.init.zeros_(layer.bias)

    def forward(self, x: torch.Tensor) -> BackboneOutput:
        fmap = self.net(x)
        return BackboneOutput(fmap, None, fmap)


class Thumbnail(nn.Module):
    """The image itself as the feature map (grid pooling = an area-resized thumbnail). SSD is taken
    over 8x8-pixel patches of the [0,1] image, each patch's pixels flattened into one vector."""

    patch_size = (8, 8)  # the SSD patches
    revision = "thumbnail/1"

    def __init__(self, seed: int = 0):  # no weights; the seed is accepted for a uniform signature
        super().__init__()
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)

    def forward(self, x: torch.Tensor) -> BackboneOutput:
        b, _, h, w = x.shape
        ph, pw = self.patch_size
        raw = x * self.std + self.mean  # back to [0,1]: a flat wall patch then has one direction
        patches = F.unfold(raw, kernel_size=(ph, pw), stride=(ph, pw)).view(b, 3 * ph * pw, h // ph, w // pw)
        return BackboneOutput(x, None, patches)


BUILTIN_ENCODERS: dict[str, type[nn.Module]] = {"random-cnn": RandomCNN, "thumbnail": Thumbnail}
