"""Policy checkpoints: a directory with config.json + model.safetensors (no pickle).

    config.json        {"format": "minav-policy/2", "actor": ActorSpec fields, "step", "history",
                        "feature_dim", "mode", "encoder", "thresholds", "robot", "world", ...,
                        "critic": CriticSpec fields (null: the plain actor) and with a critic
                        "candidates", "candidate_seed", "candidate_tie", "candidate_goal_speeds";
                        the schema: minav_core/artifact_config.py, checked on every read and write
    model.safetensors  actor weights under "actor.*", critic weights under "critic.*" (when
                        carried), plus "center" [D] when centring is used, and for a map-mode
                        policy its localization map: "map.bank" [N, D] (the recorded frames'
                        centred embeddings, float16), "map.poses" [N, 3] (their map poses) and,
                        where the map has them, "map.thumbs" [N, T] (their thumbnails, float16)

A shipped artifact (fqe-select's data/select/policy) also carries its encoder's files in
`encoder/` (minav_core/artifact.py); config.json's "encoder" records their sha256.

Everything needed to rebuild and run the policy without the training code: deployment imports
only this module, `minav_core.policy`, `critic` and `choice`. A directory with a critic loads
as a `choice.CriticChoice` (the critic picks the action among the actor's and random
candidates), one without as the `Actor`; both take (state, goal). Directories are written
atomically.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from minav_core.artifact_config import CONFIG, FORMAT, ConfigSchemaError, validate_config
from minav_core.choice import CriticChoice
from minav_core.critic import TwinCritic
from minav_core.policy import Actor, ActorSpec
from minav_core.atomic import atomic_dir

WEIGHTS = "model.safetensors"


class CheckpointError(ValueError):
    """A policy directory that is missing, incomplete or corrupt (one line naming it)."""


def _json_default(obj):
    if hasattr(obj, "item"):  # numpy / torch scalars
        return obj.item()
    if hasattr(obj, "tolist"):
        return obj.tolist()
    raise TypeError(f"not JSON-serializable: {type(obj).__name__}")


def _tensors(prefix: str, module: torch.nn.Module) -> dict[str, torch.Tensor]:
    return {f"{prefix}.{k}": v.detach().float().cpu().contiguous() for k, v in module.state_dict().items()}


def save_policy(directory: str | Path, policy: Actor | CriticChoice, meta: dict) -> Path:
    """Write `policy` (an Actor, or a CriticChoice: its actor, critic and candidate setting) and
    `meta` (step, mode, encoder, thresholds, robot, world, ...; an optional "center" array goes
    into the weights file) to `directory`, atomically."""
    directory = Path(directory)
    meta = dict(meta)
    center = meta.pop("center", None)
    local_map = meta.pop("map", None)
    actor = policy.actor if isinstance(policy, CriticChoice) else policy
    tensors = _tensors("actor", actor)
    if isinstance(policy, CriticChoice):
        tensors |= _tensors("critic", policy.critic)
        meta |= {"critic": policy.critic.spec.to_dict(), "candidates": policy.candidates, "candidate_seed": policy.seed,
                 "candidate_tie": policy.tie, "candidate_goal_speeds": policy.goal_speeds}
    else:
        meta["critic"] = None
    if center is not None:
        tensors["center"] = torch.as_tensor(np.asarray(center), dtype=torch.float32).contiguous()
    if local_map is not None:
        tensors["map.bank"] = torch.as_tensor(local_map["bank"]).half().contiguous()
        tensors["map.poses"] = torch.as_tensor(local_map["poses"], dtype=torch.float32).contiguous()
        if local_map.get("thumbs") is not None:
            tensors["map.thumbs"] = torch.as_tensor(local_map["thumbs"]).half().contiguous()
    spec = actor.spec.to_dict()
    config = {**meta, "format": FORMAT, "actor": spec, "history": spec["history"],
              "feature_dim": spec["feature_dim"], "has_center": center is not None, "has_map": local_map is not None}
    _validated(json.loads(json.dumps(config, default=_json_default)), directory / CONFIG)  # named as it will be read
    with atomic_dir(directory) as tmp:
        tmp.mkdir(parents=True, exist_ok=True)
        save_file(tensors, str(tmp / WEIGHTS), metadata={"format": FORMAT})
        write_config(tmp, config)
    return directory


def _validated(config, path: Path) -> dict:
    try:
        validate_config(config, path)
    except ConfigSchemaError as exc:
        raise CheckpointError(str(exc)) from None
    return config


def write_config(directory: str | Path, config: dict) -> None:
    """Write a policy directory's config.json (sorted keys, numpy and torch scalars as numbers),
    refused in one line naming the key unless it matches the schema (artifact_config.py)."""
    path = Path(directory) / CONFIG
    text = json.dumps(config, indent=2, sort_keys=True, default=_json_default) + "\n"
    _validated(json.loads(text), path)  # as a reader will see it
    path.write_text(text)


def read_config(directory: str | Path) -> dict:
    """A policy directory's config.json, validated as a whole (CheckpointError: one line naming the key)."""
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
    return _validated(config, path)


