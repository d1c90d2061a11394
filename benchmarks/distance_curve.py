"""The distance embedding's quality against its training steps, for settings side by side.

Fits the embedding (minav_core/distance.py) on the workspace's data (data/emb, data/traj,
data/goals of the last `dvc repro`) once per setting of distance.lr and distance.tau, and
every --every steps measures its Spearman rank correlation against minus the true distance
(`distance_spearman`: 4,000 random frame pairs, poses measure, never train). Settings run in
parallel processes, one torch thread each (--processes), so a curve costs one fit's time.

    python benchmarks/distance_curve.py                                      # params.yaml's against lr 1e-3 / tau 0.02
    python benchmarks/distance_curve.py --settings 1e-3:0.02 1e-3:0.05 --steps 30000 --every 5000

Prints one row per probe (setting, step, Spearman, seconds) and the curves as a table.
"""

from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import describe_machine  # noqa: E402


def curve(params: str, lr: float, tau: float, steps: int, every: int) -> list[tuple[int, float, float]]:
    """[(step, Spearman, seconds since the start)] of one fit."""
    import torch

    from minav_core.config import load_params
    from minav_core.dataset import load_offline_data
    from minav_core.distance import distance_spearman, fit_embedding

    torch.set_num_threads(1)
    p = load_params(params)
    data = load_offline_data(p)
    cfg = p.distance.model_copy(update={"steps": steps, "lr": lr, "tau": tau})
    points, t0 = [], time.perf_counter()

    def probe(step: int, phi) -> None:
        points.append((step, distance_spearman(phi, data, cfg.seed), time.perf_counter() - t0))
        print(f"lr {lr:g} tau {tau:g}: step {step}: Spearman {points[-1][1]:.4f} ({points[-1][2]:.0f} s)", flush=True)

    fit_embedding(data, cfg, p.train, probe=probe, probe_every=every)
    return points


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--settings", nargs="+", default=None,
                    help="lr:tau pairs (default: params.yaml's and lr 1e-3 / tau 0.02)")
    ap.add_argument("--steps", type=int, default=40000)
    ap.add_argument("--every", type=int, default=5000)
    ap.add_argument("--processes", type=int, default=2)
    args = ap.parse_args()
    if args.settings is None:
        from minav_core.config import load_params

        d = load_params(args.params).distance
        args.settings = [f"{d.lr}:{d.tau}", "1e-3:0.02"]
    try:
        settings = [tuple(float(x) for x in s.split(":")) for s in args.settings]
        assert all(len(s) == 2 for s in settings)
    except (ValueError, AssertionError):
        raise SystemExit(f"--settings: expected lr:tau pairs such as 1e-3:0.02, got {' '.join(args.settings)}") from None
    with ProcessPoolExecutor(max(1, min(args.processes, len(settings)))) as pool:
        futures = [pool.submit(curve, args.params, lr, tau, args.steps, args.every) for lr, tau in settings]
        curves = [f.result() for f in futures]
    print(describe_machine())
    print("| step | " + " | ".join(f"lr {lr:g}, tau {tau:g}" for lr, tau in settings) + " |")
    print("|---" * (len(settings) + 1) + "|")
    for i, (step, _, _) in enumerate(curves[0]):
        print(f"| {step} | " + " | ".join(f"{c[i][1]:.3f}" for c in curves) + " |")


if __name__ == "__main__":
    main()
