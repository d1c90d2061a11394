"""The README's headline table, generated from the last run's metrics (never typed).

    python scripts/headline.py            # rewrite the block between the headline markers of README.md
    python scripts/headline.py --check    # exit 1 when README.md's block differs from what the metrics give

The block sits between `<!-- headline:start -->` and `<!-- headline:end -->`; nothing else in the
README is touched. It is made from metrics/eval.json (held-out and tuning task sets, the arrival
decision, the baselines), metrics/fqe.json (the selected checkpoint) and metrics/map.json (the
map's error), with the world and data budget read from params.yaml. A key or file that is missing
prints "-". Beside our figures stand the paper's Table I rows for two hours of data (DINOv3 ViT-S
and ViT-L, mean ± standard deviation over 5 rounds of 8 goals on a real robot).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

START, END = "<!-- headline:start -->", "<!-- headline:end -->"
WORLDS = ["simple", "standard", "complex"]  # the paper's three buildings, in its column order

# MINav paper, Table I, "Ours (Extended, 2h)": per world (SR %, sd, time s, sd, STL %, sd)
PAPER = {
    "DINOv3 ViT-S": {"simple": (95, 7, 8, 1, 85, 7), "standard": (88, 9, 16, 3, 66, 11),
                     "complex": (58, 14, 27, 3, 48, 12)},
    "DINOv3 ViT-L": {"simple": (100, 0, 7, 3, 92, 11), "standard": (85, 6, 15, 3, 68, 11),
                     "complex": (85, 10, 21, 4, 66, 10)},
}

# (label, key in eval.json) of the arrival table: the policy's own stop decision on the held-out tasks
ARRIVAL = [
    ("SPL", "spl"),
    ("arrival precision", "arrival_precision"),
    ("arrival recall", "arrival_recall"),
    ("false stops", "false_stop_rate"),
    ("missed stops", "missed_stop_rate"),
    ("passed through the goal (privileged diagnostic)", "passthrough_success_rate"),
]
BASELINES = [("random policy", "random_"), ("behaviour cloning", "bc_"),
             ("pure pursuit on the same map, no learning", "pursuit_")]


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value):
        return None
    return float(value)


def rate(value: Any) -> str:
    v = _number(value)
    return "-" if v is None else f"{v:.1%}"


def seconds(value: Any) -> str:
    v = _number(value)
    return "-" if v is None else f"{v:.1f} s"


def cell(metrics: dict, prefix: str = "") -> str:
    """SR / STL / mean time of successes, from keys `{prefix}success_rate`, `{prefix}stl`, `{prefix}mean_time_s`."""
    return " / ".join([rate(metrics.get(f"{prefix}success_rate")), rate(metrics.get(f"{prefix}stl")),
                       seconds(metrics.get(f"{prefix}mean_time_s"))])


def paper_cell(row: tuple) -> str:
    sr, sr_sd, time, time_sd, stl, stl_sd = row
    return f"{sr} ± {sr_sd}% / {stl} ± {stl_sd}% / {time} ± {time_sd} s"


def hours_text(hours: float | None) -> str:
    if hours is None:
        return "the robot-hours of params.yaml"
    words = {1.0: "one robot-hour", 2.0: "two robot-hours", 3.0: "three robot-hours"}
    return words.get(hours, f"{hours:g} robot-hours")


def block(metrics: dict[str, dict], world: str = "standard", hours: float | None = 2.0) -> str:
    """The markdown between the markers. `metrics`: {"eval": eval.json, "fqe": fqe.json, "map": map.json},
    any of them missing or partial."""
    ev, fqe, mp = (metrics.get(k) or {} for k in ("eval", "fqe", "map"))
    worlds = WORLDS + ([world] if world not in WORLDS else [])

    def row(label: str, ours: str) -> str:
        return f"| {label} | " + " | ".join(ours if w == world else "" for w in worlds) + " |"

    episodes = _number(ev.get("episodes"))
    n = f", {episodes:.0f} episodes" if episodes is not None else ""
    lines = [
        "| SR / STL / mean time of successes | " + " | ".join(f"`{w}`" for w in worlds) + " |",
        "|---|" + "---|" * len(worlds),
        row(f"**MINav here**, {hours_text(hours)}: held-out tasks, the policy declares arrival itself, "
            f"simulated wheel odometry{n}", f"**{cell(ev)}**"),
        row("MINav here, the tuning task set", cell(ev, "tuning_")),
    ]
    for encoder, rows in PAPER.items():
        lines.append(f"| the paper, Table I, 2 h, {encoder} (real robot) | "
                     + " | ".join(paper_cell(rows[w]) if w in rows else "" for w in worlds) + " |")
    for label, prefix in BASELINES:
        if prefix == "pursuit_" and not any(k.startswith(prefix) for k in ev):
            continue  # a baseline this evaluation does not run
        lines.append(row(f"{label} (here, same tasks)", cell(ev, prefix)))
    lines += ["", "| held-out tasks | " + " | ".join(label for label, _ in ARRIVAL) + " |",
              "|---|" + "---|" * len(ARRIVAL),
              "| MINav here | " + " | ".join(rate(ev.get(key)) for _, key in ARRIVAL) + " |", ""]
    step, error = _number(fqe.get("selected_step")), _number(mp.get("map_error_median_m"))
    facts = []
    if step is not None:
        facts.append(f"FQE selected the checkpoint of step {step:,.0f}")
    if error is not None:
        facts.append(f"the map's frames lie a median {error:.2f} m from the truth (measured, never read by the method)")
    if facts:
        text = "; ".join(facts)
        lines += [text[0].upper() + text[1:] + ".", ""]
    lines += ["The paper's rows: a real quadruped in three real rooms, 5 rounds of 8 goals (mean ± sd), arrival "
              "by a similarity threshold checked by hand, STL against a teleoperated time. Ours: simulated rooms "
              "named after them, STL and SPL against the shortest path at full speed.", ""]
    lines.append("Generated by `python scripts/headline.py` from metrics/eval.json, metrics/fqe.json and "
                 "metrics/map.json (\"-\": not in this checkout's metrics).")
    return "\n".join(lines) + "\n"


def replace_block(text: str, body: str) -> str:
    """README text with the headline block replaced by body; the rest is left byte for byte."""
    if START not in text or END not in text or text.index(START) > text.index(END):
        raise ValueError(f"markers {START} ... {END} not found")
    head, rest = text.split(START, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{START}\n{body.rstrip()}\n{END}{tail}"


def read_json(path: Path) -> dict:
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        return {}
    except json.JSONDecodeError as exc:
        raise SystemExit(f"{path}: not JSON ({exc})") from None
    return data if isinstance(data, dict) else {}


def setting(params: Path) -> tuple[str, float | None]:
    """(world.name, robot-hours of collect.shards) from params.yaml; ("standard", None) without it."""
    try:
        import yaml

        raw = yaml.safe_load(params.read_text()) or {}
    except FileNotFoundError:
        return "standard", None
    world = str((raw.get("world") or {}).get("name", "standard"))
    shards = (raw.get("collect") or {}).get("shards") or []
    shards = shards.values() if isinstance(shards, dict) else shards  # the mapping form name -> {seed, minutes}
    minutes = sum(float(s.get("minutes", 0)) for s in shards if isinstance(s, dict))
    return world, (minutes / 60 if minutes else None)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true", help="exit 1 if the README's block differs from the metrics'")
    ap.add_argument("--readme", type=Path, default=Path("README.md"))
    ap.add_argument("--metrics", type=Path, default=Path("metrics"), help="folder of eval.json, fqe.json, map.json")
    ap.add_argument("--params", type=Path, default=Path("params.yaml"))
    args = ap.parse_args(argv)
    metrics = {name: read_json(args.metrics / f"{name}.json") for name in ("eval", "fqe", "map")}
    world, hours = setting(args.params)
    text = args.readme.read_text()
    try:
        new = replace_block(text, block(metrics, world, hours))
    except ValueError as exc:
        raise SystemExit(f"{args.readme}: {exc}") from None
    if args.check:
        if new != text:
            print(f"{args.readme}: the headline block differs from {args.metrics}/ "
                  "(run `python scripts/headline.py`)", file=sys.stderr)
            return 1
        return 0
    if new != text:
        args.readme.write_text(new)
    print(f"{args.readme}: headline block {'rewritten' if new != text else 'already up to date'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
