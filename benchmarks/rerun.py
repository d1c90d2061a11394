"""The shipped artifact's evaluation re-run with one setting changed (waypoints.py, choice_rules.py):
the task sets to run it on, and one measured table row per run."""

from __future__ import annotations

import time
from typing import Iterator


def task_sets(params, seeds: list[int] | None) -> Iterator[tuple[int, object, object]]:
    """(evaluate.seed, the params with it, their Evaluator) for each task set (default: params.yaml's)."""
    from minav_core.evaluate import Evaluator

    for seed in seeds or [params.evaluate.seed]:
        run = params.model_copy(update={"evaluate": params.evaluate.model_copy(update={"seed": seed})})
        yield seed, run, Evaluator(run)


def measured_row(evaluator, run, runtime, cells: list[str]) -> str:
    """Evaluate `runtime` on the evaluator's episodes: a row `| cells | SR / STL | SPL | episodes | seconds |`."""
    from minav_core.evaluate import checkpoint_policy, summarize

    policy = checkpoint_policy(runtime, odometer=(run.map.odometry_noise, run.map.seed))
    t0 = time.perf_counter()
    s = summarize(evaluator.run(policy, evaluator.goals_proxy()).episodes)
    row = (f"| {' | '.join(cells)} | {s['success_rate']:.1%} / {s['stl']:.1%} | {s['spl']:.1%} | "
           f"{s['episodes']} | {time.perf_counter() - t0:.0f} |")
    print(row, flush=True)
    return row
