"""Training steps/s with the next batch sampled ahead on a thread (`td3bc.train_loop`) against
sampling and updating in turn, side by side, on one torch thread.

Synthetic shards at the default training sizes (192-d encoder features for the reward, seen by
the networks through a fixed 32-d projection as the distance embedding's, 4-frame stacks, 4-step
rewards, 3 x 256 MLPs, batch 256); rounds alternate the two loops from the same seed, and the script prints
each loop's median steps/s, their ratio, and whether both trained the same weights:

    python benchmarks/bench_sample_ahead.py                 # 5 rounds of 300 steps
    python benchmarks/bench_sample_ahead.py --beside        # with a busy process on the other core
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import statistics
import sys
import time
from pathlib import Path

import torch

from minav_core.relabel import HindsightSampler
from minav_core.td3bc import TD3BC, train_loop

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_train import synthetic_data  # noqa: E402
from machine import describe_machine  # noqa: E402


def in_turn(trainer: TD3BC, sample, steps: int) -> None:
    for _ in range(steps):
        trainer.update(sample(trainer.cfg.batch_size))


def sampled_ahead(trainer: TD3BC, sample, steps: int) -> None:
    train_loop(trainer, sample, steps, save_every=10**9, log_every=10**9)


def timed(loop, data, obs_feat, cfg, steps: int) -> tuple[float, torch.Tensor]:
    torch.manual_seed(cfg.seed)
    trainer, sampler = TD3BC(cfg, obs_feat.shape[1]), HindsightSampler(data, cfg, obs_feat=obs_feat)
    t0 = time.perf_counter()
    loop(trainer, sampler.sample, steps)
    rate = steps / (time.perf_counter() - t0)
    return rate, torch.cat([v.flatten() for v in trainer.actor.state_dict().values()])


def busy(ready, stop) -> None:  # one core's worth of torch work, as a second experiment worker would be
    torch.set_num_threads(1)
    a = torch.randn(256, 256)
    ready.set()
    while not stop.is_set():
        a = torch.tanh(a @ a)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dim", type=int, default=192, help="per-frame encoder feature size (the reward's)")
    ap.add_argument("--obs-dim", type=int, default=32, help="per-frame size the networks see (the distance embedding's)")
    ap.add_argument("--frames", type=int, default=7200)
    ap.add_argument("--steps", type=int, default=300, help="timed steps per measurement")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--beside", action="store_true", help="keep the other core busy while timing")
    args = ap.parse_args()
    torch.set_num_threads(1)
    params, data = synthetic_data(args.frames, args.dim)
    cfg = params.train.model_copy(update={"precision": "fp32"})
    obs_feat = data.feat.float() @ torch.randn(args.dim, args.obs_dim, generator=torch.Generator().manual_seed(0))
    ctx = mp.get_context("spawn")
    ready, stop = ctx.Event(), ctx.Event()
    worker = ctx.Process(target=busy, args=(ready, stop), daemon=True) if args.beside else None
    if worker:
        worker.start()
        ready.wait()
    loops = {"in turn": in_turn, "sampled ahead": sampled_ahead}
    rates: dict[str, list[float]] = {name: [] for name in loops}
    weights = {}
    try:
        for _ in range(args.rounds):
            for name, loop in loops.items():
                rate, weights[name] = timed(loop, data, obs_feat, cfg, args.steps)
                rates[name].append(rate)
    finally:
        stop.set()
        if worker:
            worker.join()
    print(describe_machine(), f"D={args.dim} -> {args.obs_dim}, history {cfg.history}, {cfg.layers}x{cfg.hidden}, "
          f"batch {cfg.batch_size}, "
          f"1 thread, {args.rounds} rounds of {args.steps} steps" + (", the other core busy" if args.beside else ""))
    medians = {name: statistics.median(v) for name, v in rates.items()}
    for name, m in medians.items():
        print(f"{name}: median {m:.1f} steps/s (rounds: {', '.join(f'{r:.1f}' for r in rates[name])})")
    print(f"sampled ahead / in turn: {medians['sampled ahead'] / medians['in turn']:.2f}x; "
          f"the same weights: {torch.equal(weights['in turn'], weights['sampled ahead'])}")


if __name__ == "__main__":
    main()
