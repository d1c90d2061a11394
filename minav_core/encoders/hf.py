"""Vision transformers through `transformers.AutoModel` (DINOv3, DINOv2, and their relatives).

Offline-first: a local directory is loaded with `local_files_only=True` and never touches the
network; a hub id honours HF_HUB_OFFLINE (then only the local cache is read), and when the hub
does not answer within seconds only the local cache is read too: an id that is not there fails
at once with one line instead of after the hub client's retries.
"""

from __future__ import annotations

import os
import socket
from pathlib import Path
from urllib.parse import urlparse

import torch
from torch import nn

from minav_core.config import EncodeConfig
from minav_core.encoders.base import BackboneOutput, EncoderError

PACKAGE_ROOT = Path(__file__).resolve().parents[2]  # the folder that holds the minav_core package
HOW_TO_GET = ("download a DINOv3 checkpoint (e.g. facebook/dinov3-vits16-pretrain-lvd1689m; the hub asks you to "
              "accept its licence first) to a local directory and set encode.model to that directory, or set "
              "encode.model: random-cnn")


def token_layout(config) -> tuple[tuple[int, int], int]:
    """(patch size (h, w), number of leading non-patch tokens: CLS + registers) from a model config."""
    patch = getattr(config, "patch_size", None)
    if patch is None:
        raise EncoderError(f"encode.model: a {type(config).__name__} has no patch_size: not a ViT-style model")
    patch = (int(patch), int(patch)) if isinstance(patch, int) else (int(patch[0]), int(patch[1]))
    registers = int(getattr(config, "num_register_tokens", 0) or 0)
    return patch, 1 + registers


class TransformersBackbone(nn.Module):
    """Splits `last_hidden_state` into the CLS token and the patch grid after CLS + registers."""

    def __init__(self, model: nn.Module):
        super().__init__()
        self.model = model
        self.patch_size, self.n_prefix = token_layout(model.config)

    def forward(self, x: torch.Tensor) -> BackboneOutput:
        tokens = self.model(pixel_values=x).last_hidden_state  # [B, n_prefix + h*w, C]
        b, n, c = tokens.shape
        h, w = x.shape[-2] // self.patch_size[0], x.shape[-1] // self.patch_size[1]
        if n != self.n_prefix + h * w:
            raise EncoderError(f"encode.model: {n} output tokens, expected {self.n_prefix} CLS/register tokens "
                               f"+ {h}x{w} patches; unsupported token layout")
        patches = tokens[:, self.n_prefix:].transpose(1, 2).reshape(b, c, h, w)
        return BackboneOutput(patches, tokens[:, 0], patches)


def _hub_offline() -> bool:
    return os.environ.get("HF_HUB_OFFLINE", "").strip().lower() in {"1", "true", "yes", "on"}


def _hub_unreachable(timeout: float = 3.0) -> str | None:
    """Why the hub's host (HF_ENDPOINT) takes no connection within `timeout` seconds, or None when it does."""
    from huggingface_hub import constants

    url = urlparse(constants.ENDPOINT)
    port = url.port or (443 if url.scheme == "https" else 80)
    try:
        with socket.create_connection((url.hostname or "", port), timeout=timeout):
            return None
    except OSError as exc:
        return f"{constants.ENDPOINT} is unreachable ({exc.strerror or type(exc).__name__})"


def _looks_like_path(model: str) -> bool:
    """Hub ids are 'name' or 'org/name'; anything else with a path shape is meant as a directory."""
    return model.startswith((".", "/", "~")) or model.count("/") > 1 or "\\" in model


def _in_package(model: str) -> bool:
    """A name under minav_core/ (the shipped simulator encoder) means the installed package's copy."""
    return Path(model).parts[:1] == ("minav_core",)


def local_model_dir(model: str) -> Path | None:
    """The directory `model` names: as given (from the working directory), or for a name under
    minav_core/ the installed package's copy, wherever it runs from; None when there is none."""
    local = Path(model).expanduser()
    if local.is_dir():
        return local
    shipped = PACKAGE_ROOT / model
    return shipped if _in_package(model) and shipped.is_dir() else None


def hub_snapshot_dir(model: str, revision: str | None) -> Path | None:
    """The local cache's folder of a hub model at `revision` (None: not cached)."""
    from huggingface_hub import try_to_load_from_cache

    found = try_to_load_from_cache(model, "config.json", revision=revision)
    return Path(found).parent if isinstance(found, str) else None


def model_dir(model: str, revision: str | None) -> Path | None:
    """Where the files of a directory or hub encoder are on this machine (None: nowhere)."""
    local = local_model_dir(model)
    return local if local is not None or _looks_like_path(model) else hub_snapshot_dir(model, revision)


def load_transformers_backbone(cfg: EncodeConfig) -> tuple[TransformersBackbone, str | None, Path]:
    """The frozen model in fp32 and eval mode, with its revision (hub commit when known) and the
    directory its files were read from (for their hashes)."""
    from transformers import AutoModel

    local = local_model_dir(cfg.model)
    unreachable = None  # why the hub cannot be asked, for a hub id while it does not answer
    if local is not None:
        source, kwargs = str(local), {"local_files_only": True}
    elif _in_package(cfg.model):
        raise EncoderError(f"encode.model: '{cfg.model}' is the package's shipped encoder, but neither ./{cfg.model} "
                           f"nor {PACKAGE_ROOT / cfg.model} exists; reinstall minav")
    elif _looks_like_path(cfg.model):
        raise EncoderError(f"encode.model: directory '{cfg.model}' not found; {HOW_TO_GET}")
    else:
        unreachable = None if _hub_offline() else _hub_unreachable()  # then only the cache is read
        source, kwargs = cfg.model, {"revision": cfg.revision, "local_files_only": _hub_offline() or bool(unreachable)}
    try:
        model = AutoModel.from_pretrained(source, **kwargs)
    except Exception as exc:  # OSError, ValueError, safetensors and json errors: all mean "cannot load"
        reason = " ".join(str(exc).split()).split(". ")[0][:200]  # the first sentence, one line
        if unreachable and isinstance(exc, OSError):  # what transformers raises for files it cannot find
            reason = f"not in the local Hugging Face cache, and {unreachable}"
        raise EncoderError(f"encode.model: cannot load '{cfg.model}' ({type(exc).__name__}: {reason}); "
                           f"{HOW_TO_GET}") from None
    model = model.float().eval().requires_grad_(False)
    revision = getattr(model.config, "_commit_hash", None) or cfg.revision
    files = local if local is not None else hub_snapshot_dir(cfg.model, revision)
    if files is None:
        raise EncoderError(f"encode.model: loaded '{cfg.model}' but found no local copy of its files to hash "
                           "(download it to a directory and set encode.model to that directory)")
    if local is None:  # the hub commit: the cache names its snapshot folders by it
        revision = files.name
    return TransformersBackbone(model), revision, files
