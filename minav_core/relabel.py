"""Hindsight-relabelled goal-conditioned transitions, sampled as vectorized index arithmetic.

Transitions (s_t, a_t, s_{t+n}) are drawn uniformly over frames t that have n recorded
successors in their episode (n = train.n_step): the last frame T of an episode is never a
transition start, because the outcome of its action a_T was not recorded (the next stored
frame is the reset).

    s_t     = [f_{t-H+1}, ..., f_t]   indices clamped at the episode start (the first frame
                                      is repeated), H = train.history
    s_{t+n} = [f_{t-H+n+1}, ..., f_{t+n}]

n-step returns (n > 1, uncorrected, as in Rainbow and D4PG): the transition carries the
recorded actions a_t .. a_{t+n-1} in one, the reward is the discounted first arrival within
the n steps, r = gamma^(j-1) when s_{t+j} is the first that reaches g (done = 1), and the
trainer bootstraps with gamma^n. A sparse goal reward then needs n times fewer bootstraps to
reach far starts; the price is the bias of valuing the recorded (pink-noise) actions after
a_t instead of the policy's.

Goals. Critic: a mixture of the current frame f_t (train.critic_current), the geometric
future f_{min(t+k, T)} with P(K=k) = p^(k-1) (1-p), k >= 1, inside the same episode
(train.critic_future, p = train.geom_p), and uniform over the valid goal set G
(train.critic_uniform). Actor: uniform over G only.

Reward: the scored state is s_{t+1}, the state the action arrives in, so the reward depends
on a_t ("the reward for arriving"); with n = 1, r = done = 1 when

    similarity:   S(s_{t+1}, g) = mean_h cos(f_h, g) over the newest R frames of s_{t+1} >= delta
                  (R = min(train.reward_history, H): a longer state need not blur the reward)
    ground_truth: pose_{t+1} within train.gt_distance metres and train.gt_heading_deg of the
                  goal frame's pose.

The evaluator's success test is consistent with this: after each executed step it scores
the newly observed state against the goal the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from minav_core.config import TrainConfig
from minav_core.dataset import OfflineData


@dataclass
class Batch:
    """Observations are stored joint, obs = [s, g] [B, (H+1)*D], so the networks need no concat."""

    obs: torch.Tensor  # [B, (H+1)*D] [s_t, critic goal]
    action: torch.Tensor  # [B, 3] a_t
    next_obs: torch.Tensor  # [B, (H+1)*D] [s_{t+n}, critic goal] (n = train.n_step, 1 by default)
    actor_obs: torch.Tensor  # [B, (H+1)*D] [s_t, actor goal (uniform over G)]
    reward: torch.Tensor  # [B] float: 1 when s_{t+1} reaches the critic goal (n > 1: gamma^(j-1), first arrival at s_{t+j})
    done: torch.Tensor  # [B] float 0/1: the goal was reached (the episode ends on success)
    feature_dim: int

    def _split(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return obs[:, :-self.feature_dim], obs[:, -self.feature_dim:]

    @property
    def state(self) -> torch.Tensor:
        return self._split(self.obs)[0]

    @property
    def goal(self) -> torch.Tensor:
        return self._split(self.obs)[1]

    @property
    def next_state(self) -> torch.Tensor:
        return self._split(self.next_obs)[0]

    @property
    def actor_goal(self) -> torch.Tensor:
        return self._split(self.actor_obs)[1]


# ---------------------------------------------------------------- index arithmetic
def transition_starts(ep_end: torch.Tensor, n: int = 1) -> torch.Tensor:
    """Frames with n recorded successors in their episode: t + n <= T (episode last frame)."""
    t = torch.arange(ep_end.numel(), device=ep_end.device)
    return t[t + n <= ep_end]


def rows(table: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """table[idx] for an index tensor of any shape: index_select, several times faster than
    advanced indexing on CPU for the samplers' feature gathers (the same values)."""
    return table.index_select(0, idx.reshape(-1)).view(*idx.shape, *table.shape[1:])


def stack_indices(t: torch.Tensor, ep_start: torch.Tensor, length: int) -> torch.Tensor:
    """[B] end frames -> [B, length] indices t-length+1 .. t, clamped at each episode start."""
    offsets = torch.arange(length - 1, -1, -1, device=t.device)
    return torch.maximum(t[:, None] - offsets, ep_start[t][:, None])


def geometric_offsets(n: int, p: float, gen: torch.Generator, device: torch.device | str = "cpu") -> torch.Tensor:
    """k >= 1 with P(K = k) = p^(k-1) (1 - p), by inversion: k = 1 + floor(log U / log p)."""
    u = torch.rand(n, generator=gen, device=device).clamp_min_(1e-12)
    return 1 + torch.floor(torch.log(u) / math.log(p)).long()


def future_goals(t: torch.Tensor, ep_end: torch.Tensor, p: float, gen: torch.Generator) -> torch.Tensor:
    """g = min(t + k, T) with k geometric, T the last frame of t's episode."""
    k = geometric_offsets(t.numel(), p, gen, t.device)
    return torch.minimum(t + k, ep_end[t])


def uniform_goals(n: int, goal_index: torch.Tensor, gen: torch.Generator) -> torch.Tensor:
    return goal_index[torch.randint(goal_index.numel(), (n,), generator=gen, device=goal_index.device)]


