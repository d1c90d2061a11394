"""The benchmark of buildings' table (docs/buildings.md), generated from `dvc exp show --json`.

    python scripts/buildings_table.py                      # runs `dvc exp show --json`, prints the table
    python scripts/buildings_table.py --docs               # ... writes docs/results/buildings.json and the table block
    dvc exp show --json > exps.json && python scripts/buildings_table.py --json exps.json --docs

Reads the experiments benchmarks/buildings.py queued (named `bldg-<building>-seed<k>`) that
have an evaluation; failed or unevaluated ones are named on stderr and left out. One record
per building and training seed: the held-out metrics of metrics/eval.json (the policy stopping
itself), the map's error of metrics/map.json, the floor area of the experiment's own
`world` params, its step limit as evaluated (`limit_steps`), the commit it ran on, and the
success rate of its diagnostic rung runs (benchmarks/buildings.py --rungs) where they ran. The
table gives each building's mean over its training seeds beside the targets of issue 50
(item 3), judged only where seeds 0-2 are all in.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT / "scripts"))
from buildings import BUILDINGS, EXP_NAME, RUNGS, TRAINING_SEEDS, area_m2  # noqa: E402
from exp_table import load_exp_show  # noqa: E402
from machine import replace_block  # noqa: E402

from minav_core.config import WorldConfig  # noqa: E402

DOC, MARKER = ROOT / "docs/buildings.md", "buildings-table"
RESULTS = ROOT / "docs/results/buildings.json"
EVAL, MAP = "metrics/eval.json", "metrics/map.json"
FROM_EVAL = {"success_rate": "success_rate", "stl": "stl", "false_stop_rate": "false_stop_rate",
             "random_success_rate": "random_success_rate", "bc_success_rate": "bc_success_rate",
             "max_steps": "limit_steps", "episodes": "episodes",
             "localization_error_median_m": "localization_error_median_m"}  # record key -> eval.json key
TARGET_SR, TARGET_COMPLEX_STL, TARGET_GENERATED_MEDIAN = 0.60, 0.48, 0.80
COLUMNS = [  # (header, record key, format): means over the training seeds
    ("SR", "success_rate", "{:.1%}"), ("STL", "stl", "{:.1%}"), ("false stops", "false_stop_rate", "{:.1%}"),
    ("map error (median)", "map_error_median_m", "{:.2f} m"), ("localization error (median)",
                                                                 "localization_error_median_m", "{:.2f} m"),
    ("random SR", "random_success_rate", "{:.1%}"), ("BC SR", "bc_success_rate", "{:.1%}"),
    ("true-pose SR (rung 1)", "truepose_success_rate", "{:.1%}"),
]


class TableError(ValueError):
    """`dvc exp show --json` that cannot make a record: one line naming the experiment."""


def _data(rev: dict, kind: str) -> dict:
    return (rev.get("data") or {}).get(kind) or {}


def record(name: str, rev: dict, commit: str) -> dict[str, Any] | None:
    """The record of experiment `name` (a bldg-... run) on baseline `commit`, or None when it has
    no evaluation (failed, queued, or stopped before evaluate)."""
    match = EXP_NAME.match(name)
    metrics = {path: (entry or {}).get("data") for path, entry in _data(rev, "metrics").items()}
    if rev.get("error") or not metrics.get(EVAL):
        return None
    params = (_data(rev, "params").get("params.yaml") or {}).get("data") or {}
    try:
        world = WorldConfig.model_validate(params.get("world") or {})
    except ValueError as exc:
        raise TableError(f"experiment {name}: its world params do not validate ({str(exc).splitlines()[0]})") from None
    train = params.get("train") or {}
    if train.get("seed") != int(match["seed"]):
        raise TableError(f"experiment {name}: train.seed is {train.get('seed')}, expected {match['seed']} from its name")
    for key, value in RUNGS.get(match["rung"], {}).items():
        if train.get(key.removeprefix("train.")) != value:
            raise TableError(f"experiment {name}: {key} is {train.get(key.removeprefix('train.'))}, expected {value} "
                             f"for rung {match['rung']}")
    ev = metrics[EVAL]
    return {"building": match["building"], "area_m2": round(area_m2(world), 1), "generated": world.name == "generated",
            **{key: ev.get(src) for key, src in FROM_EVAL.items()},
            "map_error_median_m": (metrics.get(MAP) or {}).get("map_error_median_m"),
            "training_seed": train["seed"], "commit": commit, "experiment": name, "rung": match["rung"]}


def records(data: list[dict]) -> tuple[list[dict], list[str]]:
    """(records, names of benchmark experiments without an evaluation) of `dvc exp show --json`:
    experiments of every baseline commit, the newest commit's run of a building and seed kept;
    a diagnostic rung's run gives its record's `<rung>_success_rate` (None where it did not run)."""
    found: dict[tuple[str, int, str | None], dict] = {}
    missing = []
    for commit in data:
        if commit.get("rev") == "workspace":
            continue
        for exp in commit.get("experiments") or []:
            for rev in exp.get("revs") or []:
                name = exp.get("name") or rev.get("name") or ""
                if not EXP_NAME.match(name):
                    continue
                rec = record(name, rev, commit["rev"])
                if rec is None:
                    missing.append(name)
                else:
                    found.setdefault((rec["building"], rec["training_seed"], rec.pop("rung")), rec)
    recs = [r | {f"{rung}_success_rate": (found.get((b, s, rung)) or {}).get("success_rate") for rung in RUNGS}
            for (b, s, rung), r in found.items() if rung is None]
    order = {b.name: i for i, b in enumerate(BUILDINGS)}
    return sorted(recs, key=lambda r: (order.get(r["building"], len(order)), r["building"], r["training_seed"])), missing


def _mean(recs: list[dict], key: str) -> float | None:
    values = [r[key] for r in recs if r.get(key) is not None]
    return statistics.fmean(values) if values else None


def _verdict(ok: bool, short: list[str]) -> str:
    return "met" if ok else "missed: " + ", ".join(short)


def target(name: str, recs: list[dict], standard_sr: float | None) -> tuple[str, str]:
    """(the target of issue 50 item 3 for building `name`, met / missed by how much / not judged)."""
    generated = any(b.name == name and b.generated for b in BUILDINGS) or any(r["generated"] for r in recs)
    text = {"complex": f"SR ≥ {TARGET_SR:.0%}, STL ≥ {TARGET_COMPLEX_STL:.0%}", "simple": "SR ≥ standard's",
            "standard": "-"}.get(name, f"SR ≥ {TARGET_SR:.0%}" if generated else "-")
    if text == "-":
        return text, "-"
    if sorted(r["training_seed"] for r in recs) != list(TRAINING_SEEDS):
        return text, f"not judged (training seeds {', '.join(map(str, TRAINING_SEEDS))} needed)"
    sr, stl = _mean(recs, "success_rate"), _mean(recs, "stl")
    if name == "simple":
        if standard_sr is None:
            return text, "not judged (standard not in)"
        return text, _verdict(sr >= standard_sr, [f"SR {100 * (standard_sr - sr):.1f} points below standard"])
    short = [f"SR by {100 * (TARGET_SR - sr):.1f} points"] if sr < TARGET_SR else []
    if name == "complex" and stl < TARGET_COMPLEX_STL:
        short.append(f"STL by {100 * (TARGET_COMPLEX_STL - stl):.1f} points")
    return text, _verdict(not short, short)


def markdown(recs: list[dict]) -> str:
    """One row per building (the benchmark's order; buildings without records say so), means over seeds."""
    by: dict[str, list[dict]] = {b.name: [] for b in BUILDINGS}
    for r in recs:
        by.setdefault(r["building"], []).append(r)
    standard = by.get("standard") or []
    standard_sr = _mean(standard, "success_rate") if len(standard) == len(TRAINING_SEEDS) else None
    header = ["building", "area", "generated", "time limit", "training seeds", *[c[0] for c in COLUMNS], "target", "verdict"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for name, rs in by.items():
        if rs:
            limit = "/".join(sorted({str(r["max_steps"]) for r in rs if r["max_steps"] is not None})) or "-"
            cells = [f"{rs[0]['area_m2']:.0f} m²", "yes" if rs[0]["generated"] else "no", f"{limit} steps",
                     ", ".join(str(r["training_seed"]) for r in rs)]
            cells += ["-" if (m := _mean(rs, key)) is None else fmt.format(m) for _, key, fmt in COLUMNS]
        else:
            cells = ["-"] * 3 + ["not run"] + ["-"] * len(COLUMNS)
        lines.append("| " + " | ".join([f"`{name}`", *cells, *target(name, rs, standard_sr)]) + " |")
    gen = [m for name, rs in by.items() if rs and rs[0]["generated"] and len(rs) == len(TRAINING_SEEDS)
           if (m := _mean(rs, "success_rate")) is not None]
    median = (f"{statistics.median(gen):.1%} over {len(gen)} generated buildings with seeds 0-2 in" if gen
              else "none with seeds 0-2 in yet")
    lines += ["", f"Median SR of the generated buildings (target ≥ {TARGET_GENERATED_MEDIAN:.0%}): {median}."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path, help="a saved `dvc exp show --json` (default: run it)")
    ap.add_argument("--docs", action="store_true", help=f"write {RESULTS.relative_to(ROOT)} and the {MARKER} block")
    ap.add_argument("--results", type=Path, default=RESULTS, help="where --docs writes the records")
    ap.add_argument("--doc", type=Path, default=DOC, help="the markdown file whose block --docs rewrites")
    args = ap.parse_args(argv)
    data = load_exp_show(args.json)
    try:
        recs, missing = records(data)
    except TableError as exc:
        raise SystemExit(f"error: {exc}") from None
    if missing:
        print(f"not evaluated (left out): {', '.join(sorted(set(missing)))}", file=sys.stderr)
    table = markdown(recs)
    if args.docs:
        args.results.parent.mkdir(parents=True, exist_ok=True)
        args.results.write_text(json.dumps(recs, indent=1) + "\n")
        replace_block(args.doc, MARKER, table)
    print(table)
    print(f"{len(recs)} records", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
