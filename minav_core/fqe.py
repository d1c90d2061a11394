"""Fitted Q-Evaluation (FQE): an offline value estimate of each policy checkpoint.

Given a frozen policy pi, FQE fits an independent critic Q_w^pi(s, a, g) to the TD target

    y = r + gamma * (1 - done) * Q_w'(s', pi(s', g), g)

on dataset transitions (s, a, s') with goals g drawn from a mixture: a share
`fqe.future_goals` from the transition's geometric future in its episode (P(K=k) = p^(k-1)
(1-p), p = train.geom_p, as the trainer's hindsight goals), the rest uniformly from the
valid goal set G; the training reward r and terminal flag done (the
`relabel.HindsightSampler` of the trainer with that goal mixture) and the training discount
`train.gamma`. The fixed point Q^pi does not depend on which goals the fit sees (any mixture
that covers the scored pairs), but the fit does: with uniform goals in a large building a
transition almost never reaches its goal, so the TD targets carry almost no reward and the
values stay what the anchor and the network's extrapolation make them. Future goals put reward
into every batch (docs/decisions.md, `fqe.future_goals`). The action at s' is
the evaluated policy's, never the dataset's: Q_w^pi estimates the return of following pi,
not of the behaviour policy. w' is a Polyak copy of w (rate `fqe.tau`). The critic is the
trainer's fused `TwinCritic` with `fqe.members` members: independent fits side by side in
one GEMM per layer, each from its own random init on its own batches (member j reads rows
j*B ... (j+1)*B - 1 of every sampled batch) with its own target network, and a value is the
members' mean (no min: there is no max to correct in policy evaluation). One fit's ranking
of close checkpoints is mostly the noise of its batch stream and init: averaging independent
ones is what makes the ranking hold. It starts from Q = 0 (zeroed head).

The checkpoint's FQE score is

    score(pi) = mean over s0 in S0, g in G_eval of Q_w^pi(s0, pi(s0, g), g)

- S0: episode-start frames, as the state the dataset builds there (the first frame
  repeated over the history), min(`fqe.start_states`, episodes) distinct ones drawn with
  `fqe.seed`;
- G_eval: `fqe.eval_goals` goal frames drawn uniformly from G with `fqe.seed`;
- every (s0, g) pair of the cross product counts once. S0 and G_eval are the same for all
  checkpoints, so the scores are comparable and ranking them ranks the checkpoints.

Anchored fits (cost and comparability). Value propagation from a sparse reward at
gamma = 0.99 is slow; paying it per checkpoint would cost more than training. So one
anchor critic is fitted first (`fqe.anchor_steps`) to the uniform mixture of all the
checkpoints' policies (each step's next actions from a seeded random checkpoint), then
every checkpoint's fit starts from a copy of that anchor (critic, target and optimizer)
and runs `fqe.steps` with its own policy on the same seeded batches. The anchor treats
all checkpoints alike, so no checkpoint is favoured by its place in the order (a chain
that warm-starts each fit from the previous one made the scores grow with the position in
the chain), and common batches make the differences between checkpoints low-variance.
Checkpoints that carry the distance embedding (`distance.py`) are split from it: the
critic is fitted on embedded features, as the trainer's was. A checkpoint whose actions its
own critic chooses among candidates (`choice.py`, train.candidates > 0) is scored by its
actor: FQE targets for the chosen policy need the checkpoint critic on every candidate at
every s', while the actor's costs one forward. The ranking is of checkpoints, not of the
choice rule, and fqe.measure_sr reports how well it ranks the shipped policies' true success
rates (docs/decisions.md, "fqe"). Adam is fused as in the trainer; every update runs under bf16
autocast exactly when the trainer's would (`td3bc.resolve_bf16` on train.precision / the device).
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Protocol, Sequence

import torch
from torch import nn

from minav_core.checkpoint import CheckpointError, load_policy
from minav_core.choice import CriticChoice
from minav_core.config import Params
from minav_core.critic import TwinCritic
from minav_core.dataset import OfflineData
from minav_core.device import resolve_device
from minav_core.distance import embed_features
from minav_core.policy import FrameEmbedding, split_embedding
from minav_core.relabel import HindsightSampler, stack_indices
from minav_core.td3bc import resolve_bf16


class Transitions(Protocol):
    """What FQE reads from a batch (`relabel.Batch` has these). obs = [state, goal] joint."""

    obs: torch.Tensor       # [B, S+G] [s, g]
    action: torch.Tensor    # [B, 3] dataset action at s
    next_obs: torch.Tensor  # [B, S+G] [s', g]
    reward: torch.Tensor    # [B] float
    done: torch.Tensor      # [B] float, 1 where the episode ends at s'


Policy = Callable[[torch.Tensor], torch.Tensor]  # obs [B, S+G] -> action [B, 3] (`Actor.act`)
Sampler = Callable[[int], Transitions]          # batch size -> batch


class FQE:
    """One FQE learner: an ensemble critic (`q_obs(obs, action) -> [members, B]`, as
    `td3bc.TwinCritic`), its Polyak target and an optimizer. `fit` continues from the
    current weights; `copy.deepcopy` clones the whole learner (how fits start from the anchor)."""

    def __init__(self, critic: nn.Module, *, gamma: float, lr: float, tau: float, bf16: bool = False):
        self.critic = critic
        self.target = copy.deepcopy(critic).requires_grad_(False)
        self.device = next(critic.parameters()).device
        fused = {"fused": True} if self.device.type in ("cpu", "cuda") else {}  # one kernel per step, as the trainer
        self.opt = torch.optim.Adam(critic.parameters(), lr=lr, **fused)
        self.gamma, self.tau = gamma, tau
        self.bf16 = bf16

    def _autocast(self):
        return torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.bf16)

    @property
    def members(self) -> int:
        return self.critic.members

    def per_member(self, x: torch.Tensor) -> torch.Tensor:
        """Rows [members*B, ...] -> [members, B, ...]: member j's own batch is rows j*B ... (j+1)*B - 1."""
        return x.view(self.members, -1, *x.shape[1:])

    @torch.no_grad()
    def td_target(self, policy: Policy, batch: Transitions) -> torch.Tensor:
        """[members, B]: each member's target from its own target network on its own rows."""
        next_action = policy(batch.next_obs).float()  # the evaluated policy's action at s'
        next_q = self.target.q_obs(self.per_member(batch.next_obs), self.per_member(next_action)).float()
        return self.per_member(batch.reward) + self.gamma * (1.0 - self.per_member(batch.done)) * next_q

    def update(self, policy: Policy, batch: Transitions) -> torch.Tensor:
        """One step of every member on its own share of the batch (members * B rows)."""
        with self._autocast():
            y = self.td_target(policy, batch)
            q = self.critic.q_obs(self.per_member(batch.obs), self.per_member(batch.action)).float()  # [members, B]
        loss = (q - y).pow(2).mean(dim=1).sum()
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()
        with torch.no_grad():  # Polyak: w' <- w' + tau (w - w')
            torch._foreach_lerp_(list(self.target.parameters()), list(self.critic.parameters()), self.tau)
        return loss.detach()

    def fit(self, policy: Policy, sample: Sampler, steps: int, batch_size: int) -> float:
        """Run `steps` updates, each member on its own `batch_size` transitions; return the mean TD
        loss (summed over members) of the last tenth."""
        losses = torch.stack([self.update(policy, sample(batch_size * self.members)) for _ in range(steps)])
        return float(losses[-max(1, steps // 10):].mean())

    @torch.no_grad()
    def values(self, policy: Policy, states: torch.Tensor, goals: torch.Tensor, chunk_rows: int = 8192) -> torch.Tensor:
        """Q_w(s, pi(s, g), g) (members' mean) for every pair of states [S, .] x goals [G, .] -> [S, G]."""
        n_s, n_g = states.shape[0], goals.shape[0]
        out = torch.empty(n_s, n_g)
        per_chunk = max(1, chunk_rows // n_s)
        for g0 in range(0, n_g, per_chunk):
            g = goals[g0:g0 + per_chunk]
            # row i*S + j: state j, goal i
            obs = torch.cat([states.repeat(g.shape[0], 1), g.repeat_interleave(n_s, dim=0)], dim=1)
            with self._autocast():
                q = self.critic.q_obs(obs, policy(obs).float()).float().mean(dim=0)
            out[:, g0:g0 + g.shape[0]] = q.view(g.shape[0], n_s).T.cpu()
        return out

    def score(self, policy: Policy, states: torch.Tensor, goals: torch.Tensor) -> float:
        """The FQE score: mean of Q_w(s0, pi(s0, g), g) over all start-state x goal pairs."""
        return float(self.values(policy, states, goals).mean())


def mixture(policies: Sequence[Policy], seed: int) -> Policy:
    """The uniform mixture of policies, drawn per call: each FQE step's targets come from one
    seeded random member (one actor forward per step, however many checkpoints)."""
    gen = torch.Generator().manual_seed(seed)

    def act(obs: torch.Tensor) -> torch.Tensor:
        return policies[int(torch.randint(len(policies), (), generator=gen))](obs)

    return act


def score_policies(policies: Sequence[Policy], make_fqe: Callable[[], FQE], make_sampler: Callable[[int], Sampler],
                   start_states: torch.Tensor, eval_goals: torch.Tensor, steps: int, batch_size: int,
                   anchor_steps: int, seed: int = 0,
                   on_scored: Callable[[int, float, float], None] | None = None,
                   only: Sequence[int] | None = None) -> list[float]:
    """Anchored FQE scores: fit an anchor to the policies' mixture, then each policy from a copy.

    `make_sampler(seed)` must return a freshly seeded sampler: every policy's fit sees the
    same batches (seed), the anchor's others (seed + 1). `only`: score just these policies (in
    this order; the anchor is still fitted to all): each score equals its score in the full run,
    so processes can share the checkpoints out."""
    anchor = make_fqe()
    if anchor_steps:
        anchor.fit(mixture(policies, seed), make_sampler(seed + 1), anchor_steps, batch_size)
    scores = []
    for i in range(len(policies)) if only is None else only:
        policy = policies[i]
        fqe = copy.deepcopy(anchor)  # critic, target and optimizer state together
        loss = fqe.fit(policy, make_sampler(seed), steps, batch_size)
        scores.append(fqe.score(policy, start_states, eval_goals))
        if on_scored is not None:
            on_scored(i, scores[-1], loss)
    return scores


# ---------------------------------------------------------------- checkpoints on the offline data
def fqe_sampler(data: OfflineData, params: Params, seed: int | None = None,
                obs_feat: torch.Tensor | None = None) -> HindsightSampler:
    """The trainer's sampler and reward with critic goals fqe.future_goals from the geometric
    future, the rest uniform from G (seed: fqe.seed), one step per transition whatever
    train.n_step: FQE values the policy as it runs, step by step."""
    future = params.fqe.future_goals
    cfg = params.train.model_copy(update={"critic_future": future, "critic_uniform": 1.0 - future,
                                          "critic_current": 0.0, "n_step": 1})
    return HindsightSampler(data, cfg, seed=params.fqe.seed if seed is None else seed, obs_feat=obs_feat)


def start_states(data: OfflineData, history: int, n: int, seed: int, feat: torch.Tensor | None = None) -> torch.Tensor:
    """min(n, episodes) distinct episode-start states [S, history*D], drawn with `seed`
    (features: `feat`, default data.feat)."""
    feat = data.feat if feat is None else feat
    starts = torch.unique(data.ep_start)
    gen = torch.Generator().manual_seed(seed)
    pick = starts[torch.randperm(starts.numel(), generator=gen)[:n].sort().values]
    return feat[stack_indices(pick.to(feat.device), data.ep_start, history)].float().flatten(1)


def eval_goals(data: OfflineData, n: int, seed: int, feat: torch.Tensor | None = None) -> torch.Tensor:
    """n goal features drawn uniformly (with replacement) from the valid goal set G, with `seed`."""
    feat = data.feat if feat is None else feat
    gen = torch.Generator().manual_seed(seed + 1)
    idx = data.goal_index.cpu()[torch.randint(data.goal_index.numel(), (n,), generator=gen)]
    return feat[idx.to(feat.device)].float()


def shared_embedding(actors: Sequence[nn.Module], dirs: Sequence[Path]) -> tuple[FrameEmbedding | None, list[nn.Module]]:
    """Split the distance embedding off every actor (`policy.split_embedding`): FQE then fits
    its critic on embedded features, as the trainer did. All must carry the same one (or none)."""
    split = [split_embedding(a) for a in actors]
    weights = lambda emb: None if emb is None else list(emb.state_dict().values())  # noqa: E731
    first = split[0][0]
    for d, (emb, _) in zip(dirs, split):
        a, b = weights(emb), weights(first)
        if (a is None) != (b is None) or (a is not None and not all(torch.equal(x, y) for x, y in zip(a, b))):
            raise CheckpointError(f"{d}: its distance embedding differs from {dirs[0]}'s (checkpoints of different runs?)")
    return first, [inner for _, inner in split]


def make_fqe(params: Params, feature_dim: int, device: torch.device) -> FQE:
    """A fresh FQE learner sized by params.fqe (projector and LayerNorm as the trainer's critic)."""
    cfg, train = params.fqe, params.train
    torch.manual_seed(cfg.seed)
    critic = TwinCritic(feature_dim, train.history, cfg.hidden, cfg.layers, train.projector, train.layer_norm,
                        members=cfg.members).to(device)
    with torch.no_grad():  # start from Q = 0, the value of a sparse 0/1 reward before any evidence
        critic.head.weight.zero_()
        critic.head.bias.zero_()
    return FQE(critic, gamma=train.gamma, lr=cfg.lr, tau=cfg.tau, bf16=resolve_bf16(train.precision, device))


def load_checkpoints(dirs: Sequence[Path], data: OfflineData, params: Params,
                     device: torch.device | str = "cpu") -> list[nn.Module]:
    """Load every checkpoint (frozen actors on `device`) before any scoring starts, so a
    missing, corrupt or mismatched one fails at once with an error naming its directory.
    A critic-chosen policy (`choice.CriticChoice`) is scored by its actor (see the module
    docstring)."""
    actors = []
    for d in dirs:
        policy, meta = load_policy(d, device)
        actor = policy.actor if isinstance(policy, CriticChoice) else policy
        expected = {"mode": data.mode, "feature_dim": data.feature_dim, "history": params.train.history}
        for key, want in expected.items():
            if meta[key] != want:
                raise CheckpointError(f"{d}: config.json {key} is {meta[key]!r}, the offline data needs {want!r}")
        actors.append(actor.requires_grad_(False))
    return actors


@dataclass
class FQEResult:
    scores: list[float]  # one per checkpoint, in the given order
    losses: list[float]  # final mean TD loss of each fit
    seconds: float  # wall time of fitting and scoring (checkpoint loading excluded)
    n_start_states: int
    n_eval_goals: int


def score_checkpoints(dirs: Sequence[Path], data: OfflineData, params: Params,
                      on_scored: Callable[[int, float, float], None] | None = None,
                      only: Sequence[int] | None = None) -> FQEResult:
    """Anchored FQE score of every checkpoint directory (see the module docstring), or of the
    indices `only` (scores and losses in that order)."""
    device = resolve_device(params.train.device, "train.device")
    data = data.to(device)
    embedding, actors = shared_embedding(load_checkpoints(dirs, data, params, device), dirs)
    feat = data.feat if embedding is None else embed_features(embedding, data.feat)
    obs_feat = None if embedding is None else feat
    cfg = params.fqe
    s0 = start_states(data, params.train.history, cfg.start_states, cfg.seed, feat)
    goals = eval_goals(data, cfg.eval_goals, cfg.seed, feat)
    losses: list[float] = []

    def record(i: int, score: float, loss: float) -> None:
        losses.append(loss)
        if on_scored is not None:
            on_scored(i, score, loss)

    t0 = time.perf_counter()
    scores = score_policies([a.act for a in actors], lambda: make_fqe(params, feat.shape[1], device),
                            lambda seed: fqe_sampler(data, params, seed, obs_feat).sample, s0, goals,
                            cfg.steps, cfg.batch_size, cfg.anchor_steps, seed=cfg.seed, on_scored=record, only=only)
    return FQEResult(scores, losses, time.perf_counter() - t0, int(s0.shape[0]), int(goals.shape[0]))
