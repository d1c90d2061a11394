"""The distance embedding: per-frame features in which Euclidean distance counts steps.

Why. A critic on raw image features learns values within an episode but does not carry
them to the same place seen in another episode (docs/studies.md, "Why image features are
hard for this learner"). A value that is a distance between
two embedded frames generalizes by construction: two frames of one place from different
episodes get close embeddings, hence the same value to every goal.

What (label-free; Hilbert representations, Park et al. 2024). Learn phi: D -> k with

    V(s, g) = -|| phi(f_s) - phi(f_g) ||

by expectile TD on the offline frames, the value of reaching g as minus the steps to it:

    y = -(1 - hit(s, g)) + gamma * (1 - hit(s, g)) * V'(s_next, g)
    y = max(y, -(1 - gamma^k) / (1 - gamma))                 (goal k frames ahead in s's episode:
                                                             the recording is a path of k steps)
    loss = |tau - 1[y < V'(s, g)]| * (y - V(s, g))^2        (expectile tau > 0.5: the
                                                             best of the recorded futures)

V' uses a Polyak copy of phi (rate distance.tau). hit(s, g): g is s's own frame, or (similarity reward) their
cosine reaches the data's reward threshold, the method's own "same place" test; that is
what ties episodes together. Goals: the current frame, the geometric future of the same
episode (p = gamma) and uniform over all frames (shares below). States are single frames;
the policy stacks embedded frames as it stacks raw ones.

The `distance` stage writes phi to data/distance/ (`save_embedding`; dim 0 writes "off");
train learns TD3+BC on the standardized phi features (`embed_features`), and the deployed
actor carries phi in front (`policy.with_embedding`), so it reads the encoder's features.
"""

from __future__ import annotations

import copy
import json
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from minav_core.config import DistanceConfig, TrainConfig
from minav_core.dataset import OfflineData
from minav_core.policy import FrameEmbedding
from minav_core.relabel import future_goals, pose_reached, rows, transition_starts
from minav_core.store import atomic_dir
from minav_core.td3bc import resolve_bf16

FORMAT = "minav-distance/1"
CONFIG, WEIGHTS = "config.json", "embedding.safetensors"

CURRENT_GOALS, UNIFORM_GOALS = 0.2, 0.3  # goal shares; the rest is the geometric future
PROBE_PAIRS = 4000  # random frame pairs for the pose diagnostic


@dataclass
class EmbeddingFit:
    embedding: FrameEmbedding  # standardized: embedded frames have zero mean, mean std 1
    stats: dict


