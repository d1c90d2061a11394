"""Distance-embedding speed: fit_embedding steps/s in fp32 and bf16 autocast, side by side.

Rounds interleave the two precisions on the same synthetic data (unit-norm random features in
300-frame episodes, the default sizes), and the script prints each precision's median over the
rounds and the ratio of the medians:

    python benchmarks/bench_distance.py                  # 192-d, 7,200 frames, 5 rounds of 300 steps
    python benchmarks/bench_distance.py --dim 384 --rounds 3
    python benchmarks/bench_distance.py --widths 512 256 --precisions fp32   # MLP widths side by side
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import torch

from minav_core.config import DistanceConfig, TrainConfig
from minav_core.dataset import OfflineData, episode_bounds
from minav_core.distance import fit_embedding
from minav_core.td3bc import bf16_native, bf16_supported, resolve_bf16

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import describe_machine  # noqa: E402


def synthetic(frames: int, dim: int, episode: int) -> OfflineData:
    gen = torch.Generator().manual_seed(0)
    feat = torch.nn.functional.normalize(torch.randn(frames, dim, generator=gen), dim=1)
    start, end = episode_bounds(torch.arange(episode, frames + 1, episode).numpy())
    return OfflineData(feat=feat, actions=torch.zeros(frames, 3), ep_start=torch.from_numpy(start),
                       ep_end=torch.from_numpy(end), track_end=torch.from_numpy(end), goal_index=torch.arange(frames), pose=None,
                       reward_threshold=0.9, success_threshold=0.9)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dim", type=int, default=192, help="per-frame feature dimension D")
    ap.add_argument("--frames", type=int, default=7200)
    ap.add_argument("--steps", type=int, default=300, help="timed steps per measurement")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--widths", type=int, nargs="+", default=[DistanceConfig().width], help="MLP widths to compare")
    ap.add_argument("--precisions", nargs="+", choices=["fp32", "bf16"], default=["fp32", "bf16"])
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    data = synthetic(args.frames, args.dim, 300)
    cfg = DistanceConfig(steps=args.steps)
    precisions = [p for p in args.precisions if p == "fp32" or bf16_supported(torch.device("cpu"))]
    runs = [(p, w) for w in args.widths for p in precisions]
    rates: dict[tuple[str, int], list[float]] = {r: [] for r in runs}
    for _ in range(args.rounds):
        for precision, width in runs:
            train = TrainConfig(mode="image", reward="similarity", precision=precision)  # the distance stage's: image mode
            t0 = time.perf_counter()
            fit_embedding(data, cfg.model_copy(update={"width": width}), train)
            rates[precision, width].append(args.steps / (time.perf_counter() - t0))
    print(describe_machine(), f"D={args.dim}, {args.frames} frames, batch {cfg.batch_size}, "
          f"k={cfg.dim}, {args.threads} thread(s), {args.rounds} rounds of {args.steps} steps")
    medians = {r: statistics.median(v) for r, v in rates.items()}
    for (p, w), m in medians.items():
        print(f"{p} width {w}: median {m:.1f} steps/s (rounds: {', '.join(f'{r:.1f}' for r in rates[p, w])})")
    for w in args.widths:
        if ("bf16", w) in medians and ("fp32", w) in medians:
            print(f"width {w}: bf16 / fp32 {medians['bf16', w] / medians['fp32', w]:.2f}x")
    for p in precisions:
        for w in args.widths[1:]:
            print(f"{p}: width {w} / width {args.widths[0]} {medians[p, w] / medians[p, args.widths[0]]:.2f}x steps/s")
    cpu = torch.device("cpu")
    print(f"bf16 units on this CPU: {'yes' if bf16_native(cpu) else 'no (bf16 is emulated)'}; "
          f"precision auto takes {'bf16' if resolve_bf16('auto', cpu) else 'fp32'}")


if __name__ == "__main__":
    main()