def critic_goals(t: torch.Tensor, data: OfflineData, cfg: TrainConfig, gen: torch.Generator) -> torch.Tensor:
    """Per-sample mixture of current / geometric future / uniform-from-G goal indices."""
    u = torch.rand(t.numel(), generator=gen, device=t.device)
    future = future_goals(t, data.ep_end, cfg.geom_p, gen)
    uniform = uniform_goals(t.numel(), data.goal_index, gen)
    g = torch.where(u < cfg.critic_current, t, future)
    return torch.where(u >= cfg.critic_current + cfg.critic_future, uniform, g)


# ---------------------------------------------------------------- rewards
def stacked_similarity(frames: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
    """S = mean cosine of stacked frames [B, H, D] with goals [B, D] (features are unit norm)."""
    return torch.einsum("bhd,bd->b", frames.float(), goal.float()) / frames.shape[1]


def yaw_difference(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """a - b wrapped to [-pi, pi) (radians)."""
    return torch.remainder(a - b + math.pi, 2 * math.pi) - math.pi


def pose_reached(pose: torch.Tensor, goal_pose: torch.Tensor, distance: float, heading_deg: float) -> torch.Tensor:
    """[B] bool: within `distance` metres and `heading_deg` degrees of yaw of the goal pose."""
    dist = torch.linalg.vector_norm(pose[..., :2] - goal_pose[..., :2], dim=-1)
    dyaw = yaw_difference(pose[..., 2], goal_pose[..., 2])
    return (dist <= distance) & (dyaw.abs() <= math.radians(heading_deg))


# ---------------------------------------------------------------- sampler
class HindsightSampler:
    """Draws relabelled batches from an OfflineData (all tensors on the data's device)."""

    def __init__(self, data: OfflineData, cfg: TrainConfig, seed: int | None = None,
                 obs_feat: torch.Tensor | None = None):
        """obs_feat [N, D'] (default data.feat): the per-frame features the observations are
        made of (the distance embedding's); rewards always score data.feat."""
        if cfg.reward in ("ground_truth", "map") and data.pose is None:
            raise ValueError(f"train.reward={cfg.reward} needs poses (the trajectory shards' or the map's)")
        self.data, self.cfg = data, cfg
        self.obs_feat = data.feat if obs_feat is None else obs_feat
        self.device = data.feat.device
        self.n_step = cfg.n_step
        self.starts = transition_starts(data.ep_end, self.n_step)
        if self.starts.numel() == 0:
            raise ValueError(f"the dataset has no transitions of {self.n_step} steps "
                             "(every episode is shorter than train.n_step + 1 frames)")
        self.gen = torch.Generator(device=self.device)
        self.gen.manual_seed(cfg.seed if seed is None else seed)

    def sample_indices(self, batch_size: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(t [B], critic goal index [B], actor goal index [B])."""
        t = self.starts[torch.randint(self.starts.numel(), (batch_size,), generator=self.gen, device=self.device)]
        return t, critic_goals(t, self.data, self.cfg, self.gen), uniform_goals(batch_size, self.data.goal_index, self.gen)

    def reward(self, t: torch.Tensor, next_frames: torch.Tensor, goal_idx: torch.Tensor) -> torch.Tensor:
        """r(s_{t+1}, g) in {0, 1} as float [B]; next_frames [B, R]: the newest R frames of s_{t+1}."""
        feat = self.data.feat
        if self.cfg.reward in ("ground_truth", "map"):  # data.pose: the true poses, or the map's in map mode
            pose = self.data.pose
            hit = pose_reached(pose[t + 1], pose[goal_idx], self.cfg.gt_distance, self.cfg.gt_heading_deg)
        else:
            hit = stacked_similarity(rows(feat, next_frames), rows(feat, goal_idx)) >= self.data.reward_threshold
        return hit.float()

    def n_step_reward(self, t: torch.Tensor, goal_idx: torch.Tensor) -> torch.Tensor:
        """gamma^(j-1) for the first j in 1..n whose s_{t+j} reaches the goal, else 0 (float [B])."""
        r = torch.zeros(t.shape, device=t.device)
        for j in range(1, self.n_step + 1):
            hit = self.reward(t + j - 1, stack_indices(t + j, self.data.ep_start, self.cfg.similarity_frames), goal_idx)
            r = torch.where(r > 0, r, hit * self.cfg.gamma ** (j - 1))
        return r

    def sample(self, batch_size: int) -> Batch:
        t, g, ga = self.sample_indices(batch_size)
        h, feat = self.cfg.history, self.obs_feat
        state = stack_indices(t, self.data.ep_start, h)  # f_{t-H+1} .. f_t
        arrived = stack_indices(t + self.n_step, self.data.ep_start, h)  # f_{t+n-H+1} .. f_{t+n}
        gather = lambda idx: rows(feat, idx).float().flatten(1)  # noqa: E731  [B, k] -> [B, k*D]
        next_obs = gather(torch.cat([arrived, g[:, None]], dim=1))
        r = self.n_step_reward(t, g)
        return Batch(
            obs=gather(torch.cat([state, g[:, None]], dim=1)),
            action=self.data.actions[t],
            next_obs=next_obs,
            actor_obs=gather(torch.cat([state, ga[:, None]], dim=1)),
            reward=r,
            done=(r > 0).float(),
            feature_dim=feat.shape[1],
        )
