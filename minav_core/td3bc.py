"""Goal-conditioned TD3+BC (Fujimoto & Gu 2021) on hindsight-relabelled batches.

Critic: `train.critics` Q networks (TD3's twins by default) fused into one ensemble module (one
GEMM per layer for all), clipped double-Q targets (the minimum over all of them, as in SAC-N
for more than two) with target policy smoothing,

    y = r + gamma^n (1 - done) min_j Q'_j(s', clip(pi'(s', g) + clip(eps, -c, c), -1, 1), g),
    eps ~ N(0, policy_noise^2), c = noise_clip, s' = s_{t+n} (n = train.n_step, relabel.py).

Actor, every `policy_freq` critic steps (targets are Polyak-averaged at the same time):

    raw (the paper):     L = -Q_1(s, pi, g) + bc_lambda * ||pi - a||^2      (squared norm over the 3 dims)
    normalized (TD3+BC): L = -alpha * Q_1 / mean|Q_1| + mean((pi - a)^2)

The paper's lambda weights the BC term; d3rlpy's and CORL's alpha weights the Q term, so
bc_lambda = 0.001 in the raw form is not alpha = 0.001. With Q in [0, 1] the raw form's BC
pull is tiny and the actor's tanh saturates unless guarded (near-zero last layer, LayerNorm,
gradient clipping): `saturated` logs the fraction of action dimensions with |pi| > 0.99.
`saturation_penalty` > 0 adds saturation_penalty * sum relu(|u| - saturation_knee)^2 on the
pre-tanh u, since a saturated actor gets no gradient from Q and would stay where it is.

Precision: bf16 autocast is entered around each update (never around the loop) on CUDA and
on CPUs with native bf16 (AVX512-BF16/AMX); the critic heads and all losses stay in fp32.
On CPU a fixed seed gives the same weights run after run.
"""

from __future__ import annotations

import copy
import math
from dataclasses import replace
from concurrent.futures import ThreadPoolExecutor
from typing import Callable, Iterable, Iterator

import torch
from torch import nn

from minav_core.config import TrainConfig
from minav_core.critic import TwinCritic
from minav_core.encoders.runtime import cpu_supports_bf16
from minav_core.policy import Actor, ActorSpec
from minav_core.relabel import Batch

SATURATION = 0.99  # |action| above this counts as a saturated tanh


class TrainingDiverged(RuntimeError):
    """A loss became NaN or Inf; training stops and no checkpoint is written from then on."""


# ---------------------------------------------------------------- helpers
def bf16_supported(device: torch.device) -> bool:
    """bf16 autocast runs here (on AVX-512 CPUs without bf16 units it is emulated: slow)."""
    if device.type == "cuda":
        return torch.cuda.is_bf16_supported()
    return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())


def bf16_native(device: torch.device) -> bool:
    """bf16 runs on matrix units here (CUDA, or CPUs with AMX-BF16 / AVX512-BF16): faster than fp32."""
    return torch.cuda.is_bf16_supported() if device.type == "cuda" else cpu_supports_bf16()


def resolve_bf16(precision: str, device: torch.device) -> bool:
    """precision 'bf16' where it runs at all; 'auto' only where it is native: emulated bf16 on an
    AVX-512 CPU without bf16 units runs slower than fp32 (docs/benchmarks.md)."""
    if precision == "bf16" and not bf16_supported(device):
        raise ValueError(f"train.precision=bf16 but this {device.type} cannot run bf16")
    return precision == "bf16" or (precision == "auto" and bf16_native(device))


def lr_factor(step: int, total: int, decay: bool) -> float:
    """Cosine decay from 1 to 0.1 over `total` steps (1 when decay is off)."""
    if not decay:
        return 1.0
    return 0.1 + 0.45 * (1 + math.cos(math.pi * min(step, total) / total))


def actor_spec(cfg: TrainConfig, feature_dim: int) -> ActorSpec:
    return ActorSpec(feature_dim=feature_dim, history=cfg.history, hidden=cfg.hidden, layers=cfg.layers,
                     projector=cfg.projector, layer_norm=cfg.layer_norm, last_init=cfg.actor_last_init)


