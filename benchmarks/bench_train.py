"""Training speed: our TD3+BC against d3rlpy's TD3PlusBC and against the matmul roofline.

Everything is measured side by side in one run, interleaved over rounds (best round kept,
which filters out other processes on a shared CPU):

- ours: full training steps (hindsight sampling + update) on synthetic shards written and
  read through minav_core.store / load_offline_data, fp32 and bf16 autocast;
- d3rlpy: `TD3PlusBC.update` with the same network sizes (3 x 512 MLPs by default), batch,
  n_critics=2 and actor interval 2, fed OUR sampled batches (obs = [state stack, goal]) as
  TransitionMiniBatch, so its own replay-buffer sampling is not even counted (fp32: d3rlpy
  has no CPU autocast);
- roofline: matmul FLOPs of one of our steps (torch.utils.flop_counter, averaged over the
  actor period) divided by the step time, as a fraction of the peak matmul throughput
  measured in the same round (a square GEMM at that precision).

    python benchmarks/bench_train.py                      # 3x512, batch 1024, D=384, LayerNorm off and on
    python benchmarks/bench_train.py --dim 192 --rounds 5

d3rlpy is a benchmark-only extra: `pip install d3rlpy "torch==2.13.0"` (pyproject extra
`bench`). Without it the d3rlpy column says why and the roofline part still runs.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
import yaml

from minav_core import store
from minav_core.config import load_params
from minav_core.dataset import load_offline_data
from minav_core.relabel import HindsightSampler
from minav_core.td3bc import TD3BC, bf16_supported


def write_synthetic(root: Path, frames: int, dim: int, episode: int, seed: int = 0) -> Path:
    """Shards of smooth random walks on the unit sphere (frames 1x1 px: training never reads them)."""
    rng = np.random.default_rng(seed)
    n_ep = frames // episode
    steps = rng.normal(size=(n_ep, episode, dim)).astype(np.float32) * 0.05
    emb = rng.normal(size=(n_ep, 1, dim)).astype(np.float32) + np.cumsum(steps, axis=1)
    emb = (emb / np.linalg.norm(emb, axis=-1, keepdims=True)).reshape(-1, dim)
    n = emb.shape[0]
    actions = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
    ends = np.arange(1, n_ep + 1) * episode
    store.write_trajectory_shard(root / "data/traj/b0.zarr", np.zeros((n, 1, 1, 3), np.uint8), actions, ends, None, {})
    store.write_embedding_shard(root / "data/emb/b0.zarr", emb, np.ones(n, np.float32), {"id": "synthetic"})
    (root / "data/goals").mkdir(parents=True, exist_ok=True)
    np.savez(root / "data/goals/goals.npz", goal_index=np.arange(n), center=np.zeros(dim, np.float32))
    (root / "data/goals/stats.json").write_text(json.dumps({"reward_threshold": 0.9, "success_threshold": 0.85}))
    params = root / "params.yaml"
    params.write_text(yaml.safe_dump({"collect": {"shards": [{"name": "b0", "seed": 0, "minutes": 1}]}}))
    return params


def synthetic_data(frames: int, dim: int, episode: int = 300):
    """write_synthetic's shards read into memory (params, OfflineData); the files are removed."""
    with tempfile.TemporaryDirectory(prefix="bench_synthetic_") as tmp:
        params = load_params(write_synthetic(Path(tmp), frames, dim, episode=episode))
        return params, load_offline_data(params, tmp)


def peak_matmul(dtype: torch.dtype, n: int = 2048, reps: int = 6) -> float:
    a, b = torch.randn(n, n, dtype=dtype), torch.randn(n, n, dtype=dtype)
    a @ b
    t = time.perf_counter()
    for _ in range(reps):
        a @ b
    return 2 * n**3 * reps / (time.perf_counter() - t)


def step_flops(trainer: TD3BC, sample, period: int) -> float:
    from torch.utils.flop_counter import FlopCounterMode

    counter = FlopCounterMode(display=False)
    with counter:
        for _ in range(period):
            trainer.update(sample(trainer.cfg.batch_size))
    return counter.get_total_flops() / period


def time_ours(trainer: TD3BC, sample, steps: int) -> float:
    for _ in range(2):
        trainer.update(sample(trainer.cfg.batch_size))
    t = time.perf_counter()
    for _ in range(steps):
        out = trainer.update(sample(trainer.cfg.batch_size))
    float(out["critic_loss"])  # one sync at the end (a no-op on CPU)
    return steps / (time.perf_counter() - t)


def make_d3rlpy(obs_dim: int, hidden: int, layers: int, batch: int, layer_norm: bool):
    import d3rlpy
    from d3rlpy.models.encoders import VectorEncoderFactory

    enc = VectorEncoderFactory(hidden_units=[hidden] * layers, use_layer_norm=layer_norm)
    algo = d3rlpy.algos.TD3PlusBCConfig(batch_size=batch, actor_encoder_factory=enc, critic_encoder_factory=enc,
                                        n_critics=2, update_actor_interval=2).create(device="cpu:0")
    algo.create_impl((obs_dim,), 3)
    return algo


