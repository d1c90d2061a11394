"""Content hashes that tell encoders apart (sha256, hex).

A directory or hub encoder is hashed by the files `from_pretrained` builds it from: config.json
and its weights (safetensors, else PyTorch bins, with any shard index), each file on its own
(`file_digests`) and all together (`combined_digest`). A built-in encoder has no files: its
recipe (id, revision, seed) and the weights that recipe rebuilds are hashed (`module_digest`).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import torch

CONFIG = "config.json"
WEIGHTS = (("model.safetensors.index.json", ".safetensors"), ("pytorch_model.bin.index.json", ".bin"))
CHUNK = 1 << 20


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(CHUNK):
            digest.update(block)
    return digest.hexdigest()


def model_files(directory: Path) -> list[str]:
    """The names of config.json and the weight files in `directory` (the first weight format present)."""
    names = sorted(p.name for p in Path(directory).iterdir() if p.is_file())
    for index, suffix in WEIGHTS:
        weights = [n for n in names if n.endswith(suffix) or n == index]
        if weights:
            return [CONFIG, *weights] if CONFIG in names else weights
    return [CONFIG] if CONFIG in names else []


def file_digests(directory: Path) -> dict[str, str]:
    """{file name: sha256} of a model directory's `model_files`."""
    return {name: file_sha256(Path(directory) / name) for name in model_files(directory)}


def combined_digest(files: dict[str, str]) -> str:
    """One sha256 over every file's name and sha256."""
    return hashlib.sha256("".join(f"{name} {files[name]}\n" for name in sorted(files)).encode()).hexdigest()


def module_digest(recipe: dict, module: torch.nn.Module) -> str:
    """sha256 of a recipe (JSON) and the module's state: each tensor's name, dtype, shape and bytes."""
    digest = hashlib.sha256(json.dumps(recipe, sort_keys=True).encode())
    for name, tensor in sorted(module.state_dict().items()):
        t = tensor.detach().cpu().contiguous()
        digest.update(f"{name} {t.dtype} {list(t.shape)}\n".encode())
        digest.update(t.reshape(-1).view(torch.uint8).numpy().tobytes())
    return digest.hexdigest()


def differing(found: dict[str, str], expected: dict[str, str]) -> list[str]:
    """The file names whose digest differs, or that only one side has (sorted)."""
    return sorted(n for n in set(found) | set(expected) if found.get(n) != expected.get(n))
