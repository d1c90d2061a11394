"""Success rate against the wheel odometer's error: the pipeline retrained at each error level.

    python benchmarks/odometer_table.py --workdir /tmp/odo                      # levels 0 1 2 4, seed 0
    python benchmarks/odometer_table.py --workdir /tmp/odo --levels 0 4 --seeds 0 1
    python benchmarks/odometer_table.py --workdir /tmp/odo --set map.closure_sigma_start=1

One clone of this repository per level under --workdir (benchmarks/clones.py: shared venv and
DVC cache). Each runs `dvc repro` with `odometer.error_scale` set to the level, which multiplies
every error of the odometer (scale, yaw-rate bias, per-step noise) both in collection, so the
shards, map and policy are made anew, and on the evaluation's robots. Level 1 is the default;
level 0 is exact wheel motion (the wheels still slip where a wall holds the body). Figures are
the evaluate stage's: held-out tasks, self-declared stop. Per level and seed metrics/eval.json is
kept under --workdir; the table goes to docs/results/odometer_table.json.
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from clones import clone, head, keep_eval, parse_sets, profile, run, seed_means  # noqa: E402
from minav_core.params_profile import merge  # noqa: E402

FIGURES = ("success_rate", "stl", "false_stop_rate", "passthrough_success_rate", "goal_map_error_median_m",
           "localization_error_median_m")
RESULT = ROOT / "docs/results/odometer_table.json"


def level_name(level: float) -> str:
    return f"{level:g}x"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--workdir", type=Path, required=True)
    ap.add_argument("--levels", type=float, nargs="+", default=[0, 1, 2, 4], help="odometer.error_scale values")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0], help="train.seed values")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                    help="params.yaml keys (dotted) set at every level, e.g. map.closure_sigma_start=1")
    ap.add_argument("--out", type=Path, default=RESULT, help="the table's JSON file")
    args = ap.parse_args()
    sets = parse_sets(args.set)

    args.workdir.mkdir(parents=True, exist_ok=True)
    table: dict[str, dict[int, dict]] = {}
    commits = {}
    for level in args.levels:
        name = level_name(level)
        repo = clone(args.workdir / f"odometer-{name}")
        commits[name] = head(repo)
        for seed in args.seeds:
            overlay = copy.deepcopy(sets)
            merge(overlay, {"odometer": {"error_scale": level}, "train": {"seed": seed}})
            profile(repo, overlay)
            run(["dvc", "repro"], repo)
            kept = args.workdir / f"{name}-seed{seed}.json"
            table.setdefault(name, {})[seed] = keep_eval(repo, kept, f"{name} seed {seed}", FIGURES)
    mean = seed_means(table, FIGURES)
    result = {"per_seed": table, "mean": mean, "levels": args.levels, "seeds": args.seeds, "set": args.set,
              "commits": commits}
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    for name, row in mean.items():
        print(f"{name:>5}: SR {100 * row['success_rate']:.1f}%, STL {100 * row['stl']:.1f}%, "
              f"false stops {100 * row['false_stop_rate']:.1f}%, goal placement error {row['goal_map_error_median_m']:.2f} m")


if __name__ == "__main__":
    main()
