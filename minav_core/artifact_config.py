"""The schema of a policy directory's config.json (checkpoints and shipped artifacts alike).

`PolicyConfig` is the whole file, versioned by its `format` (FORMAT). Every key that changes
what the policy does is required; the run-time settings `arrival` and a map-mode policy's
`localizer` (attached by ship, minav_core/ship.py) are what a training checkpoint lacks, and an
encoder's `bundle` is the shipped artifact's own folder.
`validate_config` checks a parsed config.json and turns pydantic's report into one line naming
the key: `<dir>/config.json: key 'robot.vx_max': expected a number, got 'fast'`. Other issues
add their keys here (docs/interfaces.md lists them).
"""

from __future__ import annotations

import dataclasses
import re
import types
import typing
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, Field, ValidationError, create_model, model_validator

from minav_core.config import ArrivalConfig, CameraConfig, MapConfig, RobotConfig, Section, UnblockConfig
from minav_core.critic import CriticSpec
from minav_core.policy import ActorSpec

FORMAT = "minav-policy/2"  # the schema version this code reads and writes
CONFIG = "config.json"
# config.json "localizer": the localizer's (localize.py), the goal placement's and the waypoints' (waypoints.py)
# settings, all params.map's; thumbnail_size is the map's (thumbnails of live goal images must match it).
LOCALIZER_KEYS = ("top_k", "gate", "gain", "correction_temperature", "max_misses", "lookahead", "link", "goal_candidates",
                  "goal_thumbnail_weight", "goal_average_radius", "goal_average_temperature", "thumbnail_size")
CHOICE_KEYS = ("candidates", "candidate_seed", "candidate_tie", "candidate_goal_speeds")  # a critic's choice (choice.py)


class ConfigSchemaError(ValueError):
    """A config.json that does not match the schema (one line naming the file and the key)."""


def required(cls: type, keys: tuple[str, ...] | None = None) -> type[BaseModel]:
    """`cls` (a pydantic model or a dataclass) with every field required, its constraints and
    validators kept; `keys`: only those fields."""
    if dataclasses.is_dataclass(cls):
        hints = typing.get_type_hints(cls)
        fields = {f.name: (hints[f.name], ...) for f in dataclasses.fields(cls)}
        base = Section
    else:
        fields = {name: (Annotated[(info.annotation, *info.metadata)] if info.metadata else info.annotation, ...)
                  for name, info in cls.model_fields.items() if keys is None or name in keys}
        base = cls if keys is None else Section
    return create_model(cls.__name__, __base__=base, **fields)


class Thresholds(Section):
    reward: float  # similarity of a reached goal in training (calibrated by filter-goals)
    success: float  # the similarity proxy's threshold (arrival rules similarity, map_and_similarity)
    similarity_frames: int = Field(ge=1)  # the proxy averages the newest this many frames
    gt_distance: float = Field(gt=0)  # training's ground-truth and map rewards: metres
    gt_heading_deg: float = Field(gt=0, le=180)  # ... and degrees


class StateNorm(Section):
    center: list[float] = Field(min_length=2, max_length=2)  # map x, y the pose features are centred on
    scale: float = Field(gt=0)  # metres per feature unit


class EncoderRecord(Section):
    """The encoder's `info` (encoders/): what rebuilds it and the sha256 it must match."""

    kind: Literal["builtin", "transformers"]
    id: str = Field(min_length=1)
    revision: str | None
    sha256: str = Field(pattern=r"^[0-9a-f]{64}$")
    dim: int = Field(ge=1)
    feature: Literal["cls", "mean", "grid"]
    grid: int = Field(ge=1)
    input_height: int = Field(ge=1)
    input_width: int = Field(ge=1)
    ssd_crop: float = Field(gt=0, le=1)
    precision: Literal["fp32", "bf16", "fp16"]
    patch_size: list[int]
    patch_grid: list[int]
    seed: int | None = None  # builtin: seeds its weights
    model_type: str | None = None  # transformers: the model's type
    files: dict[str, str] | None = None  # transformers: file name -> sha256
    bundle: str | None = None  # a shipped artifact's folder of those files

    @model_validator(mode="after")
    def _kind_keys(self) -> "EncoderRecord":
        if self.kind == "builtin" and self.seed is None:
            raise ValueError("key 'encoder.seed' missing (a builtin encoder is rebuilt from id, revision and seed)")
        if self.kind == "transformers" and self.files is None:
            raise ValueError("key 'encoder.files' missing (a transformers encoder records its files' sha256)")
        return self


