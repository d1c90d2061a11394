"""The deployable actor and its building blocks (torch only, no training code).

Deployment (`deploy.py`, the evaluator, FQE) imports this module and `checkpoint.py`; the
trainer (`td3bc.py`) builds its networks from the same pieces. Shapes:

    Actor(state [B, history*D], goal [B, D]) -> action [B, 3] in (-1, 1)

Features fed to the actor are made by `embedding_features` (image mode: centred, unit-norm
encoder embeddings) or `pose_features` (state mode: normalized x, y, cos yaw, sin yaw).
An actor may carry a frozen `FrameEmbedding` (the learned distance embedding of
`distance.py`), applied to every frame and the goal before anything else.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import torch
from torch import nn
from torch.nn import functional as F

ACTION_DIM = 3


# ---------------------------------------------------------------- features
def embedding_features(emb: torch.Tensor, center: torch.Tensor | None) -> torch.Tensor:
    """Subtract the dataset-mean embedding (when given and non-zero) and renormalize to unit norm."""
    emb = emb.float()
    if center is not None and bool(torch.any(center != 0)):
        emb = F.normalize(emb - center.to(emb.device, torch.float32), dim=-1)
    return emb


def pose_features(pose: torch.Tensor, norm: dict) -> torch.Tensor:
    """Pose (x, y, yaw) [..., 3] -> [(x - cx)/s, (y - cy)/s, cos yaw, sin yaw] [..., 4].

    `norm` = {"center": [cx, cy], "scale": s}, fitted on the training poses and stored in the
    checkpoint so that evaluation uses the same map."""
    pose = pose.float()
    c = torch.as_tensor(norm["center"], dtype=torch.float32, device=pose.device)
    xy = (pose[..., :2] - c) / float(norm["scale"])
    return torch.cat([xy, torch.cos(pose[..., 2:3]), torch.sin(pose[..., 2:3])], dim=-1)


# ---------------------------------------------------------------- blocks
def mlp(in_dim: int, hidden: int, layers: int, out_dim: int, layer_norm: bool) -> nn.Sequential:
    """`layers` hidden layers of Linear -> [LayerNorm] -> ReLU, then a Linear head."""
    mods: list[nn.Module] = []
    d = in_dim
    for _ in range(layers):
        mods += [nn.Linear(d, hidden)] + ([nn.LayerNorm(hidden)] if layer_norm else []) + [nn.ReLU()]
        d = hidden
    mods.append(nn.Linear(d, out_dim))
    return nn.Sequential(*mods)


class FrameProjector(nn.Module):
    """Shared per-frame projector D -> 2w -> w with LayerNorm, applied to every stacked frame
    and to the goal (the authors' public code: 1024 -> 512 -> 256)."""

    def __init__(self, feature_dim: int, width: int):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(feature_dim, 2 * width), nn.LayerNorm(2 * width), nn.ReLU(),
                                 nn.Linear(2 * width, width), nn.LayerNorm(width))

    def forward(self, frames: torch.Tensor) -> torch.Tensor:  # [..., D] -> [..., w]
        return self.net(frames)


class FrameEmbedding(nn.Module):
    """Per-frame MLP D -> w -> w -> k (LayerNorm, GELU): the distance embedding phi, in which
    Euclidean distance between two frames estimates the steps between them (`distance.py`)."""

    def __init__(self, feature_dim: int, width: int, dim: int):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(feature_dim, width), nn.LayerNorm(width), nn.GELU(),
                                 nn.Linear(width, width), nn.LayerNorm(width), nn.GELU(), nn.Linear(width, dim))

    def forward(self, frames: torch.Tensor) -> torch.Tensor:  # [..., D] -> [..., k]
        return self.net(frames.float())


