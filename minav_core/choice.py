"""Actions chosen by the trained critic among candidates (torch only, no training code).

    pi(s, g) = argmax over a in A(s, g) of min_j Q_j(s, a, g),
    A(s, g) = {actor(s, g)} + `candidates` actions drawn uniformly from [-1, 1]^3 afresh per call

or, with a tie tolerance `tie` > 0, of the candidates whose value is at least
Q_max - tie * |Q_max| the one that moves fastest: forward (largest a_x) or, for a policy on pose
features (`goal_speeds` = (vx_max, vy_max): map and state modes), toward the goal, the largest
vx cos(b) + vy sin(b) with b the goal's bearing from the newest pose (the action's velocities
as control.action_to_velocity maps them). The values are about gamma^(steps to the goal), so
`tie` = 1 - gamma^k takes as equal the actions the critic expects to arrive within k steps of
the best: a step's discount is about the critic's own spread over the candidates, so the
plain argmax would pick among near-equals by noise. The critic still decides which actions
count: a fast one it values lower than the tolerance allows is never taken.

Why the critic chooses: the TD3+BC actor extracts less of what its critic knows than the
critic can use, and maximising the critic over sampled actions at run time, with the actor's
action always among them, recovers it (docs/decisions.md, `train.candidates` and
`train.choice_tie_steps`). The clipped double-Q minimum is the trainer's own pessimism against
overestimated actions; uniform candidates are in the data's support, the collection's
pink-uniform actions cover the box.

The draws come from the policy's own seeded generator (`seed`, or (seed, stream) after
`reset_generator(stream)`), so an evaluation with the same tasks and batches repeats exactly.
The critic reads the features the trainer fed it: the actor's distance embedding (when it
carries one), applied to every frame and the goal.
"""

from __future__ import annotations

import torch
from torch import nn

from minav_core.critic import TwinCritic
from minav_core.policy import ACTION_DIM, Actor

POSE_DIM = 4  # policy.pose_features per frame

# Candidate rows per critic pass: its activations stay in cache (the elementwise LayerNorm / ReLU
# passes are memory-bound over all rows at once; `python benchmarks/bench_eval.py --part choice`).
CANDIDATE_ROWS = 2048


class CriticChoice(nn.Module):
    """A deployable policy with the Actor's call signature: (state [B, H*D], goal [B, D]) -> [B, 3]."""

    def __init__(self, actor: Actor, critic: TwinCritic, candidates: int, seed: int = 0, tie: float = 0.0,
                 goal_speeds: tuple[float, float] | None = None):
        super().__init__()
        if candidates < 1:
            raise ValueError(f"CriticChoice needs at least one candidate action, got {candidates}")
        if not 0 <= tie < 1:
            raise ValueError(f"CriticChoice's tie tolerance must lie in [0, 1), got {tie}")
        if goal_speeds is not None and (actor.spec.feature_dim != POSE_DIM or actor.spec.embedding):
            raise ValueError(f"CriticChoice toward the goal needs pose features ({POSE_DIM} per frame, no "
                             f"embedding), the actor reads {actor.spec.feature_dim}")
        self.actor, self.critic, self.candidates, self.seed = actor, critic, int(candidates), int(seed)
        self.tie = float(tie)
        self.goal_speeds = None if goal_speeds is None else (float(goal_speeds[0]), float(goal_speeds[1]))
        self.spec = actor.spec
        self.gen: torch.Generator | None = None
        self.reset_generator()

    def reset_generator(self, stream: int | None = None) -> None:
        """Restart the candidate stream (a new episode set that must repeat an earlier one); with
        `stream` (0 <= stream < 2^32 - 1), the stream of that index, one of many independent ones
        (the evaluator's chunk k: its episodes then repeat wherever and after whatever it runs)."""
        device = next(self.critic.parameters()).device
        self.gen = torch.Generator(device=device)
        self.gen.manual_seed(self.seed if stream is None else self.seed * 2**32 + 1 + stream)

    def embed(self, obs: torch.Tensor) -> torch.Tensor:
        """Joint obs [B, (H+1)*D] -> what the critic and the actor's trained layers read."""
        return self.actor.embed(obs)

    def draw(self, b: int, gen: torch.Generator | None = None) -> torch.Tensor:
        """Candidate actions [b, candidates + 1, 3] uniform in [-1, 1] from `gen` (default: the
        policy's own stream); slot 0 is replaced by the actor's action in `choose`."""
        device = next(self.critic.parameters()).device
        return torch.rand(b, self.candidates + 1, ACTION_DIM, generator=gen or self.gen, device=device) * 2 - 1

    @torch.no_grad()
    def act(self, obs: torch.Tensor) -> torch.Tensor:
        return self.choose(obs, self.draw(obs.shape[0]))

    @torch.no_grad()
    def choose(self, obs: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """The chosen actions [B, 3] of observations obs among their candidates u [B, n, 3]."""
        z = self.embed(obs.float())  # once, shared by the actor and the critic
        b, n = z.shape[0], u.shape[1]
        u = u.clone()
        u[:, 0] = self.actor.act_embedded(z).float()
        step = max(1, CANDIDATE_ROWS // n)  # observations per critic pass
        q = torch.cat([self.critic.q_candidates(z[i:i + step], u[i:i + step]).min(dim=0).values
                       for i in range(0, b, step)])  # [b, n]
        if self.tie == 0:
            return u[torch.arange(b, device=z.device), q.argmax(dim=1)]
        best = q.max(dim=1, keepdim=True).values
        near = q >= best - self.tie * best.abs()  # holds the argmax whatever the sign of Q
        speed = u[..., 0] if self.goal_speeds is None else self.speed_toward_goal(obs.float(), u)
        return u[torch.arange(b, device=z.device), speed.masked_fill(~near, -torch.inf).argmax(dim=1)]

    def speed_toward_goal(self, obs: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """obs [B, (H+1)*4] of pose features (policy.pose_features: x, y, cos yaw, sin yaw; the
        newest frame last before the goal), actions u [B, n, 3] -> m/s toward the goal [B, n]."""
        here, goal = obs[:, -2 * POSE_DIM:-POSE_DIM], obs[:, -POSE_DIM:]
        bearing = torch.atan2(goal[:, 1] - here[:, 1], goal[:, 0] - here[:, 0]) - torch.atan2(here[:, 3], here[:, 2])
        vx = (u[..., 0] + 1) * 0.5 * self.goal_speeds[0]  # control.action_to_velocity's mapping
        vy = u[..., 1] * self.goal_speeds[1]
        return vx * torch.cos(bearing)[:, None] + vy * torch.sin(bearing)[:, None]

    def forward(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return self.act(torch.cat([state, goal], dim=-1))
