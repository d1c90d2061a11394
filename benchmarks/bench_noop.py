"""A no-op `dvc repro` with DVC's YAML parser in C (ruamel.yaml.clib) against pure Python.

    python benchmarks/bench_noop.py --rounds 5

Run in a workspace whose pipeline is up to date. DVC parses params.yaml once per stage and
dvc.yaml / dvc.lock several times per run; ruamel.yaml takes its C parser when
`_ruamel_yaml` (ruamel.yaml.clib) imports. Each round runs `dvc repro` twice in fresh
interpreters, once as installed and once with the C parser hidden (`ruamel.yaml.main.CParser =
None`, the pure-Python path), in alternating order; prints both medians and their ratio.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import describe_machine  # noqa: E402

RUN = "import sys, ruamel.yaml.main as m\n{hide}from dvc.cli import main\nsys.exit(main(['repro']))\n"
VARIANTS = {"C parser": RUN.format(hide=""), "pure Python": RUN.format(hide="m.CParser = None\n")}


def timed(code: str) -> float:
    env = {**os.environ, "PATH": str(Path(sys.executable).parent) + os.pathsep + os.environ["PATH"]}
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    seconds = time.perf_counter() - t0
    if out.returncode != 0 or "Running stage" in out.stdout:
        raise SystemExit(f"dvc repro was not a no-op here (exit {out.returncode}):\n{out.stdout[-2000:]}{out.stderr[-2000:]}")
    return seconds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    try:
        import _ruamel_yaml  # noqa: F401
    except ImportError:
        raise SystemExit("ruamel.yaml.clib is not installed: nothing to compare (pip install ruamel.yaml.clib)") from None
    times: dict[str, list[float]] = {name: [] for name in VARIANTS}
    for r in range(args.rounds):
        for name in (list(VARIANTS) if r % 2 == 0 else list(VARIANTS)[::-1]):
            times[name].append(timed(VARIANTS[name]))
    print(f"no-op dvc repro, {args.rounds} rounds, {describe_machine()}")
    med = {name: statistics.median(v) for name, v in times.items()}
    for name, v in times.items():
        print(f"{name:12s} median {med[name]:.2f} s (rounds: {', '.join(f'{x:.2f}' for x in v)})")
    print(f"C parser / pure Python: {med['C parser'] / med['pure Python']:.2f}x")


if __name__ == "__main__":
    main()