def _load_module(directory: Path, module: torch.nn.Module, tensors: dict, prefix: str) -> None:
    state = {k.removeprefix(f"{prefix}."): v for k, v in tensors.items() if k.startswith(f"{prefix}.")}
    try:
        module.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        first = str(exc).strip().splitlines()
        raise CheckpointError(f"{directory}: {WEIGHTS} does not match the {prefix} in {CONFIG} ({' '.join(first[:2])})") from None


def _critic_choice(directory: Path, actor: Actor, config: dict, tensors: dict) -> CriticChoice:
    critic = TwinCritic(**config["critic"])
    candidates, seed, tie = config["candidates"], config["candidate_seed"], config["candidate_tie"]
    speeds = config["candidate_goal_speeds"]
    speeds = None if speeds is None else (float(speeds[0]), float(speeds[1]))
    _load_module(directory, critic, tensors, "critic")
    try:  # candidates, tie tolerance and goal speeds are checked where the choice is built
        return CriticChoice(actor, critic.requires_grad_(False).eval(), candidates, seed, tie, speeds)
    except ValueError as exc:
        raise CheckpointError(f"{directory}: {CONFIG} does not describe a critic choice: {exc}") from None


def load_policy(directory: str | Path, device: torch.device | str = "cpu") -> tuple[Actor | CriticChoice, dict]:
    """-> (policy in eval mode on `device`, meta): a CriticChoice when the directory carries a
    critic, else the Actor. meta is config.json plus "center": float32 tensor [D] or None
    (apply with policy.embedding_features before calling the policy) and "map": None or the
    localization map {"bank": [N, D], "poses": [N, 3], "thumbs": [N, T] or None} of a map-mode policy."""
    directory = Path(directory)
    config = read_config(directory)
    spec = ActorSpec(**config["actor"])
    path = directory / WEIGHTS
    if not path.is_file():
        raise CheckpointError(f"{directory}: missing {WEIGHTS}")
    try:
        tensors = load_file(str(path))
    except (SafetensorError, OSError, ValueError) as exc:
        raise CheckpointError(f"{directory}: {WEIGHTS} is corrupt ({exc})") from None
    actor = Actor(spec)
    _load_module(directory, actor, tensors, "actor")
    if config["critic"] is None and any(k.startswith("critic.") for k in tensors):
        raise CheckpointError(f"{directory}: {CONFIG} critic is null but {WEIGHTS} carries critic weights")
    policy = actor if config["critic"] is None else _critic_choice(directory, actor, config, tensors)
    center = tensors.get("center")
    if config["has_center"] and center is None:
        raise CheckpointError(f"{directory}: {CONFIG} says has_center but {WEIGHTS} has no 'center' tensor")
    local_map = None
    if config["has_map"]:
        bank, poses = tensors.get("map.bank"), tensors.get("map.poses")
        if bank is None or poses is None or poses.shape != (bank.shape[0], 3):
            raise CheckpointError(f"{directory}: {CONFIG} says has_map but {WEIGHTS} lacks map.bank [N, D] and map.poses [N, 3]")
        thumbs = tensors.get("map.thumbs")
        if thumbs is not None and (thumbs.ndim != 2 or thumbs.shape[0] != bank.shape[0]):
            raise CheckpointError(f"{directory}: {WEIGHTS} map.thumbs has shape {list(thumbs.shape)}, "
                                  f"expected [{bank.shape[0]}, T]")
        local_map = {"bank": bank.float().to(device), "poses": poses.to(device),
                     "thumbs": None if thumbs is None else thumbs.float().to(device)}
    meta = {**config, "center": None if center is None else center.to(device), "map": local_map}
    policy = policy.to(device).eval()
    if isinstance(policy, CriticChoice):
        policy.reset_generator()  # on the device it now lives on
    return policy, meta
