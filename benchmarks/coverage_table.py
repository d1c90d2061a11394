"""Coverage of the five exploration noises at one robot-hour (paper, section V-B / Fig. 3).

    python benchmarks/coverage_table.py [--world standard] [--hours 1] [--seeds 3]

Each noise kind explores the same world with the collect stage's own loop
(`collect.explore`: guard, smoothing, physics; frames are not rendered, coverage needs
only poses and actions) for `hours` robot-hours at control_hz, with the default collect
parameters (episode length, beta, OU theta and sigma). Seed s gives every kind the same
reset poses. Prints a markdown table of the normalized state, action and state-action
entropies, mean +- standard deviation over the seeds.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from minav_core.collect import explore, shard_steps  # noqa: E402
from minav_core.config import Params  # noqa: E402
from minav_core.coverage import coverage_metrics  # noqa: E402
from minav_core.noise import NOISE_KINDS  # noqa: E402
from minav_core.sim.world import World  # noqa: E402

COLUMNS = ("state_entropy", "action_entropy", "state_action_entropy")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", default="standard")
    parser.add_argument("--hours", type=float, default=1.0)
    parser.add_argument("--seeds", type=int, default=3)
    args = parser.parse_args()
    params = Params.model_validate({"world": {"name": args.world},
                                    "collect": {"shards": [{"name": "table", "seed": 0, "minutes": 60 * args.hours}]}})
    world = World.from_config(params.world)
    n_steps = shard_steps(60 * args.hours, params.robot.control_hz)
    begin = time.perf_counter()
    table = {}
    for kind in NOISE_KINDS:
        cfg = params.collect.model_copy(update={"noise": kind})
        runs = []
        for seed in range(args.seeds):
            data = explore(world, params.robot, params.camera, cfg, seed, n_steps, with_frames=False)
            m = coverage_metrics(data.pose, data.actions)
            runs.append([m[c] for c in COLUMNS])
        table[kind] = np.array(runs)
        print(f"{kind}: done ({time.perf_counter() - begin:.0f} s)", file=sys.stderr, flush=True)
    best = {c: max(table, key=lambda k: table[k][:, i].mean()) for i, c in enumerate(COLUMNS)}
    print(f"\nworld `{args.world}`, {args.hours:g} robot-hour(s) = {n_steps} steps at {params.robot.control_hz:g} Hz, "
          f"episodes of {params.collect.episode_steps} steps, {args.seeds} seed(s); mean +- std; best in bold\n")
    print("| noise | eta(s) | eta(a) | eta(s,a) |")
    print("|---|---|---|---|")
    for kind, runs in table.items():
        cells = []
        for i, c in enumerate(COLUMNS):
            text = f"{runs[:, i].mean():.3f} +- {runs[:, i].std():.3f}"
            cells.append(f"**{text}**" if best[c] == kind else text)
        print(f"| {kind} | " + " | ".join(cells) + " |")
    print(f"\n({time.perf_counter() - begin:.0f} s)")


if __name__ == "__main__":
    main()
