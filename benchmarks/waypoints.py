"""How far ahead should a map-mode policy's waypoint lie? The shipped artifact, re-run with other
`map.lookahead` (and `map.link`) settings on the evaluation's episodes.

    python benchmarks/waypoints.py [--policy data/select/policy] [--lookahead 0 1 1.5 2]
        [--link 0.3] [--eval-seeds 1000 2000] [--out benchmarks/results/waypoints.md] [--readme docs/studies.md]

Run from a repository root after `dvc repro` in map mode (data/ with the shards, the goals and
the selected artifact); params.yaml gives the world and the episodes, exactly as the evaluate
stage runs them (lookahead 0, the goal itself, is the artifact without waypoints). Each extra
`--eval-seeds` value draws another task set (`evaluate.seed`), so a setting chosen on one set
is checked on another.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import describe_machine, publish  # noqa: E402
from rerun import measured_row, task_sets  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--params", type=Path, default=Path("params.yaml"))
    ap.add_argument("--policy", type=Path, default=Path("data/select/policy"))
    ap.add_argument("--lookahead", type=float, nargs="+", default=[0.0, 1.0, 1.5, 2.0])
    ap.add_argument("--link", type=float, nargs="+", default=[0.3])
    ap.add_argument("--eval-seeds", type=int, nargs="+", default=None,
                    help="evaluate.seed of each task set (default params.yaml's)")
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/waypoints.md"))
    ap.add_argument("--readme", type=Path, default=None, help="also rewrite the waypoints block of this README")
    args = ap.parse_args()
    torch.set_num_threads(1)

    from minav_core.config import load_params

    params = load_params(args.params)
    rows = []
    for seed, run, evaluator in task_sets(params, args.eval_seeds):
        for link in args.link:
            for lookahead in args.lookahead:
                runtime = evaluator.runtime(args.policy)
                runtime.meta["localizer"] = {**runtime.meta["localizer"], "lookahead": lookahead, "link": link}
                rows.append(measured_row(evaluator, run, runtime, [str(seed), f"{lookahead:g}", f"{link:g}"]))
    lines = ["# Waypoints on the map (benchmarks/waypoints.py)", "",
             f"Machine: {describe_machine()}. World `{params.world.name}`, artifact `{args.policy}`.", "",
             "| evaluate.seed | lookahead m | link m | SR / STL | SPL | episodes | seconds |",
             "|---|---|---|---|---|---|---|", *rows, ""]
    publish(lines, args.out, args.readme, "waypoints")


if __name__ == "__main__":
    main()
