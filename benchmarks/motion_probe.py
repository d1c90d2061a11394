"""Do the features see the robot's own motion? An inverse-dynamics probe, measured, not assumed.

    python benchmarks/motion_probe.py [--steps 3000] [--out benchmarks/results/motion.md] [--readme docs/studies.md]

Run from a repository root after `dvc repro` (data/traj with simulator shards, data/distance).
For each per-frame feature f, an MLP (two 512-wide layers, dropout 0.2, AdamW) learns the
recorded action a_t from (f_t, f_{t+1}) on the transitions of the first 80% of frames and is
scored on the rest: held-out R^2 per action dimension (1: the action is fully recoverable from
the two frames, 0: no better than its mean), the best of its checkpoints every 250 steps.
Features: the encoder's CLS token, mean patch token, patch grid pooled 2 x 2 and 4 x 4 (one
forward pass of the params.yaml encoder), the distance embedding of the CLS features (what
train reads), 32 x 32 grey pixels, and the true motion (pose increment in the robot's frame,
from the shards' poses: the ceiling, since the guard and walls stop some commands).

A policy that must turn toward a goal needs features in which one step's turn is visible.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch
import torch.nn.functional as F

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import describe_machine, replace_block  # noqa: E402

HELD_OUT = 0.2


def encoder_features(params, frames_of) -> dict[str, torch.Tensor]:
    """{name: [N, D]} for the encoder's CLS, mean, grid 2 and grid 4, and grey pixels."""
    from minav_core.encoders import load_encoder

    enc = load_encoder(params.encode)
    parts: dict[str, list[torch.Tensor]] = {k: [] for k in ("CLS", "mean patch", "grid 2x2", "grid 4x4", "pixels 32x32")}
    for frames in frames_of():
        for s in range(0, len(frames), enc.batch_size):
            batch = frames[s:s + enc.batch_size]
            out = enc.backbone_output(enc.preprocess(batch))
            patches = out.patches.float()
            if out.cls is not None:
                parts["CLS"].append(out.cls.float())
            parts["mean patch"].append(patches.mean((2, 3)))
            parts["grid 2x2"].append(F.adaptive_avg_pool2d(patches, 2).flatten(1))
            parts["grid 4x4"].append(F.adaptive_avg_pool2d(patches, 4).flatten(1))
            grey = torch.from_numpy(batch).float().mean(-1)[:, None] / 255
            parts["pixels 32x32"].append(F.adaptive_avg_pool2d(grey, 32).flatten(1))
    return {k: torch.cat(v) for k, v in parts.items() if v}


def true_motion(pose: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """[N, 3]: (forward, left, turn) from frame t to t+1 in the robot's frame at t (zero elsewhere)."""
    from minav_core.relabel import yaw_difference

    d = pose[t + 1] - pose[t]
    c, s = torch.cos(pose[t, 2]), torch.sin(pose[t, 2])
    out = torch.zeros(pose.shape[0], 3)
    out[t] = torch.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1],
                          yaw_difference(pose[t + 1, 2], pose[t, 2])], 1)
    return out


def probe(f: torch.Tensor, actions: torch.Tensor, train: torch.Tensor, test: torch.Tensor, steps: int,
          pair: bool, seed: int = 0) -> list[float]:
    """Held-out R^2 per action dimension of an MLP (f_t, f_{t+1}) -> a_t (f_t alone if not pair)."""
    torch.manual_seed(seed)
    f = (f - f[train].mean(0)) / f[train].std(0).clamp_min(1e-6)
    x = (lambda i: torch.cat([f[i], f[i + 1]], 1)) if pair else (lambda i: f[i])
    net = torch.nn.Sequential(torch.nn.Dropout(0.2), torch.nn.Linear(x(train[:1]).shape[1], 512), torch.nn.ReLU(),
                              torch.nn.Dropout(0.2), torch.nn.Linear(512, 512), torch.nn.ReLU(), torch.nn.Linear(512, 3))
    opt = torch.optim.AdamW(net.parameters(), 1e-3, weight_decay=0.05)
    var, best = actions[test].var(0), None
    for step in range(1, steps + 1):
        net.train()
        i = train[torch.randint(train.numel(), (256,))]
        loss = (net(x(i)) - actions[i]).pow(2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        if step % 250 == 0:
            net.eval()
            with torch.no_grad():
                r2 = 1 - (net(x(test)) - actions[test]).pow(2).mean(0) / var
            if best is None or r2.mean() > best.mean():
                best = r2
    return [float(v) for v in best]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--params", type=Path, default=Path("params.yaml"))
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/motion.md"))
    ap.add_argument("--readme", type=Path, default=None, help="also rewrite the motion block of this README")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)

    from minav_core import store
    from minav_core.config import load_params
    from minav_core.dataset import load_offline_data
    from minav_core.distance import embed_features, load_embedding
    from minav_core.relabel import transition_starts

    params = load_params(args.params)
    data = load_offline_data(params)
    if data.pose is None:
        raise SystemExit("motion_probe: the shards have no poses (simulator data needed for the true-motion ceiling)")
    shards = [Path("data/traj") / f"{name}.zarr" for name in params.shard_names()]
    feats = encoder_features(params, lambda: (store.open_trajectory_shard(p).frames[:] for p in shards))
    phi = load_embedding(Path("data/distance"))
    if phi is not None:
        feats["distance embedding (of the pipeline's features)"] = embed_features(phi, data.feat)
    t = transition_starts(data.ep_end)
    cut = int((1 - HELD_OUT) * data.n_frames)
    train, test = t[t < cut], t[t >= cut]
    rows = [(name, f.shape[1], probe(f, data.actions, train, test, args.steps, pair=True)) for name, f in feats.items()]
    rows.append(("true motion (pose increment: the ceiling)", 3,
                 probe(true_motion(data.pose.float(), t), data.actions, train, test, args.steps, pair=False)))

    lines = [f"Machine: {describe_machine()}. World `{params.world.name}`, encoder `{params.encode.model}`, "
             f"{data.n_frames} frames ({train.numel()} training / {test.numel()} held-out transitions), "
             f"{args.steps} probe steps.", "",
             "| features of frames t and t+1 | dim | held-out R^2: forward | sideways | turn |", "|---|---|---|---|---|"]
    lines += [f"| {name} | {dim} | " + " | ".join(f"{v:.2f}" for v in r2) + " |" for name, dim, r2 in rows]
    text = "\n".join(lines) + "\n"
    print(text)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    if args.readme:
        replace_block(args.readme, "motion", text)


if __name__ == "__main__":
    main()
