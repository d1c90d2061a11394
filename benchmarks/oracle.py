"""The ceiling of the evaluation's tasks: a privileged path follower on the true map and pose.

    python benchmarks/oracle.py [--worlds simple standard complex medium] [--compare plots/eval_episodes.csv ...]
                                [--out benchmarks/results/oracle.md] [--readme docs/studies.md]

Runs `minav_core.expert.PathFollower` through the evaluator (`minav_core.evaluate`) on
the episodes each world's `dvc repro` would evaluate (params.yaml with only world.name
changed): the same tasks, 2 Hz control, smoothing, collision guard, time limit and success
test as the learned policies. It reads the true pose and the map, so it measures what the
tasks and the robot allow, never the method. The similarity proxy is not scored here (it
needs a run's encoder and thresholds): a constant proxy that never fires stands in for it,
and only the ground-truth columns are reported.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import describe_machine, publish  # noqa: E402


EPISODE_COLUMNS = ["policy", "start_x", "start_y", "goal_x", "goal_y", "shortest_m", "ref_time_s", "success", "time_s"]


def read_episodes(path: Path) -> pd.DataFrame:
    """An evaluate stage's episodes CSV, or a one-line exit naming the file."""
    try:
        runs = pd.read_csv(path)
    except (OSError, ValueError) as e:
        raise SystemExit(f"{path}: not an evaluation CSV of the evaluate stage ({e})")
    missing = [c for c in EPISODE_COLUMNS if c not in runs.columns]
    if missing:
        raise SystemExit(f"{path}: not an evaluation CSV of the evaluate stage (no column {', '.join(missing)})")
    return runs


def against_expert(path: Path, runs: pd.DataFrame, expert: pd.DataFrame) -> list[str]:
    """Rows of STL with the expert's own time as T* (the paper's T* is an expert's time, not a
    shortest path at full speed) for every policy of an evaluation CSV on the same tasks."""
    from minav_core import navmetrics

    keys = ["start_x", "start_y", "goal_x", "goal_y"]
    ref = np.where(expert["success"], expert["time_s"], expert["ref_time_s"])  # T* where the expert failed
    rows = []
    for name, df in runs.groupby("policy", sort=False):
        n = len(df)
        if n > len(expert) or not np.allclose(df[keys].to_numpy(), expert[keys].to_numpy()[:n]):
            raise SystemExit(f"{path}: policy {name}'s episodes are not the first {n} tasks of this "
                             f"world's evaluation (rerun the evaluate stage on these params)")
        s, t = df["success"].to_numpy(), df["time_s"].to_numpy()
        rows.append(f"| {name} | {navmetrics.success_rate(s):.1%} | {navmetrics.stl(s, t, df['ref_time_s']):.1%} | "
                    f"{navmetrics.stl(s, t, ref[:n]):.1%} | {n} | {by_distance(df)} |")
    return rows


DISTANCE_BINS = [0.0, 2.0, 4.0, 6.0, np.inf]  # metres of shortest path from start to goal


def bands_label() -> str:
    edges = [f"{a:g}" for a in DISTANCE_BINS[:-1]]
    return " / ".join(f"{a}-{b} m" for a, b in zip(edges, edges[1:])) + f" / over {edges[-1]} m"


def by_distance(df: pd.DataFrame) -> str:
    """Success rate per band of start-to-goal shortest path, with the band's episode count."""
    bands = pd.cut(df["shortest_m"], DISTANCE_BINS, right=False)
    return " / ".join(f"{g.mean():.0%} ({len(g)})" if len(g) else "-"
                      for _, g in df["success"].groupby(bands, observed=False))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--params", type=Path, default=Path("params.yaml"))
    ap.add_argument("--worlds", nargs="+", default=["simple", "standard", "complex", "medium"])
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/oracle.md"))
    ap.add_argument("--readme", type=Path, default=None, help="also rewrite the oracle block of this README")
    ap.add_argument("--compare", type=Path, nargs="+", default=[],
                    help="evaluate stages' episodes (plots/eval_episodes.csv) in params.yaml's world: "
                         "their STL against the expert's times too, one table each")
    args = ap.parse_args()
    torch.set_num_threads(1)

    from minav_core.config import load_params
    from minav_core.evaluate import EvalPolicy, Evaluator, Proxy, summarize
    from minav_core.expert import PathFollower

    base = load_params(args.params)
    if args.compare and base.world.name not in args.worlds:
        raise SystemExit(f"--compare needs params.yaml's world ({base.world.name}) among --worlds")
    compare = {path: read_episodes(path) for path in args.compare}  # before the long runs: fail fast
    never = Proxy(lambda frames, poses: torch.zeros(len(frames), 1), float("inf"), 1)
    rows, own = [], None
    for name in args.worlds:
        params = base.model_copy(update={"world": base.world.model_copy(update={"name": name})})
        evaluator = Evaluator(params)
        expert = PathFollower(evaluator.world, params.robot)
        policy = EvalPolicy("path follower", lambda stack, goal: expert.act(stack[:, -1].numpy(), goal.numpy()),
                            lambda frames, poses: torch.from_numpy(np.asarray(poses, np.float64)), 1)
        t0 = time.perf_counter()
        df = evaluator.run(policy, never).episodes
        own = df if name == base.world.name else own
        s = summarize(df)
        limit = params.evaluate.max_steps / params.robot.control_hz
        fail = df.loc[~df["success"], "final_distance_m"]
        rows.append(f"| `{name}` | {s['success_rate']:.1%} / {s['stl']:.1%} | {s['episodes']} | "
                    f"{s['mean_shortest_m']:.1f} m | {(df['ref_time_s'] > limit).mean():.1%} | "
                    f"{s['mean_time_s']:.1f} s | {df.loc[df['success'], 'time_s'].div(df['ref_time_s']).median():.2f} | "
                    f"{f'{fail.median():.2f} m' if len(fail) else 'none failed'} | "
                    f"{time.perf_counter() - t0:.0f} s |")
        print(rows[-1], flush=True)
    lines = [
        "# The tasks' ceiling: a path follower on the true map and pose (benchmarks/oracle.py)", "",
        f"Machine: {describe_machine()}. Tasks of each world's evaluation (evaluate.goals {base.evaluate.goals} x "
        f"starts {base.evaluate.starts}, seed {base.evaluate.seed}, at least {base.evaluate.min_start_distance:g} m "
        f"of shortest path), success within {base.evaluate.success_distance:g} m and "
        f"{base.evaluate.success_heading_deg:g} deg in {base.evaluate.max_steps} steps at "
        f"{base.robot.control_hz:g} Hz; T* = shortest path / vx_max ({base.robot.vx_max:g} m/s).", "",
        "| world | SR / STL | episodes | mean shortest path | tasks with T* over the time limit | "
        "mean time of successes | median time / T* of successes | median final distance of failures | wall |",
        "|---|---|---|---|---|---|---|---|---|",
        *rows, ""]
    for path, runs in compare.items():
        lines += [f"`{path}` (world `{base.world.name}`) with T* the expert's time on each task "
                  f"(where it failed, the shortest path at full speed):", "",
                  "| policy | SR | STL (T* shortest path at full speed) | STL (T* the expert's time) | episodes | "
                  f"SR (episodes) by shortest path {bands_label()} |",
                  "|---|---|---|---|---|---|", f"| path follower | {own['success'].mean():.1%} | | | {len(own)} | "
                  f"{by_distance(own)} |", *against_expert(path, runs, own), ""]
    publish(lines, args.out, args.readme, "oracle")


if __name__ == "__main__":
    main()
