"""Turn `dvc exp show --json` into the experiment tables of docs/experiments.md (generated, never typed).

    python scripts/exp_table.py                    # runs `dvc exp show --json`, prints both tables
    python scripts/exp_table.py --docs             # ... and rewrites the exp-table and ladder blocks of docs/experiments.md
    dvc exp show --json > exps.json && python scripts/exp_table.py --json exps.json
    python scripts/exp_table.py --json benchmarks/results/exp_show_2026-12-17.json --docs --block exp-table-2026-12-17

refs/exps live in the checkout that ran them (a new clone has none), so a day's runs are kept
as a saved `dvc exp show --json` under benchmarks/results/ and their table in a block of its own
(`--block`: only that experiment table is rewritten, and the ladder only into a block named by
`--ladder-block`), regenerable from the file. `--out` names another markdown file with the blocks.

The experiment table has one row per experiment, one for the workspace (the last `dvc repro`)
and one for the baseline commit when its metrics are in git: the parameters each changed from
the baseline (what `dvc exp run -S ...` set), then the evaluation metrics from metrics/eval.json
(ground-truth success rate, STL, the random and BC baselines) and the FQE-selected step.
The ladder table (the `ladder` block) places the runs that changed only the world, the
rung (train.mode, train.reward) or the encoder in a grid of rungs x worlds, as the paper's table I.
A directory encoder (the shipped sim_encoder) is named with the short hash DVC recorded for it as
a dependency, so runs on different weights behind the same `encode.model` path are told apart.
An absolute path among the changed parameters (a copy outside the repository) shows as its last part.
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

DOC = Path("docs/experiments.md")  # where --docs writes the blocks (see --out)
MARKER = "exp-table"
LADDER_MARKER = "ladder"
WORLDS = ["simple", "standard", "complex", "medium", "large", "custom"]  # column order of the ladder
# a run is a ladder cell when it changed nothing from the baseline but these (world, rung, encoder,
# and what only changes the measurement: the cell then shows its episode count)
LADDER_KEYS = {"world.name", "train.mode", "train.reward", "encode.model", "encode.feature",
               "encode.grid", "fqe.measure_sr", "fqe.sr_task_sets", "evaluate.goals", "evaluate.baselines"}
AUDIT = ("metrics/fqe_audit.json", "metrics/fqe.json")  # runs from before the fqe-audit stage kept these in fqe.json
COLUMNS = [  # (header, metrics file or files tried in order, key, format)
    ("SR", "metrics/eval.json", "success_rate", "{:.1%}"),
    ("STL", "metrics/eval.json", "stl", "{:.1%}"),
    ("proxy SR", "metrics/eval.json", "similarity_success_rate", "{:.1%}"),
    ("random SR", "metrics/eval.json", "random_success_rate", "{:.1%}"),
    ("BC SR", "metrics/eval.json", "bc_success_rate", "{:.1%}"),
    ("episodes", "metrics/eval.json", "episodes", "{:.0f}"),
    ("selected step", "metrics/fqe.json", "selected_step", "{:.0f}"),
    ("best checkpoint SR", AUDIT, "best_sr", "{:.1%}"),  # only with fqe.measure_sr
    ("Spearman FQE-SR", AUDIT, "spearman_fqe_sr", "{:.2f}"),
    ("Spearman ceiling", AUDIT, "spearman_sr_ceiling", "{:.2f}"),  # what a ranker knowing the true rates would score
    ("frames", "metrics/collect.json", "frames", "{:.0f}"),
]
# eval.json carries the tasks' mean shortest path since T* became the robot's geodesic
# (minav_core/sim/geodesic.py); the STL of a run without it is marked and explained
REFERENCE_KEY = "mean_shortest_m"
OLD_REFERENCE = "†"
OLD_REFERENCE_NOTE = (f"{OLD_REFERENCE} STL against the earlier reference path (cell centre to cell centre on "
                      "the map, a median 25% longer than the shortest path over `standard`'s tasks), so it reads high.")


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
    if isinstance(value, str) and value.startswith("/"):
        return f"…/{Path(value).name}"  # a machine's own path says nothing to another reader
    shards = value.values() if isinstance(value, dict) else value  # collect.shards: name -> {seed, minutes}
    if isinstance(value, (list, dict)) and value and all(isinstance(v, dict) and "minutes" in v for v in shards):
        return f"{len(value)} shards, {sum(float(v.get('minutes', 0)) for v in shards) / 60:g} h"
    return json.dumps(value) if isinstance(value, (list, dict)) else str(value)


def encoder_weights(rev: dict, params: dict[str, Any]) -> str | None:
    """Short hash of the encoder's weights when `encode.model` is a dependency DVC tracks (a
    directory in the repository), else None (built-in encoders, hub ids)."""
    dep = ((rev.get("data") or {}).get("deps") or {}).get(str(params.get("encode.model")))
    return str(dep["hash"])[:7] if dep and dep.get("hash") else None


def runs(data: list[dict]) -> list[tuple[str, dict, dict, dict]]:
    """(name, params, changed params, metrics) of every evaluated run in `dvc exp show --json`:
    the workspace (the last `dvc repro`, compared with the commit it sits on), each baseline
    commit whose metrics are in git, and their experiments; failed runs are left out. params also
    carries `encode.weights` (see encoder_weights) where DVC tracked the encoder's directory."""
    out = []
    commits = [c for c in data if c.get("rev") != "workspace"]
    for commit in data:
        if commit.get("rev") == "workspace":
            base = _params(commits[0]) if commits else _params(commit)
            entries = [("workspace", commit)]
        else:
            base = _params(commit)
            entries = [(f"{commit.get('name') or commit['rev'][:7]} (baseline)", commit)]
        for exp in commit.get("experiments") or []:
            for rev in exp.get("revs") or []:
                entries.append((exp.get("name") or rev.get("name") or rev["rev"][:7], rev))
        for name, rev in entries:
            params, metrics = _params(rev), _metrics(rev)
            if rev.get("error") or "metrics/eval.json" not in metrics:  # failed, or never evaluated
                continue
            changed = {k: v for k, v in params.items() if base.get(k) != v}
            weights = encoder_weights(rev, params)  # not a parameter: never in `changed`
            out.append((name, {**params, "encode.weights": weights} if weights else params, changed, metrics))
    return out


