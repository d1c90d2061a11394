"""Throwaway clones of this repository for benchmarks that run the whole pipeline under a profile.

Each clone uses this checkout's venv and DVC cache, so stages that already ran anywhere come back
from the run-cache instead of computing again.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from minav_core.params_profile import apply_profile, merge  # noqa: E402


def run(cmd: list[str], cwd: Path) -> None:
    env = os.environ | {"PATH": f"{ROOT / '.venv/bin'}{os.pathsep}{os.environ['PATH']}", "MUJOCO_GL": "egl"}
    print(f"[{cwd.name}] {' '.join(cmd)}", flush=True)
    subprocess.run(cmd, cwd=cwd, env=env, check=True)


def clone(path: Path) -> Path:
    """A clone of ROOT's HEAD that uses ROOT's venv and DVC cache."""
    if not path.exists():
        run(["git", "clone", "--quiet", str(ROOT), str(path)], ROOT)
        (path / ".venv").symlink_to(ROOT / ".venv")
        run(["dvc", "cache", "dir", "--local", str(ROOT / ".dvc/cache")], path)
    return path


def head(repo: Path) -> str:
    return subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo, text=True, capture_output=True).stdout.strip()


def profile(repo: Path, overlay: dict) -> None:
    """Writes overlay into repo's params.yaml (as `minav profile` does)."""
    path = repo / "bench_profile.yaml"
    path.write_text(yaml.safe_dump(overlay))
    apply_profile(path, repo / "params.yaml")


def nested(keys: list[str], value) -> dict:
    """["a", "b"], v -> {"a": {"b": v}}."""
    return {keys[0]: nested(keys[1:], value) if len(keys) > 1 else value}


def parse_sets(items: list[str]) -> dict:
    """["map.closure_sigma_start=10", ...] -> the overlay {"map": {"closure_sigma_start": 10}, ...}."""
    sets: dict = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise SystemExit(f"--set {item!r}: expected KEY=VALUE with a dotted params.yaml key")
        merge(sets, nested(key.split("."), yaml.safe_load(value)))
    return sets


def keep_eval(repo: Path, kept: Path, label: str, figures: tuple[str, ...]) -> dict:
    """repo's metrics/eval.json, copied to `kept` and printed under label; returns its figures."""
    metrics = json.loads((repo / "metrics/eval.json").read_text())
    kept.write_text(json.dumps(metrics, indent=1))
    print(f"{label}: " + ", ".join(f"{k} {metrics[k]:.3f}" for k in figures), flush=True)
    return {k: metrics[k] for k in figures}


def seed_means(table: dict[str, dict[int, dict]], figures: tuple[str, ...]) -> dict[str, dict]:
    """{row: {seed: {figure: value}}} -> {row: {figure: mean over seeds}}."""
    return {row: {k: sum(r[k] for r in runs.values()) / len(runs) for k in figures} for row, runs in table.items()}
