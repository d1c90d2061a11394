"""FQE cost per setting (members x batch): steps/s of the anchored fits fqe-select runs, side by side.

    python benchmarks/bench_fqe.py --settings 16x128 8x64 --rounds 5

Run in a workspace whose pipeline has run (it reads the offline data and the checkpoints of
data/train/checkpoints/, as fqe-select does). Each round times `--steps` FQE updates (sampling
included) for every setting (members x batch per member) in turn, each from a fresh learner (`fqe.make_fqe`) on the
same seeded batches, with the first checkpoint's actor as the evaluated policy, on one thread
as the stage's workers; rounds alternate the order. Prints the median steps/s per setting,
the ratio to the first, and what one fqe-select would take at that rate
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


def setting(text: str) -> tuple[int, int]:
    """'16x128' -> (members, batch per member)."""
    try:
        members, batch = (int(v) for v in text.split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected MEMBERSxBATCH such as 16x128, got {text!r}") from None
    return members, batch


def steps_per_second(params, data, policy, members: int, batch: int, steps: int) -> float:
    p = params.model_copy(update={"fqe": params.fqe.model_copy(update={"members": members, "batch_size": batch})})
    learner = fqe.make_fqe(p, data.feature_dim, torch.device("cpu"))
    sample = fqe.fqe_sampler(data, p).sample
    learner.fit(policy, sample, 5, p.fqe.batch_size)  # warm-up: first-call allocations
    t0 = time.perf_counter()
    learner.fit(policy, sample, steps, p.fqe.batch_size)
    return steps / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--settings", type=setting, nargs="+", default=[(16, 128), (8, 64)])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--params", type=Path, default=Path("params.yaml"))
    args = ap.parse_args()

    torch.set_num_threads(1)
    params = load_params(args.params)
    data = load_offline_data(params)
    dirs = [d for _, d in checkpoint_dirs()]
    policy = fqe.load_checkpoints(dirs[:1], data, params)[0].act
    rates: dict[tuple[int, int], list[float]] = {s: [] for s in args.settings}
    for r in range(args.rounds):
        for m, b in args.settings if r % 2 == 0 else args.settings[::-1]:
            rates[m, b].append(steps_per_second(params, data, policy, m, b, args.steps))
        print(f"round {r + 1}: " + ", ".join(f"{m}x{b} {rates[m, b][-1]:.1f} steps/s" for m, b in args.settings), flush=True)

    cfg, processes = params.fqe, max(1, min(usable_cores(), len(dirs)))
    steps_per_process = cfg.anchor_steps + cfg.steps * math.ceil(len(dirs) / processes)
    first = statistics.median(rates[args.settings[0]])
    print(f"\n{describe_machine()}; {len(dirs)} checkpoints, {processes} processes\n")
    base = "%dx%d" % args.settings[0]
    print(f"| members x batch | steps/s (median of {args.rounds}) | vs {base} | fqe-select fits (projected) |")
    print("|---|---|---|---|")
    for m, b in args.settings:
        med = statistics.median(rates[m, b])
        print(f"| {m}x{b} | {med:.1f} | {med / first:.2f}x | {steps_per_process / med:.0f} s |")


if __name__ == "__main__":
    main()
