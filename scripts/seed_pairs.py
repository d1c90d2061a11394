"""Compare arms of `dvc exp` runs over training seeds, paired seed by seed.

    python scripts/seed_pairs.py --by train.history --only 'ws-seed|h8r4|workspace'
    python scripts/seed_pairs.py --json benchmarks/results/exp_show_2026-12-20b.json --by train.history \
        --docs seed-pairs-2026-12-20        # ... and rewrites that block of docs/studies.md

One seed moves a run here by over 20 points of success rate, so one run per choice says little.
Runs are grouped into arms by the values of the `--by` parameters, and within an arm by
`--seed` (train.seed). Per arm: its seeds, mean success rate and STL with their standard
deviation over seeds; against the first arm (sorted by the `--by` values): the mean of the
seed-by-seed differences over the seeds both ran, its standard error (sd / sqrt(n)) and their
ratio. `--only` keeps the runs whose names match a regular expression (e.g. to leave out runs
whose code differed under the same parameters). Two runs of one arm and seed are an error.
"""

from __future__ import annotations

import argparse
import re
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from exp_table import load_exp_show, runs  # noqa: E402
from machine import replace_block  # noqa: E402

DOC = Path("docs/studies.md")  # holds the seed-pairs blocks


def arms(data: list[dict], by: list[str], seed_key: str = "train.seed",
         only: str | None = None) -> dict[tuple, dict[int, tuple[str, float, float]]]:
    """{arm values: {seed: (run name, success rate, STL)}} of the evaluated runs in `dvc exp show --json`."""
    out: dict[tuple, dict[int, tuple[str, float, float]]] = {}
    for name, params, _, metrics in runs(data):
        if only and not re.search(only, name):
            continue
        arm, seed = tuple(params.get(k) for k in by), int(params.get(seed_key, 0))
        ev = metrics["metrics/eval.json"]
        if seed in out.setdefault(arm, {}):
            raise SystemExit(f"runs '{out[arm][seed][0]}' and '{name}' are both {dict(zip(by, arm))} "
                             f"with {seed_key}={seed}: pass --only to keep one")
        out[arm][seed] = (name, float(ev["success_rate"]), float(ev["stl"]))
    return dict(sorted(out.items(), key=lambda kv: tuple(str(v) for v in kv[0])))


def _sd(values: list[float]) -> float:
    return statistics.stdev(values) if len(values) > 1 else float("nan")


def markdown(table: dict[tuple, dict[int, tuple[str, float, float]]], by: list[str]) -> str:
    """One row per arm, paired against the first."""
    lines = [f"| {' / '.join(by)} | seeds | SR mean (sd) | STL mean (sd) | SR by seed | vs first arm: mean difference "
             "(standard error, ratio, seeds) |", "|---" * 6 + "|"]
    base = next(iter(table.values()), {})
    for arm, seeds in table.items():
        sr = [v[1] for v in seeds.values()]
        stl = [v[2] for v in seeds.values()]
        common = sorted(set(seeds) & set(base))
        diff = [seeds[s][1] - base[s][1] for s in common]
        paired = "-"
        if seeds is not base and len(diff) > 1:
            se = _sd(diff) / len(diff) ** 0.5
            paired = f"{statistics.mean(diff):+.1%} ({se:.1%}, {statistics.mean(diff) / se:+.1f}, {len(diff)})"
        by_seed = ", ".join(f"{s}: {seeds[s][1]:.1%}" for s in sorted(seeds))
        lines.append(f"| {' / '.join(str(v) for v in arm)} | {len(seeds)} | {statistics.mean(sr):.1%} ({_sd(sr):.1%}) | "
                     f"{statistics.mean(stl):.1%} ({_sd(stl):.1%}) | {by_seed} | {paired} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path, help="a saved `dvc exp show --json` (default: run it)")
    ap.add_argument("--num", type=int, default=1, help="experiments of the last NUM commits (`dvc exp show -n`)")
    ap.add_argument("--by", action="append", required=True, help="a parameter that tells the arms apart (repeatable)")
    ap.add_argument("--seed", default="train.seed", help="the parameter that pairs the runs")
    ap.add_argument("--only", help="keep only runs whose names match this regular expression")
    ap.add_argument("--docs", metavar="BLOCK", help=f"also write the table into this block of {DOC}")
    ap.add_argument("--readme", dest="docs", metavar="BLOCK", help=argparse.SUPPRESS)  # the old name of --docs
    args = ap.parse_args()
    table = arms(load_exp_show(args.json, args.num), args.by, args.seed, args.only)
    if not table:
        raise SystemExit("no evaluated runs matched")
    text = markdown(table, args.by)
    print(text)
    if args.docs:
        replace_block(DOC, args.docs, text)


if __name__ == "__main__":
    main()
