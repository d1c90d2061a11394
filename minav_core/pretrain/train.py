"""Pretrain a small DINOv3 ViT from scratch with the time-contrastive objective (and, with
`train.motion_pairs`, the inverse-dynamics one beside it; see objective.py).

The model is a `transformers` DINOv3ViTModel, trained through the very backbone wrapper and
preprocessing that the encode stage uses (`encoders.hf.TransformersBackbone`,
`encoders.features.to_model_input`), on the L2-normalized CLS token that `encode.feature: cls`
reads, and saved with `save_pretrained`: `encode.model: <dir>` then loads it like any hub
checkpoint.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import torch
import torch.nn.functional as F

from minav_core.encoders.features import to_model_input
from minav_core.encoders.hf import TransformersBackbone
from minav_core.encoders.runtime import autocast, resolve_precision
from minav_core.pretrain.augment import augment_frames
from minav_core.pretrain.config import ModelConfig, PretrainParams
from minav_core.pretrain.objective import InverseDynamicsHead, PairSampler, info_nce, motion_loss


def build_model(cfg: ModelConfig, seed: int):
    """A randomly initialised DINOv3 ViT of the configured size (seeded)."""
    from transformers import DINOv3ViTConfig, DINOv3ViTModel

    config = DINOv3ViTConfig(patch_size=cfg.patch_size, hidden_size=cfg.hidden_size,
                             intermediate_size=cfg.mlp_ratio * cfg.hidden_size, num_hidden_layers=cfg.layers,
                             num_attention_heads=cfg.heads, num_register_tokens=cfg.registers,
                             image_size=cfg.input_size)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return DINOv3ViTModel(config)


def lr_at(step: int, total: int, peak: float, warmup: float) -> float:
    """Linear warm-up over the first `warmup` fraction, then cosine decay to zero."""
    w = max(1, int(round(warmup * total)))
    if step < w:
        return peak * (step + 1) / w
    return 0.5 * peak * (1.0 + math.cos(math.pi * (step - w) / max(1, total - w)))


@dataclass
class TrainResult:
    model: object  # the trained DINOv3ViTModel (eval mode, fp32)
    steps: int
    seconds: float
    images_per_s: float
    precision: str
    curve: list[dict] = field(default_factory=list)  # step, loss, accuracy, lr


def pretrain(frames: np.ndarray, episode_ends: np.ndarray, episode_world: np.ndarray, params: PretrainParams,
             progress: Callable[[dict], None] | None = None, actions: np.ndarray | None = None) -> TrainResult:
    """Fit the encoder on frames uint8 [N,H,W,3] cut into episodes (no pose is used; the commanded
    actions float [N,3], a_t taken between frames t and t+1, only with `train.motion_pairs`). Seeded: the
    global torch generator (DINOv3's training-time RoPE rescaling draws from it) is seeded inside a
    forked RNG state, so the same inputs give the same weights and the caller's RNG is untouched."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(params.train.seed)
        return _pretrain(frames, episode_ends, episode_world, params, progress, actions)


def _pretrain(frames, episode_ends, episode_world, params: PretrainParams, progress, actions) -> TrainResult:
    tc, mc = params.train, params.model
    torch.set_num_threads(tc.threads)
    device = torch.device("cpu")
    precision = "bf16" if resolve_precision(tc.precision, device) == "bf16" else "fp32"
    model = build_model(mc, tc.seed).train()
    backbone = TransformersBackbone(model)
    head = InverseDynamicsHead(mc.hidden_size) if tc.motion_pairs else None
    if head is not None:
        if actions is None or len(actions) != len(frames):
            raise ValueError(f"pretrain: train.motion_pairs needs one action per frame ({len(frames)} frames)")
        actions_t = torch.as_tensor(actions, dtype=torch.float32)
        action_var = actions_t.var(0).clamp_min(1e-6)
    named = list(model.named_parameters()) + ([] if head is None else list(head.named_parameters(prefix="head")))
    decay = [p for n, p in named if p.ndim >= 2 and "embeddings" not in n]
    rest = [p for n, p in named if not (p.ndim >= 2 and "embeddings" not in n)]
    opt = torch.optim.AdamW([{"params": decay, "weight_decay": tc.weight_decay},
                             {"params": rest, "weight_decay": 0.0}], lr=tc.lr, betas=(0.9, 0.95))
    sampler = PairSampler(episode_ends, episode_world, tc.positive_steps, tc.pairs, tc.worlds_per_batch, tc.seed)
    frames_t = torch.from_numpy(frames)
    episode_t = torch.from_numpy(sampler.episode)
    gen = torch.Generator().manual_seed(tc.seed)
    curve, t0 = [], time.perf_counter()
    for step in range(tc.steps):
        for group in opt.param_groups:
            group["lr"] = lr_at(step, tc.steps, tc.lr, tc.warmup)
        anchor, positive = sampler.sample()
        index = torch.from_numpy(np.concatenate([anchor, positive]))
        views = augment_frames(frames_t[index], tc.augment, gen)
        if head is not None:  # motion pairs [t0, t0+1, t1, t1+1, ...], one augmentation per pair
            now = torch.from_numpy(sampler.sample_steps(tc.motion_pairs))
            pairs = torch.stack([now, now + 1], dim=1).flatten()
            views = torch.cat([views, augment_frames(frames_t[pairs], tc.augment, gen, group=2)])
        x = to_model_input(views, mc.input_size, mc.input_size)
        with autocast(device, precision):
            cls = backbone(x).cls
        z = F.normalize(cls.float(), dim=1)
        nce, accuracy = info_nce(z[:len(index)], index, episode_t[index], tc.positive_steps, tc.temperature)
        motion = torch.zeros(())
        if head is not None:
            pair_z = z[len(index):].view(tc.motion_pairs, 2, -1)
            motion = motion_loss(head(pair_z[:, 0], pair_z[:, 1]), actions_t[now], action_var)
        loss = nce + tc.motion_weight * motion
        if not torch.isfinite(loss):
            raise FloatingPointError(f"pretrain: loss became {loss.item()} at step {step}")
        opt.zero_grad(set_to_none=True)
        loss.backward()
        if tc.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_([p for _, p in named], tc.grad_clip)
        opt.step()
        if step % tc.log_every == 0 or step == tc.steps - 1:
            point = {"step": step, "loss": nce.item(), "accuracy": accuracy.item(), "motion": motion.item(),
                     "lr": opt.param_groups[0]["lr"], "seconds": time.perf_counter() - t0}
            curve.append(point)
            if progress is not None:
                progress(point)
    seconds = time.perf_counter() - t0
    model.eval()
    images = tc.steps * 2 * (tc.pairs + tc.motion_pairs)
    return TrainResult(model, tc.steps, seconds, images / max(seconds, 1e-9), precision, curve)


def save_encoder(model, path: str | Path) -> None:
    """config.json + model.safetensors via save_pretrained (fp32 weights)."""
    model.save_pretrained(str(path), safe_serialization=True)