def rows_from_exp_show(data: list[dict]) -> list[dict[str, str]]:
    """One table row (strings) per evaluated run."""
    rows = []
    for name, params, changed, metrics in runs(data):
        row = {"experiment": name,
               "changed": "; ".join(f"{k}={_short(v)}" for k, v in sorted(changed.items())) or "-",
               "encoder": encoder_name(params)}
        for header, paths, key, fmt in COLUMNS:
            found = [metrics.get(path, {}).get(key) for path in ((paths,) if isinstance(paths, str) else paths)]
            value = next((v for v in found if v is not None), None)
            row[header] = "-" if value is None else fmt.format(value)
        if row["STL"] != "-" and REFERENCE_KEY not in metrics["metrics/eval.json"]:
            row["STL"] += OLD_REFERENCE
        rows.append(row)
    return rows


def encoder_name(params: dict[str, Any]) -> str:
    """e.g. "sim_encoder cls 1a2b3c4" or "random-cnn grid2": the model's last path part, the
    feature (with its pooling grid), the weights' hash."""
    weights, feature = params.get("encode.weights"), params.get("encode.feature")
    if feature == "grid" and params.get("encode.grid") is not None:
        feature = f"grid{params['encode.grid']}"
    return f"{Path(str(params.get('encode.model'))).name} {feature}" + (f" {weights}" if weights else "")


def rung_of(params: dict[str, Any]) -> str | None:
    """The ladder rung a run's parameters make (see docs/studies.md), or None. Runs of a trainer with
    n-step targets (train.n_step > 1; commits before it have one-step targets) get rows of their own."""
    mode, reward = params.get("train.mode"), params.get("train.reward")
    n_step = int(params.get("train.n_step") or 1)
    trainer = f", {n_step}-step TD" if n_step > 1 else ""
    if mode == "state":
        return f"1: pose state + true reward (the learner alone{trainer})" if reward == "ground_truth" else None
    encoder = encoder_name(params)
    if mode == "map":
        lookahead = float(params.get("map.lookahead") or 0)  # commits before waypoints have none
        waypoints = f", waypoints {lookahead:g} m along the map's paths" if lookahead > 0 else ""
        tie = float(params.get("train.choice_tie_steps") or 0)  # commits before the tie-break have none
        toward = params.get("train.choice_tie_break") in ("auto", "toward_goal")
        way = "toward the goal" if toward else "forward"
        ties = f", the choice's ties within {tie:g} step{'s' * (tie != 1)} {way}" if tie > 0 else ""
        return (f"4: map poses (odometry + loop closures on {encoder}) + map reward, localized at run time"
                f"{trainer}{waypoints}{ties}")
    if reward == "ground_truth":
        return f"2: image ({encoder}) + true reward{trainer}"
    return f"3: image ({encoder}) + similarity reward (the method{trainer})"


def _cell(sr: float | None, stl: float | None, episodes: int | None, old_reference: bool, show_episodes: bool) -> str:
    text = f"{sr:.1%} / {stl:.1%}{OLD_REFERENCE if old_reference else ''}" if sr is not None and stl is not None else "-"
    return f"{text} ({episodes})" if show_episodes and sr is not None else text