class PolicyConfig(Section):
    """config.json of a policy directory (checkpoint.save_policy, fqe-select's ship)."""

    format: Literal[FORMAT]
    step: int = Field(ge=0)
    mode: Literal["image", "state", "map"]
    reward: Literal["similarity", "ground_truth", "map"]
    actor: required(ActorSpec)
    history: int = Field(ge=1)
    feature_dim: int = Field(ge=1)
    has_center: bool
    has_map: bool
    critic: required(CriticSpec) | None = Field(description="the critic's spec, or null for the plain actor")
    candidates: int | None = Field(None, ge=1)
    candidate_seed: int | None = None
    candidate_tie: float | None = Field(None, ge=0, lt=1)
    candidate_goal_speeds: list[float] | None = Field(None, min_length=2, max_length=2)
    encoder: EncoderRecord | None = Field(description="the encoder's info, or null for a state-mode policy")
    thresholds: Thresholds
    robot: required(RobotConfig)
    camera: required(CameraConfig)
    fit: Literal["center_crop", "stretch"]
    world: str
    shards: list[str]
    state_norm: StateNorm | None = Field(description="the pose features' centre and scale, or null for image mode")
    localizer: required(MapConfig, LOCALIZER_KEYS) | None = None  # a shipped map-mode policy's (ship)
    arrival: required(ArrivalConfig) | None = None  # the shipped artifact's arrival rule (ship)
    unblock: required(UnblockConfig) | None = None  # the shipped artifact's unblocking (ship; absent: off)

    @model_validator(mode="after")
    def _consistent(self) -> "PolicyConfig":
        if self.history != self.actor.history or self.feature_dim != self.actor.feature_dim:
            raise ValueError(f"keys 'history' and 'feature_dim' ({self.history}, {self.feature_dim}) must be the actor's "
                             f"({self.actor.history}, {self.actor.feature_dim})")
        if self.critic is not None:
            missing = [k for k in CHOICE_KEYS if k not in self.model_fields_set]
            if missing or self.candidates is None or self.candidate_seed is None or self.candidate_tie is None:
                key = missing[0] if missing else next(k for k in CHOICE_KEYS[:3] if getattr(self, k) is None)
                raise ValueError(f"key '{key}' missing (a policy with a critic needs {', '.join(CHOICE_KEYS)})")
        elif extra := [k for k in CHOICE_KEYS if k in self.model_fields_set]:
            raise ValueError(f"key '{extra[0]}' given, but critic is null (the plain actor chooses no candidates)")
        sees = self.mode in ("image", "map")
        if sees and self.encoder is None:
            raise ValueError(f"key 'encoder' is null, but a mode '{self.mode}' policy embeds camera frames")
        if self.mode != "image" and self.state_norm is None:
            raise ValueError(f"key 'state_norm' is null, but a mode '{self.mode}' policy reads pose features")
        if (self.mode == "map") != self.has_map:
            raise ValueError(f"key 'has_map': a map-mode policy carries its map, another mode none "
                             f"(mode {self.mode!r}, has_map {self.has_map})")
        if self.mode != "map" and self.localizer is not None:
            raise ValueError(f"key 'localizer' given, but a mode {self.mode!r} policy has no map to localize on")
        return self


def params_meta(params, reward_threshold: float, success_threshold: float) -> dict:
    """The keys of a policy's config.json that params.yaml gives (`params`: config.Params), as
    train's policy_meta writes them: reward, thresholds, robot, camera, fit, world, shards."""
    train = params.train
    return {"reward": train.reward,
            "thresholds": {"reward": reward_threshold, "success": success_threshold,
                           "similarity_frames": train.similarity_frames, "gt_distance": train.gt_distance,
                           "gt_heading_deg": train.gt_heading_deg},
            "robot": params.robot.model_dump(), "camera": params.camera.model_dump(), "fit": params.ingest.fit,
            "world": params.world.name, "shards": params.shard_names()}


