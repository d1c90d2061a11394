"""FQE cost per number of members: steps/s of the anchored fits fqe-select runs, side by side.

    python benchmarks/bench_fqe.py --members 8 16 --rounds 5

Run in a workspace whose pipeline has run (it reads the offline data and the checkpoints of
data/train/checkpoints/, as fqe-select does). Each round times `--steps` FQE updates (sampling
included) for every members count in turn, each from a fresh learner (`fqe.make_fqe`) on the
same seeded batches, with the first checkpoint's actor as the evaluated policy, on one thread
as the stage's workers; rounds alternate the order. Prints the median steps/s per members
count, the ratio to the first, and what one fqe-select would take at that rate
((anchor_steps + steps * checkpoints per process) / rate, processes = the usable cores).
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from machine import describe_machine  # noqa: E402

from minav_core import fqe  # noqa: E402
from minav_core.checkpoint_set import checkpoint_dirs  # noqa: E402
from minav_core.config import load_params  # noqa: E402
from minav_core.dataset import load_offline_data  # noqa: E402
from minav_core.workers import usable_cores  # noqa: E402


def steps_per_second(params, data, policy, members: int, steps: int) -> float:
    p = params.model_copy(update={"fqe": params.fqe.model_copy(update={"members": members})})
    learner = fqe.make_fqe(p, data.feature_dim, torch.device("cpu"))
    sample = fqe.fqe_sampler(data, p).sample
    learner.fit(policy, sample, 5, p.fqe.batch_size)  # warm-up: first-call allocations
    t0 = time.perf_counter()
    learner.fit(policy, sample, steps, p.fqe.batch_size)
    return steps / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--members", type=int, nargs="+", default=[8, 16])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--params", type=Path, default=Path("params.yaml"))
    args = ap.parse_args()

    torch.set_num_threads(1)
    params = load_params(args.params)
    data = load_offline_data(params)
    dirs = [d for _, d in checkpoint_dirs()]
    policy = fqe.load_checkpoints(dirs[:1], data, params)[0].act
    rates: dict[int, list[float]] = {m: [] for m in args.members}
    for r in range(args.rounds):
        order = args.members if r % 2 == 0 else args.members[::-1]
        for m in order:
            rates[m].append(steps_per_second(params, data, policy, m, args.steps))
        print(f"round {r + 1}: " + ", ".join(f"{m} members {rates[m][-1]:.1f} steps/s" for m in args.members), flush=True)

    cfg, processes = params.fqe, max(1, min(usable_cores(), len(dirs)))
    steps_per_process = cfg.anchor_steps + cfg.steps * math.ceil(len(dirs) / processes)
    first = statistics.median(rates[args.members[0]])
    print(f"\n{describe_machine()}; {len(dirs)} checkpoints, {processes} processes, batch {cfg.batch_size} per member\n")
    print("| members | steps/s (median of %d) | vs %d members | fqe-select fits (projected) |" % (args.rounds, args.members[0]))
    print("|---|---|---|---|")
    for m in args.members:
        med = statistics.median(rates[m])
        print(f"| {m} | {med:.1f} | {med / first:.2f}x | {steps_per_process / med:.0f} s |")


if __name__ == "__main__":
    main()
