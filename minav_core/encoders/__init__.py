"""Frozen frame encoders: `load_encoder(cfg)` -> `FrameEncoder` (see docs/interfaces.md).

Ids: `random-cnn` and `thumbnail` are built in (no download); anything else is a hub id or a
local directory loaded through `transformers.AutoModel.from_pretrained`. The encoder's `info`
carries its sha256 (encoders/digest.py): of its files, or of a built-in's rebuilt weights.
"""

from __future__ import annotations

from minav_core.config import EncodeConfig
from minav_core.encoders.base import BackboneOutput, EncoderError, FrameEncoder
from minav_core.encoders.builtin import BUILTIN_ENCODERS
from minav_core.device import resolve_device
from minav_core.encoders.digest import combined_digest, file_digests, module_digest
from minav_core.encoders.runtime import resolve_precision

__all__ = ["BUILTIN_ENCODERS", "BackboneOutput", "EncoderError", "FrameEncoder", "load_encoder"]


def load_encoder(cfg: EncodeConfig) -> FrameEncoder:
    """Build the configured encoder on its device; EncoderError (one line) when it cannot be used."""
    device = resolve_device(cfg.device, "encode.device")
    precision = resolve_precision(cfg.precision, device)
    if cfg.model in BUILTIN_ENCODERS:
        backbone = BUILTIN_ENCODERS[cfg.model](seed=cfg.seed)
        recipe = {"id": cfg.model, "revision": backbone.revision, "seed": cfg.seed}
        info = {**recipe, "kind": "builtin", "sha256": module_digest(recipe, backbone)}
    else:
        from minav_core.encoders.hf import load_transformers_backbone

        backbone, revision, directory = load_transformers_backbone(cfg)
        files = file_digests(directory)
        info = {"id": cfg.model, "revision": revision, "kind": "transformers",
                "model_type": getattr(backbone.model.config, "model_type", None),
                "files": files, "sha256": combined_digest(files)}
    ph, pw = backbone.patch_size
    for key, size, patch in (("input_height", cfg.input_height, ph), ("input_width", cfg.input_width, pw)):
        if size % patch:
            raise EncoderError(f"encode.{key}: {size} is not a multiple of the patch size {patch} of "
                               f"'{cfg.model}' (try {max(patch, size // patch * patch)})")
    if cfg.feature == "cls" and cfg.model in BUILTIN_ENCODERS:
        raise EncoderError(f"encode.feature: '{cfg.model}' has no CLS token; use feature 'grid' or 'mean'")
    return FrameEncoder(backbone, feature=cfg.feature, grid=cfg.grid, input_height=cfg.input_height,
                        input_width=cfg.input_width, ssd_crop=cfg.ssd_crop, batch_size=cfg.batch_size,
                        device=device, precision=precision, info=info)
