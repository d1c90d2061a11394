"""Turn `dvc exp show --json` into the README's experiment table (generated, never typed).

    python scripts/exp_table.py                    # runs `dvc exp show --json`, prints the table
    python scripts/exp_table.py --readme           # ... and rewrites the README's exp-table block
    dvc exp show --json > exps.json && python scripts/exp_table.py --json exps.json

One row per experiment, one for the workspace (the last `dvc repro`) and one for the baseline
commit when its metrics are in git: the parameters each changed from the baseline (what
`dvc exp run -S ...` set), then the evaluation metrics from metrics/eval.json
(ground-truth success rate, STL, the random and BC baselines) and the FQE-selected step.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from machine import replace_block  # noqa: E402

MARKER = "exp-table"
COLUMNS = [  # (header, metrics file, key, format)
    ("SR", "metrics/eval.json", "success_rate", "{:.0%}"),
    ("STL", "metrics/eval.json", "stl", "{:.0%}"),
    ("proxy SR", "metrics/eval.json", "similarity_success_rate", "{:.0%}"),
    ("random SR", "metrics/eval.json", "random_success_rate", "{:.0%}"),
    ("BC SR", "metrics/eval.json", "bc_success_rate", "{:.0%}"),
    ("episodes", "metrics/eval.json", "episodes", "{:.0f}"),
    ("selected step", "metrics/fqe.json", "selected_step", "{:.0f}"),
    ("best checkpoint SR", "metrics/fqe.json", "best_sr", "{:.0%}"),  # only with fqe.measure_sr
    ("Spearman FQE-SR", "metrics/fqe.json", "spearman_fqe_sr", "{:.2f}"),
    ("frames", "metrics/collect.json", "frames", "{:.0f}"),
]


def flatten(tree: Any, prefix: str = "") -> dict[str, Any]:
    """Nested params -> {"train.alpha": 2.5, ...}; lists stay whole values."""
    if not isinstance(tree, dict):
        return {prefix: tree}
    out: dict[str, Any] = {}
    for key, value in tree.items():
        out.update(flatten(value, f"{prefix}.{key}" if prefix else key))
    return out


def _params(rev: dict) -> dict[str, Any]:
    return flatten(((rev.get("data") or {}).get("params") or {}).get("params.yaml", {}).get("data") or {})


def _metrics(rev: dict) -> dict[str, dict]:
    files = ((rev.get("data") or {}).get("metrics") or {}).items()
    return {path: entry["data"] for path, entry in files if (entry or {}).get("data")}  # unreadable files carry "error"


def _short(value: Any) -> str:
    if isinstance(value, list) and all(isinstance(v, dict) and "name" in v for v in value):
        return f"{len(value)} shards, {sum(float(v.get('minutes', 0)) for v in value) / 60:g} h"
    return json.dumps(value) if isinstance(value, (list, dict)) else str(value)


def rows_from_exp_show(data: list[dict]) -> list[dict[str, str]]:
    """The baseline commit(s) and their experiments, as table rows (strings)."""
    rows = []
    commits = [c for c in data if c.get("rev") != "workspace"]
    for commit in data:
        if commit.get("rev") == "workspace":  # the last `dvc repro`, compared with the commit it sits on
            base = _params(commits[0]) if commits else _params(commit)
            entries = [("workspace", commit, False)]
        else:
            base = _params(commit)
            entries = [(commit.get("name") or commit["rev"][:7], commit, True)]
        for exp in commit.get("experiments") or []:
            for rev in exp.get("revs") or []:
                entries.append((exp.get("name") or rev.get("name") or rev["rev"][:7], rev, False))
        for name, rev, is_base in entries:
            params, metrics = _params(rev), _metrics(rev)
            if rev.get("error") or "metrics/eval.json" not in metrics:  # failed, or never evaluated
                continue
            changed = {k: v for k, v in params.items() if base.get(k) != v}
            row = {"experiment": f"{name} (baseline)" if is_base else name,
                   "changed": "; ".join(f"{k}={_short(v)}" for k, v in sorted(changed.items())) or "-"}
            for header, path, key, fmt in COLUMNS:
                value = metrics.get(path, {}).get(key)
                row[header] = "-" if value is None else fmt.format(value)
            rows.append(row)
    return rows


def markdown(rows: list[dict[str, str]]) -> str:
    headers = ["experiment", "changed"] + [c[0] for c in COLUMNS]
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(row[h] for h in headers) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", type=Path, help="a saved `dvc exp show --json` (default: run it)")
    ap.add_argument("--readme", action="store_true", help="rewrite the exp-table block of README.md")
    args = ap.parse_args()
    if args.json:
        text = args.json.read_text()
    else:
        text = subprocess.run(["dvc", "exp", "show", "--json"], check=True, capture_output=True, text=True).stdout
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SystemExit(f"{args.json or 'dvc exp show --json'}: not JSON ({exc})") from None
    if not isinstance(data, list):
        raise SystemExit(f"{args.json or 'dvc exp show --json'}: expected a JSON list of commits")
    table = markdown(rows_from_exp_show(data))
    print(table)
    if args.readme:
        replace_block(Path("README.md"), MARKER, table)
        print(f"README.md: {MARKER} block rewritten", file=sys.stderr)


if __name__ == "__main__":
    main()