@dataclass(frozen=True)
class ActorSpec:
    """Everything needed to rebuild an Actor (stored in the checkpoint's config.json)."""

    feature_dim: int  # D: per-frame feature size
    history: int  # stacked frames per state
    hidden: int
    layers: int
    projector: int  # 0 = none
    layer_norm: bool
    last_init: float = 1e-3  # uniform init scale of the last layer (only used when building fresh)
    embedding: int = 0  # k of a frozen FrameEmbedding D -> k applied first (0 = none)
    embedding_width: int = 0

    def to_dict(self) -> dict:
        return asdict(self)


class Actor(nn.Module):
    """Deterministic goal-conditioned policy pi(s, g) = tanh(MLP([proj(s_frames), proj(g)]))."""

    def __init__(self, spec: ActorSpec):
        super().__init__()
        self.spec = spec
        d, h = spec.feature_dim, spec.history
        self.embedding = FrameEmbedding(d, spec.embedding_width, spec.embedding).requires_grad_(False) if spec.embedding else None
        d = spec.embedding or d
        self.projector = FrameProjector(d, spec.projector) if spec.projector else None
        per_frame = spec.projector or d
        self.net = mlp((h + 1) * per_frame, spec.hidden, spec.layers, ACTION_DIM, spec.layer_norm)
        last = self.net[-1]
        nn.init.uniform_(last.weight, -spec.last_init, spec.last_init)
        nn.init.uniform_(last.bias, -spec.last_init, spec.last_init)

    def _per_frame(self, module: nn.Module | None, obs: torch.Tensor) -> torch.Tensor:
        """`module` on every stacked frame and the goal of joint obs [B, (history+1)*d]."""
        if module is None:
            return obs
        return module(obs.reshape(obs.shape[0], self.spec.history + 1, -1)).flatten(1)

    def embed(self, obs: torch.Tensor) -> torch.Tensor:
        """obs [B, (history+1)*D] -> the frozen distance embedding of every frame [B, (history+1)*k]
        (obs itself without one): what the trained layers and the trainer's critic read."""
        return self._per_frame(self.embedding, obs)

    def act_embedded(self, z: torch.Tensor) -> torch.Tensor:
        """Embedded obs (`embed`) -> action [B, 3]."""
        return torch.tanh(self.net(self._per_frame(self.projector, z)))

    def pre_tanh(self, obs: torch.Tensor) -> torch.Tensor:
        """obs = [state, goal] [B, (history+1)*D] -> pre-tanh action [B, 3]."""
        return self.net(self._per_frame(self.projector, self.embed(obs)))

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.pre_tanh(obs))

    def forward(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return self.act(torch.cat([state, goal], dim=-1))


def _with_spec(actor: Actor, spec: ActorSpec, device: torch.device) -> Actor:
    """A new Actor with `spec` and `actor`'s trained layers (projector and MLP)."""
    out = Actor(spec).to(device)
    out.net.load_state_dict(actor.net.state_dict())
    if actor.projector is not None:
        out.projector.load_state_dict(actor.projector.state_dict())
    return out.eval()


def with_embedding(actor: Actor, embedding: FrameEmbedding) -> Actor:
    """The deployable actor on raw frame features: `embedding` (frozen) in front of `actor`,
    which was trained on the embedded features."""
    first = embedding.net[0]
    spec = replace(actor.spec, feature_dim=first.in_features, embedding=actor.spec.feature_dim,
                   embedding_width=first.out_features)
    full = _with_spec(actor, spec, first.weight.device)
    full.embedding.load_state_dict(embedding.state_dict())
    return full


def split_embedding(actor: Actor) -> tuple[FrameEmbedding | None, Actor]:
    """The inverse of `with_embedding`: (its embedding or None, the actor on embedded features)."""
    if actor.embedding is None:
        return None, actor
    spec = replace(actor.spec, feature_dim=actor.spec.embedding, embedding=0, embedding_width=0)
    inner = _with_spec(actor, spec, next(actor.net.parameters()).device)
    return actor.embedding, inner.requires_grad_(False)