def ladder_markdown(data: list[dict]) -> str:
    """The ladder (rows: baselines and rungs; columns: worlds; cells: SR / STL), the first run
    of each rung and world taken; the random and BC rows are the evaluations' own baselines of
    the rung-3 runs on the baseline encoder and of the rung-4 (map) runs."""
    cells: dict[tuple[str, str], tuple] = {}  # (row, world) -> (SR, STL, episodes)
    order: list[str] = []
    for _, params, changed, metrics in runs(data):
        rung = rung_of(params)
        if rung is None or set(changed) - LADDER_KEYS:
            continue
        ev, world = metrics["metrics/eval.json"], str(params.get("world.name"))
        rows = [(rung, "")]
        if rung[0] in "34" and not any(k.startswith("encode.") for k in changed):
            bc_input = encoder_name(params) if rung[0] == "3" else "the map poses"
            rows += [("random policy", "random_"), (f"BC (behaviour cloning on {bc_input})", "bc_")]
        for row, prefix in rows:
            if row not in order:
                order.append(row)
            cells.setdefault((row, world), (ev.get(f"{prefix}success_rate"), ev.get(f"{prefix}stl"),
                                            ev.get(f"{prefix}episodes", ev.get("episodes")), REFERENCE_KEY not in ev))
    worlds = [w for w in WORLDS if any(k[1] == w for k in cells)]
    order.sort(key=lambda r: (r[0].isdigit(), r[:1] if r[0].isdigit() else ""))  # baselines first, then rungs in order
    counts = {c[2] for c in cells.values()}
    lines = ["| | " + " | ".join(f"`{w}` SR / STL" for w in worlds) + " |", "|" + "---|" * (len(worlds) + 1)]
    for row in order:
        lines.append(f"| {row} | " + " | ".join(_cell(*cells.get((row, w), (None, None, None, False)), len(counts) > 1)
                                                for w in worlds) + " |")
    if len(counts) == 1:
        lines.append(f"\nEvery cell: {counts.pop()} evaluation episodes.")
    return "\n".join(lines + _notes("\n".join(lines))) + "\n"


def _notes(table: str) -> list[str]:
    return ["", OLD_REFERENCE_NOTE] if OLD_REFERENCE in table else []


def markdown(rows: list[dict[str, str]]) -> str:
    headers = ["experiment", "changed", "encoder"] + [c[0] for c in COLUMNS]
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(row[h] for h in headers) + " |" for row in rows]
    return "\n".join(lines + _notes("\n".join(lines))) + "\n"


def load_exp_show(path: Path | None, num: int = 1) -> list[dict]:
    """A saved `dvc exp show --json` (path), or its live output over the last `num` commits."""
    if path:
        text = path.read_text()
    else:
        text = subprocess.run(["dvc", "exp", "show", "--json", "-n", str(num)], check=True, capture_output=True, text=True,
                              cwd=Path(__file__).resolve().parents[1]).stdout
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SystemExit(f"{path or 'dvc exp show --json'}: not JSON ({exc})") from None
    if not isinstance(data, list):
        raise SystemExit(f"{path or 'dvc exp show --json'}: expected a JSON list of commits")
    return data


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", type=Path, help="a saved `dvc exp show --json` (default: run it)")
    ap.add_argument("--num", type=int, default=1,
                    help="experiments of the last NUM commits, for queues run on earlier commits (`dvc exp show -n`)")
    ap.add_argument("--docs", action="store_true", help=f"rewrite the exp-table and ladder blocks of {DOC} (see --out)")
    ap.add_argument("--readme", dest="docs", action="store_true", help=argparse.SUPPRESS)  # the old name of --docs
    ap.add_argument("--out", type=Path, default=DOC, help=f"with --docs, the markdown file holding the blocks (default {DOC})")
    ap.add_argument("--block", default=MARKER,
                    help=f"with --docs, the block for the experiment table; a block other than {MARKER} "
                         "(e.g. one day's saved runs) leaves the ladder block as it is (see --ladder-block)")
    ap.add_argument("--ladder-block", help=f"with --docs, the block for the ladder (default: {LADDER_MARKER} "
                                           f"when --block is {MARKER}, else none), e.g. one day's ladder")
    args = ap.parse_args()
    data = load_exp_show(args.json, args.num)
    table, ladder = markdown(rows_from_exp_show(data)), ladder_markdown(data)
    print(table, ladder, sep="\n")
    if args.docs:
        ladder_block = args.ladder_block or (LADDER_MARKER if args.block == MARKER else None)
        blocks = [(args.block, table)] + ([(ladder_block, ladder)] if ladder_block else [])
        for marker, text in blocks:
            replace_block(args.out, marker, text)
        print(f"{args.out}: {' and '.join(m for m, _ in blocks)} block(s) rewritten", file=sys.stderr)


if __name__ == "__main__":
    main()
