"""Regenerate tests/assets/default_policy: the artifact `dvc repro` ships on the default params.yaml,
at tiny sizes.

    python scripts/make_test_asset.py [--out tests/assets/default_policy] [--minutes 4] [--steps 300]

The pipeline makes it: the repository's dvc.yaml, stages and core are copied into a temporary
DVC project (no git) whose params.yaml is this checkout's with a short collect (one shard of
`--minutes`), `--steps` training steps and small distance and FQE fits, and `dvc repro ship` runs
there. Everything else (world, camera, robot, encoder, train.mode, the architecture, the run-time
settings) is the default's. The shipped data/select/policy/ is copied to `--out` without its
encoder/ folder, which is the package's own encoder byte for byte (checked): the asset names it
by its package path (config.json encoder.id), which resolves from any folder, and stays small.
About 3 minutes on one core.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # this checkout's minav_core, whichever one is installed
COPY = ["dvc.yaml", ".dvcignore", "minav_core", "stages", "params.yaml"]


def tiny(params: dict, minutes: float, steps: int) -> dict:
    """The default params with the sizes that cost time made small; nothing the artifact runs by."""
    params["collect"]["shards"] = {"s0": {"seed": 0, "minutes": minutes}}
    params["ingest"]["shards"] = {}
    params["distance"]["steps"] = 50  # off in map mode; small should the default turn to image mode
    params["train"].update(steps=steps, save_every=max(1, steps // 2))
    params["fqe"].update(steps=50, anchor_steps=50, members=2, start_states=64, eval_goals=16, measure_sr=False)
    return params


def run(cmd: list[str], cwd: Path) -> None:
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
           "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    out = subprocess.run(cmd, cwd=cwd, env=env)
    if out.returncode != 0:
        raise SystemExit(f"error: `{' '.join(cmd)}` failed in {cwd} (exit code {out.returncode})")


def strip_package_encoder(policy: Path) -> None:
    """Drop the artifact's encoder/ folder when it is the installed package's encoder (the id the
    config names resolves to the same files); refuse any other encoder, which the asset must carry."""
    from minav_core.checkpoint import read_config, write_config
    from minav_core.encoders.digest import file_digests

    config = read_config(policy)
    info = config.get("encoder") or {}
    if not info.get("bundle"):
        return
    package = ROOT / info["id"]
    if not package.is_dir() or file_digests(package) != info.get("files"):
        raise SystemExit(f"error: {policy}: its encoder '{info['id']}' is not this package's own encoder: "
                         "the asset would have to carry it (encoder/)")
    shutil.rmtree(policy / info["bundle"])
    write_config(policy, config | {"encoder": {k: v for k, v in info.items() if k != "bundle"}})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=ROOT / "tests/assets/default_policy")
    ap.add_argument("--minutes", type=float, default=4.0, help="minutes of the one collected shard")
    ap.add_argument("--steps", type=int, default=300, help="training steps")
    ap.add_argument("--keep", action="store_true", help="keep the temporary project (its path is printed)")
    args = ap.parse_args()

    work = Path(tempfile.mkdtemp(prefix="minav-asset-"))
    try:
        for name in COPY:
            src = ROOT / name
            if src.is_dir():
                shutil.copytree(src, work / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
            else:
                shutil.copy(src, work / name)
        params = tiny(yaml.safe_load((ROOT / "params.yaml").read_text()), args.minutes, args.steps)
        (work / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
        run(["dvc", "init", "--no-scm", "-q"], work)
        run(["dvc", "repro", "ship"], work)
        shipped = work / "data/select/policy"
        staged = work / "asset"
        shutil.copytree(shipped, staged)
        strip_package_encoder(staged)
        if args.out.exists():
            shutil.rmtree(args.out)
        shutil.copytree(staged, args.out)
        size = sum(p.stat().st_size for p in args.out.rglob("*") if p.is_file())
        print(f"make_test_asset: {args.out} ({size / 1e6:.1f} MB) from {work}")
    finally:
        if args.keep:
            print(f"make_test_asset: the project is kept in {work}")
        else:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