def value(phi: FrameEmbedding, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """V = -||phi(a) - phi(b)||."""
    return embedded_value(phi(a), phi(b))


def embedded_value(za: torch.Tensor, zb: torch.Tensor) -> torch.Tensor:
    """-||za - zb|| on embedded frames (the epsilon keeps the gradient finite at za = zb)."""
    return -((za - zb).float().pow(2).sum(-1) + 1e-8).sqrt()


def hit_fn(data: OfflineData, cfg: TrainConfig) -> Callable[[torch.Tensor, torch.Tensor], torch.Tensor]:
    """(frame t [B], goal g [B]) -> bool [B]: t reaches g under the training reward."""
    if cfg.reward == "ground_truth":
        pose = data.pose
        return lambda t, g: (t == g) | pose_reached(pose[t], pose[g], cfg.gt_distance, cfg.gt_heading_deg)
    feat, threshold = data.feat, data.reward_threshold
    return lambda t, g: (t == g) | ((rows(feat, t).float() * rows(feat, g).float()).sum(-1) >= threshold)


def standardize(phi: FrameEmbedding, feat: torch.Tensor) -> FrameEmbedding:
    """Fold z -> (z - mean) / s into phi's last layer (s: the mean per-dimension std over
    `feat`), so features are O(1) for the trainer's MLPs and distances keep their ratios."""
    with torch.no_grad():
        z = embed_features(phi, feat)
        mean, scale = z.mean(0), z.std(0).mean().clamp_min(1e-6)
        last = phi.net[-1]
        last.weight.div_(scale)
        last.bias.sub_(mean).div_(scale)
    return phi


@torch.no_grad()
def embed_features(phi: FrameEmbedding, feat: torch.Tensor, chunk: int = 65536) -> torch.Tensor:
    """[N, D] -> [N, k] float32."""
    return torch.cat([phi(feat[i:i + chunk]).float() for i in range(0, feat.shape[0], chunk)])


@torch.no_grad()
def distance_spearman(phi: FrameEmbedding, data: OfflineData, seed: int) -> float | None:
    """Spearman of V against minus the true distance on random frame pairs (poses measure,
    never train); None without poses."""
    if data.pose is None:
        return None
    gen = torch.Generator(device=data.feat.device).manual_seed(seed)
    t, g = (torch.randint(data.n_frames, (PROBE_PAIRS,), generator=gen, device=data.feat.device) for _ in range(2))
    v = value(phi, data.feat[t].float(), data.feat[g].float())
    d = torch.linalg.vector_norm(data.pose[t, :2] - data.pose[g, :2], dim=-1)
    rank = lambda x: x.argsort().argsort().double()  # noqa: E731 (ties have probability ~0 here)
    return float(torch.corrcoef(torch.stack([rank(v), rank(-d)]))[0, 1])


def fit_embedding(data: OfflineData, cfg: DistanceConfig, train: TrainConfig,
                  progress: Callable[[int], None] | None = None,
                  probe: Callable[[int, FrameEmbedding], None] | None = None, probe_every: int = 0) -> EmbeddingFit:
    """Learn phi on `data` (image features) with `cfg`; the hit test follows train.reward,
    the precision train.precision. See the module docstring. `probe(step, phi)` is called every
    `probe_every` steps under no_grad (learning curves: benchmarks/distance_curve.py)."""
    device = data.feat.device
    torch.manual_seed(cfg.seed)
    phi = FrameEmbedding(data.feature_dim, cfg.width, cfg.dim).to(device)
    target = copy.deepcopy(phi).requires_grad_(False)
    opt = torch.optim.Adam(phi.parameters(), lr=cfg.lr, fused=True)
    gen = torch.Generator(device=device).manual_seed(cfg.seed)
    starts, hit, feat = transition_starts(data.ep_end), hit_fn(data, train), data.feat
    bf16 = resolve_bf16(train.precision, device)
    horizon = 1 / (1 - cfg.gamma)  # |V| never exceeds it

    def draw() -> tuple[torch.Tensor, ...]:  # a batch: states, next states, goals, hit and floor
        t = starts[torch.randint(starts.numel(), (cfg.batch_size,), generator=gen, device=device)]
        u = torch.rand(t.numel(), generator=gen, device=device)
        future = torch.where(u < CURRENT_GOALS, t, future_goals(t, data.ep_end, cfg.gamma, gen))
        uniform = u >= 1 - UNIFORM_GOALS
        g = torch.where(uniform, torch.randint(data.n_frames, t.shape, generator=gen, device=device), future)
        floor = torch.where(uniform, -horizon, -(1 - cfg.gamma ** (g - t).float()) / (1 - cfg.gamma))
        done = hit(t, g).float()
        s, s_next, goal = (rows(feat, i).float() for i in (t, t + 1, g))
        return s, s_next, goal, done, floor

    def targets(s, s_next, goal, done, floor) -> tuple[torch.Tensor, torch.Tensor]:  # y and the expectile weight
        with torch.no_grad(), torch.autocast(device.type, dtype=torch.bfloat16, enabled=bf16):
            # one target pass over the three batches (row by row the same numbers)
            z_goal, z_next, z_s = target(torch.cat([goal, s_next, s])).split(s.shape[0])
            y = -(1 - done) + cfg.gamma * (1 - done) * embedded_value(z_next, z_goal)
            y = torch.maximum(y, floor)
            return y, torch.where(y >= embedded_value(z_s, z_goal), cfg.expectile, 1 - cfg.expectile)

    # A worker thread draws the batches and runs the target pass, one job at a time in step order
    # (so the same draws and numbers as in turn): step k's target pass beside phi's forward on
    # the main thread, then step k+1's draw beside the backward. The target pass of step k+1 is
    # submitted after step k's Polyak update. torch ops release the GIL: the idle core works.
    t0, loss = time.perf_counter(), torch.zeros(())
    with ThreadPoolExecutor(1, thread_name_prefix="distance-targets") as pool:
        drawn = pool.submit(draw)
        for step in range(1, cfg.steps + 1):
            s, s_next, goal, done, floor = drawn.result()
            targeted = pool.submit(targets, s, s_next, goal, done, floor)
            if step < cfg.steps:
                drawn = pool.submit(draw)
            with torch.autocast(device.type, dtype=torch.bfloat16, enabled=bf16):
                v = value(phi, s, goal)
                y, weight = targeted.result()
                loss = (weight * (y - v).pow(2)).mean()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            with torch.no_grad():
                torch._foreach_lerp_(list(target.parameters()), list(phi.parameters()), cfg.tau)
            if progress is not None:
                progress(1)
            if probe is not None and probe_every and step % probe_every == 0:
                with torch.no_grad():
                    probe(step, phi)
    seconds = time.perf_counter() - t0
    phi.eval().requires_grad_(False)
    stats = {"embedding_seconds": seconds, "embedding_loss": float(loss.detach()),
             "embedding_distance_spearman": distance_spearman(phi, data, cfg.seed)}
    return EmbeddingFit(standardize(phi, feat), stats)


# ---------------------------------------------------------------- the stage's artifact
class EmbeddingError(ValueError):
    """A data/distance directory that is missing or corrupt (one line naming it)."""


def save_embedding(directory: str | Path, phi: FrameEmbedding | None, stats: dict) -> Path:
    """config.json (+ embedding.safetensors unless phi is None: "off"), atomically."""
    directory = Path(directory)
    config = {"format": FORMAT, "dim": 0, **stats}
    with atomic_dir(directory) as tmp:
        tmp.mkdir(parents=True, exist_ok=True)
        if phi is not None:
            first = phi.net[0]
            config.update(dim=phi.net[-1].out_features, feature_dim=first.in_features, width=first.out_features)
            save_file({k: v.detach().float().cpu().contiguous() for k, v in phi.state_dict().items()},
                      str(tmp / WEIGHTS), metadata={"format": FORMAT})
        (tmp / CONFIG).write_text(json.dumps(config, indent=2, sort_keys=True) + "\n")
    return directory


def load_embedding(directory: str | Path, device: torch.device | str = "cpu") -> FrameEmbedding | None:
    """The saved phi (eval mode, frozen) or None when the stage wrote "off"."""
    directory = Path(directory)
    path = directory / CONFIG
    try:
        config = json.loads(path.read_text())
        dim = int(config["dim"]) if config.get("format") == FORMAT else None
    except FileNotFoundError:
        raise EmbeddingError(f"{path}: not found (run the distance stage first)") from None
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError, ValueError) as exc:
        raise EmbeddingError(f"{path}: expected a {FORMAT} config with 'dim' ({exc})") from None
    if dim is None:
        raise EmbeddingError(f"{path}: format is {config.get('format')!r}, expected {FORMAT!r}")
    if dim == 0:
        return None
    try:
        phi = FrameEmbedding(int(config["feature_dim"]), int(config["width"]), dim)
        phi.load_state_dict(load_file(str(directory / WEIGHTS)), strict=True)
    except (SafetensorError, OSError, RuntimeError, KeyError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise EmbeddingError(f"{directory / WEIGHTS}: missing, corrupt or not the embedding in {CONFIG} ({first})") from None
    return phi.to(device).eval().requires_grad_(False)
