"""Typed view of pretrain/params.yaml (the encoder pretraining pipeline, separate from params.yaml)."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, model_validator

from minav_core.config import CameraConfig, GoalsConfig, RobotConfig, Section, load_model
from minav_core.pretrain.worlds import HELDOUT_SEEDS, PRETRAIN_SEEDS


class WorldsConfig(Section):
    """The procedural worlds explored for pretraining (worlds.py), never a pipeline world."""

    first_seed: int = Field(PRETRAIN_SEEDS.start, ge=PRETRAIN_SEEDS.start, lt=PRETRAIN_SEEDS.stop)  # first procedural world seed
    count: int = Field(256, ge=1, le=10_000)  # procedural worlds explored: seeds first_seed .. first_seed + count - 1

    @model_validator(mode="after")
    def _inside_range(self) -> "WorldsConfig":
        if self.first_seed + self.count > PRETRAIN_SEEDS.stop:
            raise ValueError(f"worlds: seeds up to {self.first_seed + self.count - 1} leave the pretraining "
                             f"range [{PRETRAIN_SEEDS.start}, {PRETRAIN_SEEDS.stop})")
        return self

    @property
    def seeds(self) -> range:
        return range(self.first_seed, self.first_seed + self.count)


class ExploreConfig(Section):
    """Pink-noise exploration in each pretraining world (explore.py)."""

    steps_per_world: int = Field(256, ge=8)  # policy steps recorded in each world (at robot.control_hz)
    episode_steps: int = Field(64, ge=8)  # steps per episode, then a reset to a random free pose
    noise: Literal["pink_uniform", "pink_gaussian", "white_uniform", "white_gaussian", "ou"] = "pink_uniform"  # exploration noise
    frame_chunk: int = Field(256, ge=1)  # frames per Zarr chunk


class ModelConfig(Section):
    """The small DINOv3 ViT trained from scratch (transformers' DINOv3ViTModel)."""

    patch_size: int = Field(16, ge=4)  # ViT patch side, pixels
    hidden_size: int = Field(192, ge=16)  # token width (= feature dimension of cls / mean)
    layers: int = Field(4, ge=1, le=24)  # transformer blocks
    heads: int = Field(3, ge=1)  # attention heads (hidden_size must divide by it)
    mlp_ratio: int = Field(4, ge=1)  # MLP width / hidden_size
    registers: int = Field(0, ge=0, le=16)  # register tokens after CLS
    input_size: int = Field(128, ge=16)  # square model input, pixels (a multiple of patch_size)

    @model_validator(mode="after")
    def _shapes(self) -> "ModelConfig":
        if self.hidden_size % self.heads:
            raise ValueError("model.hidden_size must be a multiple of model.heads")
        if self.input_size % self.patch_size:
            raise ValueError("model.input_size must be a multiple of model.patch_size")
        return self


class AugmentConfig(Section):
    """Augmentation of the training frames (augment.py): a random resized crop and lighting changes."""

    crop_scale: float = Field(0.7, gt=0, le=1)  # random resized crop keeps at least this area fraction
    brightness: float = Field(0.4, ge=0, lt=1)  # brightness factor drawn from 1 +- this (lighting)
    contrast: float = Field(0.3, ge=0, lt=1)  # contrast factor drawn from 1 +- this
    color: float = Field(0.1, ge=0, lt=1)  # per-channel gain drawn from 1 +- this (light colour)


class TrainConfig(Section):
    """Contrastive (InfoNCE) training on temporally close pairs (train.py, objective.py)."""

    steps: int = Field(2400, ge=1)  # optimizer steps
    pairs: int = Field(64, ge=2)  # (anchor, positive) pairs per step: 2 x pairs images
    worlds_per_batch: int = Field(2, ge=1)  # pairs are drawn from this many worlds (hard same-world negatives)
    positive_steps: int = Field(3, ge=1)  # a positive lies 1..positive_steps policy steps from its anchor
    temperature: float = Field(0.1, gt=0, le=1)  # InfoNCE softmax temperature
    motion_pairs: int = Field(0, ge=0)  # (t, t+1) pairs per step, inverse-dynamics objective (0: off): 2 x this more images
    motion_weight: float = Field(1.0, ge=0)  # weight of the inverse-dynamics loss (1 - R^2 of the action) beside InfoNCE
    lr: float = Field(1e-3, gt=0)  # peak AdamW learning rate
    weight_decay: float = Field(0.05, ge=0)  # AdamW decoupled weight decay
    warmup: float = Field(0.05, ge=0, lt=1)  # linear warm-up fraction, then cosine decay to 0
    grad_clip: float = Field(1.0, ge=0)  # gradient-norm clip (0 = off)
    precision: Literal["auto", "fp32", "bf16"] = "fp32"  # auto: bf16 autocast on bf16-capable CPUs (measured slower under load)
    threads: int = Field(2, ge=1)  # torch CPU threads
    log_every: int = Field(25, ge=1)  # steps between logged loss points
    seed: int = Field(0, ge=0)  # seeds initialisation, batches and augmentation
    augment: AugmentConfig = AugmentConfig()


class HeldoutConfig(Section):
    """Measuring the encoder (heldout.py): the built-in worlds and procedural worlds it never trained on."""

    seeds: list[int] = Field(default_factory=lambda: [HELDOUT_SEEDS.start, HELDOUT_SEEDS.start + 1])  # held-out worlds
    n_db: int = Field(600, ge=2)  # database views per world (uniform free poses and headings)
    n_query: int = Field(200, ge=1)  # perturbed query views per world
    offset: float = Field(0.25, ge=0)  # query perturbation: at most this many metres ...
    yaw_deg: float = Field(15.0, ge=0, le=180)  # ... and degrees from its database view
    explore_steps: int = Field(1200, ge=0)  # pink-noise steps in `standard` for the reward precision (0 = skip)

    @model_validator(mode="after")
    def _heldout_range(self) -> "HeldoutConfig":
        bad = [s for s in self.seeds if s not in HELDOUT_SEEDS]
        if bad:
            raise ValueError(f"heldout.seeds: {bad[0]} lies outside [{HELDOUT_SEEDS.start}, {HELDOUT_SEEDS.stop})")
        if self.n_query > self.n_db:
            raise ValueError("heldout.n_query must not exceed heldout.n_db (each query perturbs one database view)")
        far = GoalsConfig().far_steps
        if 0 < self.explore_steps <= far:
            raise ValueError(f"heldout.explore_steps must be 0 or exceed filter_goals' far_steps ({far}) "
                             "so that the reward threshold can be calibrated")
        return self


class PretrainParams(Section):
    """The whole pretrain/params.yaml."""

    worlds: WorldsConfig = WorldsConfig()
    camera: CameraConfig = CameraConfig()
    robot: RobotConfig = RobotConfig()
    explore: ExploreConfig = ExploreConfig()
    model: ModelConfig = ModelConfig()
    train: TrainConfig = TrainConfig()
    heldout: HeldoutConfig = HeldoutConfig()

    @model_validator(mode="after")
    def _batch(self) -> "PretrainParams":
        if self.train.worlds_per_batch > self.worlds.count:
            raise ValueError(f"train.worlds_per_batch ({self.train.worlds_per_batch}) exceeds worlds.count ({self.worlds.count})")
        if self.train.pairs % self.train.worlds_per_batch:
            raise ValueError("train.pairs must be a multiple of train.worlds_per_batch")
        return self


def load_pretrain_params(path: str | Path = "pretrain/params.yaml") -> PretrainParams:
    """Read and validate pretrain/params.yaml; ParamsError with one line naming the key."""
    return load_model(path, PretrainParams, "the pretraining params file")