# ---------------------------------------------------------------- trainer
class TD3BC:
    """Networks, optimizers and one update step. `update` returns detached tensors (no host sync)."""

    def __init__(self, cfg: TrainConfig, feature_dim: int, device: torch.device | str = "cpu",
                 total_steps: int | None = None):
        self.cfg, self.device = cfg, torch.device(device)
        self.total_steps = total_steps or cfg.steps
        self.bf16 = resolve_bf16(cfg.precision, self.device)
        # the normalized loss with alpha = 0 is pure behaviour cloning (the evaluation baseline)
        self.bc_only = cfg.actor_loss == "normalized" and cfg.alpha == 0
        torch.manual_seed(cfg.seed)
        self.actor = Actor(actor_spec(cfg, feature_dim)).to(self.device)
        self.critic = TwinCritic(feature_dim, cfg.history, cfg.hidden, cfg.layers, cfg.projector, cfg.layer_norm,
                                 members=cfg.critics).to(self.device)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        fused = {"fused": True} if self.device.type in ("cpu", "cuda") else {}
        self.actor_opt = torch.optim.AdamW(self.actor.parameters(), lr=cfg.lr_actor, weight_decay=cfg.weight_decay, **fused)
        self.critic_opt = torch.optim.AdamW(self.critic.parameters(), lr=cfg.lr_critic, weight_decay=cfg.weight_decay, **fused)
        self.gen = torch.Generator(device=self.device)
        self.gen.manual_seed(cfg.seed + 1)
        self.step = 0
        self._finite = torch.ones((), dtype=torch.bool, device=self.device)
        zero = torch.zeros((), device=self.device)
        self._actor_stats = {"actor_loss": zero, "bc_mse": zero, "saturated": zero}

    # -- pieces
    def _autocast(self):
        return torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.bf16)

    def _clip(self, params: Iterable[torch.Tensor]) -> None:
        if self.cfg.grad_clip > 0:
            nn.utils.clip_grad_norm_(params, self.cfg.grad_clip, foreach=True)

    def _set_lr(self) -> None:
        f = lr_factor(self.step, self.total_steps, self.cfg.lr_decay)
        for opt, base in ((self.actor_opt, self.cfg.lr_actor), (self.critic_opt, self.cfg.lr_critic)):
            for group in opt.param_groups:
                group["lr"] = base * f

    @property
    def lr(self) -> float:
        return self.critic_opt.param_groups[0]["lr"]

    def critic_loss(self, b: Batch) -> tuple[torch.Tensor, torch.Tensor]:
        cfg = self.cfg
        with torch.no_grad():
            noise = torch.randn(b.action.shape, generator=self.gen, device=self.device) * cfg.policy_noise
            next_action = (self.actor_target.act(b.next_obs).float() + noise.clamp(-cfg.noise_clip, cfg.noise_clip)).clamp(-1, 1)
            next_q = self.critic_target.q_obs(b.next_obs, next_action).min(dim=0).values
            y = b.reward + cfg.gamma ** cfg.n_step * (1 - b.done) * next_q  # batches span n_step steps
        q = self.critic.q_obs(b.obs, b.action)  # [critics, B]
        return (q - y).pow(2).mean(dim=1).sum(), q.detach()

    def actor_loss(self, b: Batch) -> tuple[torch.Tensor, dict]:
        cfg = self.cfg
        pre = self.actor.pre_tanh(b.actor_obs).float()
        pi = torch.tanh(pre)
        q = self.critic.q_obs(b.actor_obs, pi, m=1)[0]
        sq = (pi - b.action).pow(2)
        if cfg.actor_loss == "raw":
            loss = -q.mean() + cfg.bc_lambda * sq.sum(dim=1).mean()
        else:
            loss = -cfg.alpha * q.mean() / q.abs().mean().detach().clamp_min(1e-6) + sq.mean()
        if cfg.saturation_penalty > 0:  # keeps the tanh off its flat ends, where dQ/da no longer moves the actor
            loss = loss + cfg.saturation_penalty * (pre.abs() - cfg.saturation_knee).clamp_min(0).pow(2).sum(dim=1).mean()
        stats = {"actor_loss": loss.detach(), "bc_mse": sq.mean().detach(),
                 "saturated": (pi.detach().abs() > SATURATION).float().mean()}
        return loss, stats

    # -- the step
    def update(self, batch: Batch) -> dict[str, torch.Tensor]:
        self.step += 1
        self._set_lr()
        if self.bf16:  # cast the observations once, not in every network that reads them
            batch = replace(batch, obs=batch.obs.bfloat16(), next_obs=batch.next_obs.bfloat16(),
                            actor_obs=batch.actor_obs.bfloat16())
        if self.bc_only:  # behaviour cloning: no critic, the actor imitates every step
            return self._bc_update(batch)
        with self._autocast():
            c_loss, q = self.critic_loss(batch)
        self.critic_opt.zero_grad(set_to_none=True)
        c_loss.backward()
        self._clip(self.critic.parameters())
        self.critic_opt.step()
        self._finite &= torch.isfinite(c_loss)

        if self.step % self.cfg.policy_freq == 0:
            self.critic.requires_grad_(False)  # the actor loss needs dQ/da, not critic weight grads
            with self._autocast():
                a_loss, self._actor_stats = self.actor_loss(batch)
            self.critic.requires_grad_(True)
            self.actor_opt.zero_grad(set_to_none=True)
            a_loss.backward()
            self._clip(self.actor.parameters())
            self.actor_opt.step()
            self._finite &= torch.isfinite(a_loss)
            with torch.no_grad():
                for net, target in ((self.actor, self.actor_target), (self.critic, self.critic_target)):
                    torch._foreach_lerp_(list(target.parameters()), list(net.parameters()), self.cfg.tau)
        return {"critic_loss": c_loss.detach(), "q_mean": q.mean(), "q_std": q.std(), "q_min": q.min(),
                "q_max": q.max(), **self._actor_stats}

    def _bc_update(self, b: Batch) -> dict[str, torch.Tensor]:
        with self._autocast():
            pi = torch.tanh(self.actor.pre_tanh(b.actor_obs).float())
            loss = (pi - b.action).pow(2).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        loss.backward()
        self._clip(self.actor.parameters())
        self.actor_opt.step()
        self._finite &= torch.isfinite(loss)
        zero = torch.zeros((), device=self.device)
        return {"critic_loss": zero, "q_mean": zero, "q_std": zero, "q_min": zero, "q_max": zero,
                "actor_loss": loss.detach(), "bc_mse": loss.detach(),
                "saturated": (pi.detach().abs() > SATURATION).float().mean()}

    def raise_if_diverged(self, since_step: int = 0) -> None:
        """One host sync: raise TrainingDiverged if any loss since the last check was NaN/Inf."""
        if not bool(self._finite):
            raise TrainingDiverged(f"a training loss became NaN or Inf between steps {since_step} and {self.step}"
                                   " (check the embeddings and the learning rates)")


