"""How should the critic's choice break near-ties? The shipped artifact, re-run with other
tie-breaks (`train.choice_tie_steps`, `train.choice_tie_break`) on the evaluation's episodes.

    python benchmarks/choice_rules.py [--policy data/select/policy] [--ties 0 0.5 1 2]
        [--breaks forward toward_goal] [--eval-seeds 1000 2000] [--out benchmarks/results/choice_rules.md]

Run from a repository root after `dvc repro` (data/ with the shards, the goals and the selected
artifact); params.yaml gives the world and the episodes, exactly as the evaluate stage runs
them. A tie of k steps takes as equal the candidates whose value is at least gamma^k times the
best (`choice.CriticChoice`); 0 is the plain argmax, whatever the break. toward_goal needs a
pose-state artifact (map or state mode). Each `--eval-seeds` value is another task set.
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
    ap.add_argument("--ties", type=float, nargs="+", default=[0.0, 0.5, 1.0, 2.0], help="tie tolerances in steps")
    ap.add_argument("--breaks", nargs="+", default=["forward", "toward_goal"], choices=["forward", "toward_goal"])
    ap.add_argument("--eval-seeds", type=int, nargs="+", default=None,
                    help="evaluate.seed of each task set (default params.yaml's)")
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/choice_rules.md"))
    args = ap.parse_args()
    torch.set_num_threads(1)

    from minav_core.config import load_params

    params = load_params(args.params)
    rules = [(0.0, "argmax")] + [(k, b) for k in args.ties if k > 0 for b in args.breaks]
    rows = []
    for seed, run, evaluator in task_sets(params, args.eval_seeds):
        for steps, rule in rules:
            runtime = evaluator.runtime(args.policy)
            runtime.policy.tie = 1 - run.train.gamma ** steps
            runtime.policy.goal_speeds = (run.robot.vx_max, run.robot.vy_max) if rule == "toward_goal" else None
            rows.append(measured_row(evaluator, run, runtime, [str(seed), rule, f"{steps:g}"]))
    lines = ["# The critic's choice: tie-breaks (benchmarks/choice_rules.py)", "",
             f"Machine: {describe_machine()}. World `{params.world.name}`, artifact `{args.policy}`.", "",
             "| evaluate.seed | tie-break | tie (steps) | SR / STL | SPL | episodes | seconds |",
             "|---|---|---|---|---|---|---|", *rows, ""]
    publish(lines, args.out, None, "choice-rules")


if __name__ == "__main__":
    main()
