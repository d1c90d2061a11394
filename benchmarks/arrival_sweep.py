"""Arrival rules and controllers of one artifact, side by side, on the tuning task set.

    python benchmarks/arrival_sweep.py --arrival map:0.5:45 map:0.35:30 map_and_similarity:0.5:45
    python benchmarks/arrival_sweep.py --controller pursuit --pursuit speed=1,turn_gain=1.5 speed=0.8,turn_gain=2

Each row runs the artifact (default data/select/policy) on evaluate.seed's tasks (the tuning set:
choose defaults here, never on evaluate.heldout_seed's) as the evaluate stage does, the policy
declaring arrival itself, with the given arrival rule (rule:distance:heading_deg) and controller,
and prints SR, STL, the arrival decision's precision and recall, false and missed stops.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def parse_rule(text: str) -> dict:
    rule, distance, heading = (text.split(":") + ["0.5", "45"])[:3]
    return {"rule": rule, "distance": float(distance), "heading_deg": float(heading)}


def parse_pursuit(text: str) -> dict:
    return {k: float(v) for k, v in (kv.split("=") for kv in text.split(",") if kv)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--params", type=Path, default=ROOT / "params.yaml")
    ap.add_argument("--policy", type=Path, default=ROOT / "data/select/policy")
    ap.add_argument("--arrival", nargs="*", default=[], help="rule:distance:heading_deg (default: the artifact's)")
    ap.add_argument("--controller", default="learned", choices=["learned", "pursuit", "random"])
    ap.add_argument("--pursuit", nargs="*", default=[""], help="key=value,... overrides of params' pursuit")
    ap.add_argument("--processes", type=int, default=0, help="worker processes (0: the usable cores)")
    args = ap.parse_args()

    from minav_core.evaluate import PolicySpec, summarize
    from minav_core.workers import usable_cores
    from minav_core.eval_runner import run_policies

    raw = yaml.safe_load(args.params.read_text())
    rules = [parse_rule(r) for r in args.arrival] or [None]
    print("| controller | pursuit | arrival | SR | STL | precision | recall | false stops | missed stops | passed through* |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for k, overrides in enumerate(args.pursuit):
            path = Path(tmp) / f"params_{k}.yaml"
            path.write_text(yaml.safe_dump(raw | {"pursuit": raw.get("pursuit", {}) | parse_pursuit(overrides)}))
            specs = [PolicySpec(f"rule{i}", args.policy, args.controller, rule) for i, rule in enumerate(rules)]
            results = run_policies(path, specs, args.processes or usable_cores())
            for spec, rule in zip(specs, rules):
                s = summarize(results[spec.name].episodes)
                shown = "the artifact's" if rule is None else f"{rule['rule']} {rule['distance']:g} m {rule['heading_deg']:g} deg"
                print(f"| {args.controller} | {overrides or '-'} | {shown} | {s['success_rate']:.1%} | {s['stl']:.1%} | "
                      f"{s['arrival_precision']:.1%} | {s['arrival_recall']:.1%} | {s['false_stop_rate']:.1%} | "
                      f"{s['missed_stop_rate']:.1%} | {s['passthrough_success_rate']:.1%} |", flush=True)
    print("* the truth put the robot at the goal at some step: a privileged diagnostic")


if __name__ == "__main__":
    main()