def _phrase(annotation) -> str:
    """What a value of this type looks like, in words ('a number', 'one of 'a', 'b'')."""
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    if typing.get_origin(annotation) is Annotated:
        return _phrase(args[0])
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        nullable = len(args) < len(typing.get_args(annotation))
        return " or ".join([_phrase(a) for a in args] + (["null"] if nullable else []))
    if typing.get_origin(annotation) is Literal:
        return "one of " + ", ".join(repr(a) for a in typing.get_args(annotation))
    if typing.get_origin(annotation) is list:
        return "a list"
    if typing.get_origin(annotation) is dict:
        return "an object"
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return "an object with " + ", ".join(annotation.model_fields)
    return {float: "a number", int: "an integer", bool: "true or false", str: "a string"}.get(annotation, str(annotation))


def _unwrap(annotation):
    """The type under Optional (X | None -> X)."""
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    optional = typing.get_origin(annotation) in (typing.Union, types.UnionType) and len(args) == 1
    return args[0] if optional else annotation


def _field(model: type[BaseModel], loc: tuple) -> tuple[object, str | None]:
    """(type, description) of what a pydantic error location names ((None, None): nothing known)."""
    annotation, description = None, None
    for part in loc:
        inner = _unwrap(annotation)
        if isinstance(part, int):  # an item of a list
            annotation, description = (typing.get_args(inner) or (None,))[0], None
            continue
        if not (isinstance(inner, type) and issubclass(inner, BaseModel)) and annotation is not None:
            return None, None
        info = (model if annotation is None else inner).model_fields.get(part)
        if info is None:
            return None, None
        annotation, description = info.annotation, info.description
    return annotation, description


TYPE_ERRORS = re.compile(r"(_type|_parsing|_from_float|literal_error|missing)$")


def one_line(path: Path, err: ValidationError) -> str:
    """pydantic's first error as '<path>: key 'a.b': expected ..., got ...'."""
    first = err.errors(include_url=False)[0]
    loc = tuple(first["loc"])
    key = ".".join(str(p) for p in loc)
    msg = first["msg"].removeprefix("Value error, ")
    if not loc:  # a check across keys: its message names them
        return f"{path}: {msg}"
    got = repr(first["input"])
    got = got if len(got) <= 60 else got[:57] + "..."
    annotation, description = _field(PolicyConfig, loc)
    what = None if annotation is None else _phrase(annotation)
    if first["type"] == "missing":
        return f"{path}: key '{key}' missing (expected {description or what or 'a value'})"
    if first["type"] == "extra_forbidden":
        return f"{path}: key '{key}' is not a key of {FORMAT} (a typo, or written by another version?)"
    if first["type"] == "value_error":
        return f"{path}: {msg}" if "key '" in msg else f"{path}: key '{key}': {msg}"
    if TYPE_ERRORS.search(first["type"]) and what:
        return f"{path}: key '{key}': expected {what}, got {got}"
    return f"{path}: key '{key}': {msg.replace('Input should be', 'must be')}, got {got}"


def validate_config(config, path: str | Path) -> PolicyConfig:
    """A parsed config.json as a PolicyConfig; ConfigSchemaError (one line) when it is not one.

    A format other than FORMAT (an older or newer version) is refused first, by name."""
    path = Path(path)
    if not isinstance(config, dict):
        raise ConfigSchemaError(f"{path}: expected a JSON object, got {type(config).__name__}")
    if config.get("format") != FORMAT:
        raise ConfigSchemaError(f"{path}: format {config.get('format')!r} is not supported; this version reads "
                                f"{FORMAT!r}: re-make it with `dvc repro ship` (train onward when its checkpoints are "
                                "of that version too)")
    try:
        return PolicyConfig.model_validate(config, strict=True)
    except ValidationError as err:
        raise ConfigSchemaError(one_line(path, err)) from None