def d3rlpy_batches(sample, batch: int, k: int) -> list:
    from d3rlpy.dataset import TransitionMiniBatch

    out = []
    for _ in range(k):
        b = sample(batch)
        col = lambda t: t.numpy().reshape(-1, 1).astype(np.float32)  # noqa: E731
        out.append(TransitionMiniBatch(observations=b.obs.numpy(), actions=b.action.numpy(), rewards=col(b.reward),
                                       next_observations=b.next_obs.numpy(), next_actions=b.action.numpy(),
                                       terminals=col(b.done), intervals=np.ones((batch, 1), np.float32), transitions=[]))
    return out


def time_d3rlpy(algo, batches: list, steps: int) -> float:
    for b in batches[:2]:
        algo.update(b)
    t = time.perf_counter()
    for i in range(steps):
        algo.update(batches[i % len(batches)])
    return steps / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dim", type=int, default=384, help="per-frame feature dimension D")
    ap.add_argument("--frames", type=int, default=12_000)
    ap.add_argument("--hidden", type=int, default=512)
    ap.add_argument("--layers", type=int, default=3)
    ap.add_argument("--batch", type=int, default=1024)
    ap.add_argument("--steps", type=int, default=8, help="timed steps per measurement")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--layer-norm", choices=["off", "on", "both"], default="both")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    params, data = synthetic_data(args.frames, args.dim)
    precisions = ["fp32"] + (["bf16"] if bf16_supported(torch.device("cpu")) else [])
    norms = {"off": [False], "on": [True], "both": [False, True]}[args.layer_norm]

    try:
        import d3rlpy  # noqa: F401
        d3_error = None
    except Exception as exc:  # not installed, or incompatible with this torch
        d3_error = f"{type(exc).__name__}: {exc}"

    runs, best, peaks, flops = {}, {}, {}, {}
    for ln in norms:
        for prec in precisions:
            cfg = params.train.model_copy(update=dict(hidden=args.hidden, layers=args.layers, batch_size=args.batch,
                                                      layer_norm=ln, precision=prec, projector=0))
            trainer = TD3BC(cfg, data.feature_dim)
            sampler = HindsightSampler(data, cfg)
            runs[("ours", ln, prec)] = (time_ours, trainer, sampler.sample)
            flops[(ln, prec)] = step_flops(trainer, sampler.sample, cfg.policy_freq)
        if d3_error is None:
            try:
                algo = make_d3rlpy((cfg.history + 1) * data.feature_dim, args.hidden, args.layers, args.batch, ln)
                runs[("d3rlpy", ln, "fp32")] = (time_d3rlpy, algo, d3rlpy_batches(sampler.sample, args.batch, 4))
            except Exception as exc:
                d3_error = f"{type(exc).__name__}: {exc}"

    dtypes = {"fp32": torch.float32, "bf16": torch.bfloat16}
    for r in range(args.rounds):
        for key, (fn, obj, feed) in runs.items():
            for prec in precisions:  # the peak is sampled next to every measurement (max kept)
                peaks[prec] = max(peaks.get(prec, 0.0), peak_matmul(dtypes[prec]))
            best[key] = max(best.get(key, 0.0), fn(obj, feed, args.steps))
        print(f"round {r + 1}/{args.rounds}: " + ", ".join(f"{k[0]}/{'LN' if k[1] else 'noLN'}/{k[2]} {v:.2f}"
                                                             for k, v in best.items()), flush=True)

    print(f"\nTD3+BC training steps/s, {args.layers}x{args.hidden} MLPs, batch {args.batch}, D={args.dim}, "
          f"history {params.train.history}, {args.threads} thread(s), best of {args.rounds} rounds x {args.steps} steps")
    print(f"peak matmul ({2048}^3 GEMM): " + ", ".join(f"{p} {v / 1e9:.0f} GFLOP/s" for p, v in peaks.items()))
    if d3_error:
        print(f"d3rlpy: not measured ({d3_error})")
    header = (f"{'LayerNorm':>9} {'prec':>5} {'ours st/s':>10} {'d3rlpy st/s':>12} {'ours/d3rlpy':>12} "
              f"{'GFLOP/step':>11} {'GFLOP/s':>8} {'roofline':>9}")
    print(header)
    results = []
    for ln in norms:
        d3 = best.get(("d3rlpy", ln, "fp32"))
        for prec in precisions:
            ours = best[("ours", ln, prec)]
            fl = flops[(ln, prec)]
            frac = fl * ours / peaks[prec]
            d3s = f"{d3:12.2f}" if d3 else f"{'-':>12}"
            ratio = f"{ours / d3:12.2f}" if d3 else f"{'-':>12}"
            print(f"{'on' if ln else 'off':>9} {prec:>5} {ours:10.2f} {d3s} {ratio} {fl / 1e9:11.2f} "
                  f"{fl * ours / 1e9:8.0f} {frac:9.0%}")
            results.append({"layer_norm": ln, "precision": prec, "ours_steps_per_s": ours, "d3rlpy_fp32_steps_per_s": d3,
                            "ratio_vs_d3rlpy_fp32": ours / d3 if d3 else None, "gflop_per_step": fl / 1e9,
                            "peak_gflops": peaks[prec] / 1e9, "roofline_fraction": frac})
    print(json.dumps({"args": vars(args), "results": results}))


if __name__ == "__main__":
    main()
