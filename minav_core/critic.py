"""The fused twin critic Q_j(s, a, g) (torch only, no training code).

The trainer (`td3bc.py`) fits it, FQE (`fqe.py`) fits its own, and a shipped policy may carry
the trained one to choose its actions among candidates (`choice.py`). Twin Q networks are one
ensemble module: one GEMM per layer for all members.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
from torch import nn
from torch.nn import functional as F

from minav_core.policy import ACTION_DIM


class EnsembleLinear(nn.Module):
    """E independent Linear layers. Weight stored [in, E, out] so that a shared input is one
    GEMM against the [in, E*out] view and a per-member input one batched GEMM. `add`, when
    given, replaces the bias (it is accumulated inside the GEMM, no extra pass)."""

    def __init__(self, members: int, in_dim: int, out_dim: int, bias: bool = True):
        super().__init__()
        bound = 1 / math.sqrt(in_dim)  # nn.Linear's default init
        self.weight = nn.Parameter(torch.empty(in_dim, members, out_dim).uniform_(-bound, bound))
        self.bias = nn.Parameter(torch.empty(members, out_dim).uniform_(-bound, bound)) if bias else None

    def wide(self, x: torch.Tensor, m: int, add: torch.Tensor | None = None) -> torch.Tensor:
        """Shared input x [B, in] -> [B, m*out] (member-major columns)."""
        w = self.weight[:, 0] if m == 1 else self.weight[:, :m].reshape(self.weight.shape[0], -1)
        c = add if add is not None else None if self.bias is None else self.bias[:m].reshape(-1)
        return x @ w if c is None else torch.addmm(c, x, w)

    def forward(self, x: torch.Tensor, m: int, add: torch.Tensor | None = None) -> torch.Tensor:
        """x [B, in] (shared) or [m, B, in] -> [m, B, out] for the first m members.
        add: [B, m*out] for a shared x, [m, B, out] (or broadcastable) for a per-member x."""
        if x.dim() == 2:
            return self.wide(x, m, add).view(x.shape[0], m, -1).transpose(0, 1)
        c = add if add is not None else None if self.bias is None else self.bias[:m, None, :]
        w = self.weight[:, :m].transpose(0, 1)
        return torch.bmm(x, w) if c is None else torch.baddbmm(c, x, w)


class EnsembleLayerNorm(nn.Module):
    def __init__(self, members: int, dim: int):
        super().__init__()
        self.weight = nn.Parameter(torch.ones(members, 1, dim))
        self.bias = nn.Parameter(torch.zeros(members, 1, dim))

    def forward(self, x: torch.Tensor, m: int) -> torch.Tensor:
        # affine in the activation dtype (an fp32 weight would promote bf16 activations)
        return torch.addcmul(self.bias[:m].to(x.dtype), F.layer_norm(x, x.shape[-1:]), self.weight[:m].to(x.dtype))


@dataclass(frozen=True)
class CriticSpec:
    """Everything needed to rebuild a TwinCritic (stored in a checkpoint's config.json)."""

    feature_dim: int
    history: int
    hidden: int
    layers: int
    projector: int
    layer_norm: bool
    members: int = 2

    def to_dict(self) -> dict:
        return asdict(self)


class TwinCritic(nn.Module):
    """Q_j(s, a, g), j = 1..members, with an optional per-frame projector per member."""

    def __init__(self, feature_dim: int, history: int, hidden: int, layers: int, projector: int,
                 layer_norm: bool, members: int = 2):
        super().__init__()
        self.spec = CriticSpec(feature_dim, history, hidden, layers, projector, layer_norm, members)
        self.members, self.history, self.feature_dim = members, history, feature_dim
        self.proj = None
        if projector:
            self.proj = nn.ModuleList([EnsembleLinear(members, feature_dim, 2 * projector),
                                       EnsembleLayerNorm(members, 2 * projector),
                                       EnsembleLinear(members, 2 * projector, projector),
                                       EnsembleLayerNorm(members, projector)])
        d = (history + 1) * (projector or feature_dim)
        self.action_in = EnsembleLinear(members, ACTION_DIM, hidden)  # first layer's action columns (+ its bias)
        self.linears = nn.ModuleList()
        self.norms = nn.ModuleList()
        for i in range(layers):
            self.linears.append(EnsembleLinear(members, d, hidden, bias=i > 0))
            self.norms.append(EnsembleLayerNorm(members, hidden) if layer_norm else nn.Identity())
            d = hidden
        self.head = EnsembleLinear(members, d, 1)

    def forward(self, state: torch.Tensor, action: torch.Tensor, goal: torch.Tensor, m: int | None = None) -> torch.Tensor:
        """Q_j(s, a, g): state [B, H*D], action [B, 3], goal [B, D] -> [m, B] float32 (first m members)."""
        return self.q_obs(torch.cat([state, goal], dim=-1), action, m)

    def q_obs(self, obs: torch.Tensor, action: torch.Tensor, m: int | None = None) -> torch.Tensor:
        """The same on joint obs = [state, goal] [B, (H+1)*D] (what the sampler produces), or on
        per-member batches: obs [m, B, (H+1)*D] and action [m, B, 3], member j on its own rows."""
        m = m or self.members
        if obs.dim() == 3:
            x = self._projected(obs.flatten(0, 1), m, per_member=True) if self.proj is not None else obs
            return self._trunk(self.linears[0](x, m, add=self.action_in(action, m)), m)
        if self.proj is None:
            x = self.linears[0](obs, m, add=self.action_in.wide(action, m))
        else:
            x = self.linears[0](self._projected(obs, m), m, add=self.action_in(action, m))
        return self._trunk(x, m)

    def q_candidates(self, obs: torch.Tensor, actions: torch.Tensor, m: int | None = None) -> torch.Tensor:
        """Q of n candidate actions per obs: obs [B, (H+1)*D], actions [B, n, 3] -> [m, B, n]. The
        same values as q_obs on obs repeated n times, but the first layer's obs part (and the
        projector) runs once per obs instead of once per candidate."""
        m = m or self.members
        b, n = actions.shape[:2]
        a = self.action_in.wide(actions.reshape(b * n, ACTION_DIM), m)  # [B*n, m*hidden], with the first layer's bias
        if self.proj is None:  # [B, m*hidden] member-major, as a's columns
            x = (a.view(b, n, -1) + self.linears[0].wide(obs, m)[:, None]).view(b * n, m, -1).transpose(0, 1)
        else:  # per-member inputs: [m, B, hidden]
            o = self.linears[0](self._projected(obs, m), m)
            x = a.view(b, n, m, -1).permute(2, 0, 1, 3) + o[:, :, None]
            x = x.reshape(m, b * n, -1)
        return self._trunk(x, m).view(m, b, n)

    def _projected(self, obs: torch.Tensor, m: int, per_member: bool = False) -> torch.Tensor:
        """The per-frame projector on each of the H+1 frames: [B, (H+1)*D] -> [m, B, (H+1)*P];
        per_member: obs [m*B, (H+1)*D] holds member j's rows at j*B ... (j+1)*B - 1 -> [m, B, (H+1)*P]."""
        lin1, ln1, lin2, ln2 = self.proj
        frames = obs.reshape(-1, self.feature_dim)
        if per_member:
            frames = frames.view(m, -1, self.feature_dim)
        z = ln2(lin2(F.relu(ln1(lin1(frames, m), m)), m), m)
        return z.reshape(m, obs.shape[0] // m if per_member else obs.shape[0], -1)

    def _trunk(self, x: torch.Tensor, m: int) -> torch.Tensor:
        """The first layer's pre-activations [m, B, hidden] -> Q [m, B] (norm, ReLU, the other layers, head)."""
        for i, (lin, norm) in enumerate(zip(self.linears, self.norms)):
            if i:
                x = lin(x, m)
            x = F.relu(norm(x, m) if isinstance(norm, EnsembleLayerNorm) else x)
        with torch.autocast(x.device.type, enabled=False):  # fp32 head: Q resolution matters
            return self.head(x.float(), m).squeeze(-1)
