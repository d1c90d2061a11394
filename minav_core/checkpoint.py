"""Policy checkpoints: a directory with config.json + model.safetensors (no pickle).

    config.json        {"format": "minav-policy/1", "actor": ActorSpec fields, "step", "history",
                        "feature_dim", "mode", "encoder", "thresholds", "robot", "world", ...}
    model.safetensors  actor weights under "actor.*", plus "center" [D] when centring is used

Everything needed to rebuild and run the actor without the training code: deployment imports
only this module and `minav_core.policy`. Directories are written atomically.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from minav_core.policy import Actor, ActorSpec
from minav_core.store import atomic_dir

FORMAT = "minav-policy/1"
CONFIG, WEIGHTS = "config.json", "model.safetensors"


class CheckpointError(ValueError):
    """A policy directory that is missing, incomplete or corrupt (one line naming it)."""


def _json_default(obj):
    if hasattr(obj, "item"):  # numpy / torch scalars
        return obj.item()
    if hasattr(obj, "tolist"):
        return obj.tolist()
    raise TypeError(f"not JSON-serializable: {type(obj).__name__}")


def save_policy(directory: str | Path, actor: Actor, meta: dict) -> Path:
    """Write `actor` and `meta` (step, mode, encoder, thresholds, robot, world, ...; an optional
    "center" array goes into the weights file) to `directory`, atomically."""
    directory = Path(directory)
    meta = dict(meta)
    center = meta.pop("center", None)
    tensors = {f"actor.{k}": v.detach().float().cpu().contiguous() for k, v in actor.state_dict().items()}
    if center is not None:
        tensors["center"] = torch.as_tensor(np.asarray(center), dtype=torch.float32).contiguous()
    spec = actor.spec.to_dict()
    config = {**meta, "format": FORMAT, "actor": spec, "history": spec["history"],
              "feature_dim": spec["feature_dim"], "has_center": center is not None}
    with atomic_dir(directory) as tmp:
        tmp.mkdir(parents=True, exist_ok=True)
        save_file(tensors, str(tmp / WEIGHTS), metadata={"format": FORMAT})
        (tmp / CONFIG).write_text(json.dumps(config, indent=2, sort_keys=True, default=_json_default) + "\n")
    return directory


def read_config(directory: str | Path) -> dict:
    directory = Path(directory)
    if not directory.is_dir():
        raise CheckpointError(f"{directory}: policy directory not found")
    path = directory / CONFIG
    try:
        config = json.loads(path.read_text())
    except FileNotFoundError:
        raise CheckpointError(f"{directory}: missing {CONFIG}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CheckpointError(f"{directory}: {CONFIG} is not valid JSON ({exc})") from None
    if not isinstance(config, dict) or config.get("format") != FORMAT:
        got = config.get("format") if isinstance(config, dict) else type(config).__name__
        raise CheckpointError(f"{directory}: {CONFIG} format is {got!r}, expected {FORMAT!r}")
    return config


def load_policy(directory: str | Path, device: torch.device | str = "cpu") -> tuple[Actor, dict]:
    """-> (Actor in eval mode on `device`, meta). meta is config.json plus "center": float32
    tensor [D] or None (apply with policy.embedding_features before calling the actor)."""
    directory = Path(directory)
    config = read_config(directory)
    try:
        spec = ActorSpec(**config["actor"])
    except (KeyError, TypeError) as exc:
        raise CheckpointError(f"{directory}: {CONFIG} 'actor' does not describe an actor ({exc})") from None
    path = directory / WEIGHTS
    if not path.is_file():
        raise CheckpointError(f"{directory}: missing {WEIGHTS}")
    try:
        tensors = load_file(str(path))
    except (SafetensorError, OSError, ValueError) as exc:
        raise CheckpointError(f"{directory}: {WEIGHTS} is corrupt ({exc})") from None
    actor = Actor(spec)
    state = {k.removeprefix("actor."): v for k, v in tensors.items() if k.startswith("actor.")}
    try:
        actor.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        first = str(exc).strip().splitlines()
        raise CheckpointError(f"{directory}: {WEIGHTS} does not match the actor in {CONFIG} ({' '.join(first[:2])})") from None
    center = tensors.get("center")
    if config.get("has_center") and center is None:
        raise CheckpointError(f"{directory}: {CONFIG} says has_center but {WEIGHTS} has no 'center' tensor")
    meta = {**config, "center": None if center is None else center.to(device)}
    return actor.to(device).eval(), meta
