"""Run Python as on a robot-side install (`pip install minav`, no `pipeline` extra): the pipeline's
packages are hidden as if not installed, so `importlib.util.find_spec` finds none of them and
importing one raises ModuleNotFoundError (an ImportError). The finder hides rather than raises
because transformers and torch probe optional packages with find_spec, which must answer "absent".

    python tests/_robot_side.py [--allow PKG,...] -c CODE
    python tests/_robot_side.py [--allow PKG,...] -m MODULE ARGS...

`robot_side(args, cwd)` runs it in a subprocess on this checkout's code (PYTHONPATH), offline.
"""

from __future__ import annotations

import importlib.machinery
import os
import runpy
import subprocess
import sys
from importlib.metadata import DistributionFinder
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PIPELINE_ONLY = frozenset({"mujoco", "zarr", "numcodecs", "dvc", "dvclive", "pandas", "scipy", "matplotlib",
                           "rosbags", "gto", "rclpy"})


class HiddenPackages:
    """sys.path's own finder, blind to the hidden top-level packages."""

    hidden: frozenset[str] = PIPELINE_ONLY

    @classmethod
    def find_spec(cls, name, path=None, target=None):
        if name.partition(".")[0] in cls.hidden:
            return None
        return importlib.machinery.PathFinder.find_spec(name, path, target)

    @classmethod
    def find_distributions(cls, context=None):
        """Installed packages' metadata (importlib.metadata), without the hidden ones."""
        found = importlib.machinery.PathFinder.find_distributions(context or DistributionFinder.Context())
        return (d for d in found if (d.metadata["Name"] or "").lower().replace("-", "_") not in cls.hidden)

    @staticmethod
    def invalidate_caches() -> None:
        importlib.machinery.PathFinder.invalidate_caches()


def robot_side(args: list[str], cwd: Path, allow: tuple[str, ...] = (), env: dict | None = None) -> subprocess.CompletedProcess:
    """This script in a subprocess from `cwd` (outside the repository), offline, one torch thread;
    `allow`: hidden packages to leave visible (e.g. scipy: the map-mode extra), `env`: more variables."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "HF_HUB_OFFLINE": "1", "OMP_NUM_THREADS": "1", **(env or {})}
    allowed = ["--allow", ",".join(allow)] if allow else []
    return subprocess.run([sys.executable, str(Path(__file__).resolve()), *allowed, *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)


def main(argv: list[str]) -> None:
    if argv[0] == "--allow":
        HiddenPackages.hidden = PIPELINE_ONLY - set(argv[1].split(","))
        argv = argv[2:]
    sys.meta_path[:] = [HiddenPackages if f is importlib.machinery.PathFinder else f for f in sys.meta_path]
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != ROOT / "tests"]  # not this folder
    mode, target, *rest = argv
    try:
        if mode == "-m":
            sys.argv = [target, *rest]
            runpy.run_module(target, run_name="__main__", alter_sys=True)
        else:
            sys.argv = ["-c", *rest]
            exec(compile(target, "<robot-side>", "exec"), {"__name__": "__main__"})
    finally:
        leaked = sorted({m.partition(".")[0] for m in sys.modules} & HiddenPackages.hidden)
        if leaked:
            print(f"robot-side: imported {', '.join(leaked)}", file=sys.stderr)
            sys.stderr.flush()
            os._exit(3)


if __name__ == "__main__":
    main(sys.argv[1:])
