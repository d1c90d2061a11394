"""What every stage shares: params loading, one-line failures, metrics and the data paths.

Worker processes and threads (worker_pool, usable_cores, limit_threads) are minav_core/workers.py's,
re-exported here for the stages.
"""

from __future__ import annotations

import functools
import json
import os
import sys
from pathlib import Path
from typing import Callable

from minav_core.config import Params, ParamsError, load_params
from minav_core.workers import (  # the worker helpers, re-exported to the stages (`x as x`)
    die_with_dvc, limit_threads as limit_threads, usable_cores as usable_cores, worker_pool as worker_pool)

# Errors that mean "bad input" (or an unusable path): reported as one line and exit code 1, no traceback.
USER_ERRORS: tuple[type[BaseException], ...] = (ParamsError, OSError, ValueError)


def one_line(exc: BaseException) -> str:
    """The error as one line; an OSError from the system names its path ("data/x: Permission denied")."""
    if isinstance(exc, OSError) and exc.filename is not None:
        return f"{exc.filename}: {exc.strerror or exc}"
    return " ".join(str(exc).split())


def stage(fn: Callable) -> Callable:
    """Run a stage body; turn bad-input errors into one line on stderr and exit 1. Under DVC the
    stage's process dies with the `dvc` process that started it (no orphan writing on)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        if os.environ.get("DVC_STAGE"):  # set by DVC for every stage command it runs
            die_with_dvc()
        try:
            return fn(*args, **kwargs)
        except USER_ERRORS as exc:
            print(f"error: {one_line(exc)}", file=sys.stderr)
            raise SystemExit(1) from None

    return wrapper


def require_writable(*outputs: str | Path) -> None:
    """Fail at a stage's start, not after its computing, when an output cannot be written: a file is
    created and removed in the nearest existing folder of each output (an OSError names that folder)."""
    import tempfile

    for output in outputs:
        folder = Path(output).parent
        while not folder.exists() and folder != folder.parent:
            folder = folder.parent
        try:
            with tempfile.TemporaryFile(dir=folder):
                pass
        except OSError as exc:
            raise OSError(exc.errno, f"not writable ({exc.strerror})", str(folder)) from None


def params_of(path: Path) -> Params:
    return load_params(path)


def write_metrics(path: str | Path, metrics: dict) -> None:
    """Flat JSON scalars, written atomically so a kill never leaves half a file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(metrics, indent=2, sort_keys=True) + "\n")
    tmp.replace(path)


def shard_names(params: Params) -> list[str]:
    return params.shard_names()


DISTANCE_DIR = Path("data/distance")  # the distance stage's embedding (or "off"), read by train


def traj_path(name: str) -> Path:
    return Path("data/traj") / f"{name}.zarr"


STARTS_DIR = Path("data/starts")


def start_path(name: str) -> Path:
    return STARTS_DIR / f"{name}.json"


def emb_path(name: str) -> Path:
    return Path("data/emb") / f"{name}.zarr"
