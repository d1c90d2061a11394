"""A shipped artifact re-run with other run-time settings, side by side, the policy stopping itself.

    python benchmarks/artifact_settings.py --set localizer.lookahead=0.75 localizer.lookahead=0.5,localizer.link=0.25
    python benchmarks/artifact_settings.py --heldout --policy DIR ... --set "" localizer.lookahead=0.75

Each `--set` value is one row: comma-separated `key.path=value` overrides of the artifact's
config.json (`localizer.*`, `arrival.*`, `unblock.*`, `candidate_tie`; "" is the artifact as
shipped). A row runs a copy of the artifact (its files linked, config.json edited) through the
evaluate stage's own code on evaluate.seed's tasks, the tuning set where defaults are chosen;
`--task-seed N` another tuning set (as evaluate.seed = N); `--heldout` runs
evaluate.heldout_seed's, to confirm a choice (never to make one).
Several `--policy` directories (e.g. training seeds' artifacts) each run every row.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

COLUMNS = ("success_rate", "stl", "false_stop_rate", "missed_stop_rate", "passthrough_success_rate",
           "localization_error_median_m")


def parse_overrides(text: str) -> dict:
    """'a.b=1,c=x' -> {('a', 'b'): 1, ('c',): 'x'} (values as JSON where they parse, else strings)."""
    out = {}
    for item in filter(None, (t.strip() for t in text.split(","))):
        if "=" not in item:
            raise SystemExit(f"--set {text!r}: expected key.path=value, got {item!r}")
        key, value = item.split("=", 1)
        try:
            out[tuple(key.split("."))] = json.loads(value)
        except json.JSONDecodeError:
            out[tuple(key.split("."))] = value
    return out


def apply_overrides(config: dict, overrides: dict, source: Path) -> dict:
    """config.json with the overrides in place; a key the artifact lacks is an error."""
    config = json.loads(json.dumps(config))
    for path, value in overrides.items():
        node = config
        for part in path[:-1]:
            node = node.get(part) if isinstance(node, dict) else None
        if not isinstance(node, dict) or path[-1] not in node:
            raise SystemExit(f"{source / 'config.json'}: no key {'.'.join(path)!r} to override")
        node[path[-1]] = value
    return config


def variant(policy: Path, overrides: dict, into: Path) -> Path:
    """A copy of the artifact at `into`: every file linked, config.json rewritten with the overrides."""
    into.mkdir(parents=True)
    for entry in policy.iterdir():
        if entry.name != "config.json":
            (into / entry.name).symlink_to(entry.resolve())
    config = apply_overrides(json.loads((policy / "config.json").read_text()), overrides, policy)
    (into / "config.json").write_text(json.dumps(config, indent=2))
    return into


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--params", type=Path, default=ROOT / "params.yaml")
    ap.add_argument("--policy", type=Path, nargs="+", default=[ROOT / "data/select/policy"])
    ap.add_argument("--set", nargs="+", default=[""], help="comma-separated key.path=value overrides per row")
    ap.add_argument("--task-seed", type=int, default=None, help="another tuning set (default evaluate.seed)")
    ap.add_argument("--heldout", action="store_true", help="the held-out task set (confirm a choice, never make one)")
    ap.add_argument("--processes", type=int, default=0, help="worker processes (0: the usable cores)")
    ap.add_argument("--json", type=Path, default=None, help="also write every row's summary here")
    args = ap.parse_args()

    from machine import describe_machine

    from minav_core.config import load_params
    from minav_core.eval_runner import run_policies
    from minav_core.evaluate import PolicySpec, summarize
    from minav_core.workers import usable_cores

    params = load_params(args.params)
    seed = params.evaluate.heldout_seed if args.heldout else (params.evaluate.seed if args.task_seed is None else args.task_seed)
    if args.task_seed == params.evaluate.heldout_seed:
        raise SystemExit(f"--task-seed {args.task_seed} is evaluate.heldout_seed: choose on tuning sets only")
    rows = [(text, parse_overrides(text)) for text in args.set]
    print(f"task set {'evaluate.heldout_seed' if args.heldout else 'tuning'}: seed {seed}")
    print("| artifact | settings | " + " | ".join(COLUMNS) + " |")
    print("|---|---|" + "---|" * len(COLUMNS))
    records = []
    with tempfile.TemporaryDirectory() as tmp:
        specs = []
        for i, policy in enumerate(args.policy):
            for j, (text, overrides) in enumerate(rows):
                copy = variant(policy, overrides, Path(tmp) / f"p{i}_{j}")
                specs.append((policy, text, PolicySpec(f"p{i}_{j}", copy)))
        results = run_policies(args.params, [s for _, _, s in specs], args.processes or usable_cores(), seed=seed)
        for policy, text, spec in specs:
            s = summarize(results[spec.name].episodes)
            records.append({"artifact": str(policy), "settings": text, "task_seed": seed,
                            **{k: round(float(s[k]), 4) for k in COLUMNS}})
            print(f"| {policy} | {text or 'as shipped'} | " + " | ".join(
                f"{s[k]:.3f}" if k.endswith("_m") else f"{s[k]:.1%}" for k in COLUMNS) + " |", flush=True)
    print("passthrough_success_rate: the truth put the robot at the goal at some step (a privileged diagnostic)")
    print(f"Machine: {describe_machine()}.")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(records, indent=2) + "\n")


if __name__ == "__main__":
    main()