def train_loop(trainer: TD3BC, sample: Callable[[int], Batch], steps: int, *, save_every: int, log_every: int,
               on_log: Callable[[int, dict[str, float]], None] = lambda step, stats: None,
               on_save: Callable[[int], None] = lambda step: None,
               progress: Callable[[int], None] = lambda n: None) -> dict[str, float]:
    """Run `steps` updates; every `log_every` steps and before every save, check for NaN/Inf
    (raising TrainingDiverged before anything is saved from diverged weights) and report
    float stats. Returns the last stats.

    The next batch is sampled on a background thread while the update runs: the same calls of
    `sample` in the same order (only that thread calls it, one call at a time, none after the
    last step), so the same batches; torch ops release the GIL, so sampling takes a second core
    where one is free (about an eighth of a default step)."""
    last_check, stats = trainer.step, {}
    with ThreadPoolExecutor(1, thread_name_prefix="sample") as pool:
        for batch in _sampled_ahead(pool, sample, trainer.cfg.batch_size, steps):
            out = trainer.update(batch)
            step = trainer.step
            saving = step % save_every == 0 or step == steps
            if saving or step % log_every == 0:
                trainer.raise_if_diverged(last_check)
                last_check = step
                stats = {k: float(v) for k, v in out.items()} | {"lr": trainer.lr}
                on_log(step, stats)
            if saving:
                on_save(step)
            progress(1)
    return stats


def _sampled_ahead(pool: ThreadPoolExecutor, sample: Callable[[int], Batch], batch_size: int, n: int) -> Iterator[Batch]:
    """n batches, each sampled on `pool` while the caller uses the one before."""
    ahead = pool.submit(sample, batch_size) if n else None
    for i in range(n):
        batch = ahead.result()
        ahead = pool.submit(sample, batch_size) if i + 1 < n else None
        yield batch
