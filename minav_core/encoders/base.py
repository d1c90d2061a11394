"""FrameEncoder: uint8 frames -> (phi(o) unit-norm float32 [B,D], SSD float32 [B]).

A backbone is any nn.Module whose forward takes the ImageNet-normalized input [B,3,H,W] and
returns a `BackboneOutput`; `FrameEncoder` owns everything around it (preprocessing, autocast,
feature pooling, SSD), so built-in and transformers backbones share one code path.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch
from torch import nn

from minav_core.encoders.features import pooled_feature, spatial_std, to_model_input
from minav_core.encoders.runtime import autocast


class EncoderError(ValueError):
    """A model that cannot be loaded or used, phrased as one line that says how to fix it."""


class BackboneOutput(NamedTuple):
    patches: torch.Tensor  # [B,C,h,w] feature map that the frame feature is pooled from
    cls: torch.Tensor | None  # [B,C] CLS token, None when the backbone has none
    ssd_patches: torch.Tensor  # [B,C',h',w'] patch embeddings that SSD is computed on


class FrameEncoder:
    """A frozen backbone plus preprocessing; `encode` splits large inputs into `batch_size` chunks."""

    def __init__(self, backbone: nn.Module, *, feature: str, grid: int, input_height: int, input_width: int,
                 ssd_crop: float, batch_size: int, device: torch.device, precision: str, info: dict):
        self.backbone = backbone.to(device).eval().requires_grad_(False)
        self.feature, self.grid, self.ssd_crop = feature, grid, ssd_crop
        self.input_size = (input_height, input_width)
        self.batch_size, self.device, self.precision = batch_size, device, precision
        probe = self.backbone_output(self.preprocess(np.zeros((1, *self.input_size, 3), np.uint8)))
        self.info = {**info, "dim": int(self.features(probe)[0].shape[1]), "input_height": input_height,
                     "input_width": input_width, "feature": feature, "grid": grid, "ssd_crop": ssd_crop,
                     "precision": precision, "patch_size": list(backbone.patch_size),
                     "patch_grid": list(probe.ssd_patches.shape[-2:])}

    def preprocess(self, frames: np.ndarray) -> torch.Tensor:
        """uint8 [B,H,W,3] numpy -> normalized float [B,3,h,w] (channels-last) on the encoder's device."""
        _check_frames(frames)
        with torch.inference_mode():
            return to_model_input(torch.from_numpy(np.ascontiguousarray(frames)).to(self.device), *self.input_size)

    def backbone_output(self, x: torch.Tensor) -> BackboneOutput:
        """The frozen backbone on a preprocessed batch, under this encoder's autocast (entered per batch)."""
        with torch.inference_mode(), autocast(self.device, self.precision):
            return self.backbone(x)

    def features(self, out: BackboneOutput) -> tuple[torch.Tensor, torch.Tensor]:
        """(phi(o) unit-norm float32 [B,D], SSD float32 [B]) from the backbone's output."""
        with torch.inference_mode():
            return (pooled_feature(out.patches, out.cls, self.feature, self.grid),
                    spatial_std(out.ssd_patches, self.ssd_crop))

    def encode_preprocessed(self, x: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
        """A batch from `preprocess` -> (emb float32 [B,D], ssd float32 [B]) numpy; lets a caller
        prepare the next batch (read, preprocess) in another thread while this one runs."""
        emb, ssd = self.features(self.backbone_output(x))
        return emb.cpu().numpy(), ssd.cpu().numpy()

    def encode(self, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """frames uint8 [B,H,W,3] -> (emb float32 [B,D] unit norm, ssd float32 [B])."""
        _check_frames(frames)
        parts = [self.encode_preprocessed(self.preprocess(frames[s:s + self.batch_size]))
                 for s in range(0, frames.shape[0], self.batch_size)]
        if not parts:
            return np.zeros((0, self.info["dim"]), np.float32), np.zeros(0, np.float32)
        return np.concatenate([e for e, _ in parts]), np.concatenate([s for _, s in parts])


def _check_frames(frames) -> None:
    if not (isinstance(frames, np.ndarray) and frames.dtype == np.uint8 and frames.ndim == 4 and frames.shape[3] == 3):
        got = f"{getattr(frames, 'dtype', type(frames).__name__)} {getattr(frames, 'shape', '')}"
        raise ValueError(f"FrameEncoder.encode: expected uint8 frames [B,H,W,3], got {got}")
