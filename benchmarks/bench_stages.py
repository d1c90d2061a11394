"""Wall time of every pipeline stage, a no-op rerun, and the stage-timing table of docs/benchmarks.md.

    python benchmarks/bench_stages.py                 # dvc repro -f, then 3 no-op dvc repro
    python benchmarks/bench_stages.py --docs          # ... and rewrite the table in docs/benchmarks.md

Run from the repository root with the project's environment on PATH (`make install`). It
forces the whole default pipeline (`dvc repro -f`), timestamps each "Running stage" line
as DVC prints it (so a stage's time includes DVC's own hashing and caching of its outputs),
then times `dvc repro` with nothing to do. The table is written to
benchmarks/results/stages.md with the machine it ran on; `--docs` also replaces the block
between the stage-timing markers in docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import describe_machine, replace_block  # noqa: E402

RESULTS = Path("benchmarks/results/stages.md")
MARKER = "stage-timings"
DOC = Path("docs/benchmarks.md")  # holds the stage-timing block
RUNNING = re.compile(r"^Running stage '([^']+)'")


def timed_repro(args: list[str]) -> tuple[list[tuple[str, float]], float]:
    """Run `dvc repro ARGS`, streaming its output; (stage, seconds) in run order, total seconds."""
    t0 = time.perf_counter()
    marks: list[tuple[str, float]] = []
    bin_dir = str(Path(sys.executable).parent)  # the environment's dvc and minav, as `make` puts them on PATH
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "PATH": bin_dir + os.pathsep + os.environ["PATH"]}
    proc = subprocess.Popen(["dvc", "repro", *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    assert proc.stdout is not None
    for line in proc.stdout:
        sys.stdout.write(line)
        if m := RUNNING.match(line.strip()):
            marks.append((m.group(1), time.perf_counter()))
    if proc.wait() != 0:
        raise SystemExit(f"dvc repro {' '.join(args)} failed (exit {proc.returncode})")
    end = time.perf_counter()
    bounds = [t for _, t in marks[1:]] + [end]
    return [(name, b - t) for (name, t), b in zip(marks, bounds)], end - t0


def table(stages: list[tuple[str, float]], total: float, noop: list[float]) -> str:
    rows = ["| stage | wall (s) |", "|---|---|"]
    rows += [f"| {name} | {sec:.1f} |" for name, sec in stages]
    rows.append(f"| **whole pipeline** (`dvc repro -f`) | **{total:.1f}** ({total / 60:.1f} min) |")
    rows.append(f"| no-op `dvc repro` (median of {len(noop)}) | {statistics.median(noop):.2f} |")
    return f"Measured {time.strftime('%Y-%m-%d')} on {describe_machine()}.\n\n" + "\n".join(rows) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--docs", action="store_true", help=f"also rewrite the stage-timing block of {DOC}")
    ap.add_argument("--readme", dest="docs", action="store_true", help=argparse.SUPPRESS)  # the old name of --docs
    ap.add_argument("--noop-repeats", type=int, default=3)
    args = ap.parse_args()
    stages, total = timed_repro(["-f"])
    noop = [timed_repro([])[1] for _ in range(args.noop_repeats)]
    text = table(stages, total, noop)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(text)
    print("\n" + text)
    if args.docs:
        replace_block(DOC, MARKER, text)
        print(f"{DOC}: {MARKER} block rewritten")


if __name__ == "__main__":
    main()
