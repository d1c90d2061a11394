"""The torch device a params key asks for: 'auto', 'cpu' or 'cuda'."""

from __future__ import annotations

import torch


def resolve_device(name: str, key: str) -> torch.device:
    """'auto' -> CUDA when present, else CPU; 'cuda' without a GPU is a one-line error naming `key`."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"{key}: 'cuda' was asked for but torch sees no CUDA device (use 'auto' or 'cpu')")
    return torch.device(name)
