"""What every stage shares: params loading and one-line failures."""

from __future__ import annotations

import functools
import json
import sys
from pathlib import Path
from typing import Callable

from minav_core.config import Params, ParamsError, load_params

# Errors that mean "bad input": reported as one line and exit code 1, no traceback.
USER_ERRORS: tuple[type[BaseException], ...] = (ParamsError, FileNotFoundError, ValueError)


def stage(fn: Callable) -> Callable:
    """Run a stage body; turn bad-input errors into one line on stderr and exit 1."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except USER_ERRORS as exc:
            print(f"error: {exc}", file=sys.stderr)
            raise SystemExit(1) from None

    return wrapper


def params_of(path: Path) -> Params:
    return load_params(path)


def limit_threads(params: Params) -> None:
    """Use train.threads CPU threads for torch (0 = torch's default): on small shared CPUs,
    extra threads spin while descheduled and run many times slower."""
    if params.train.threads:
        import torch

        torch.set_num_threads(params.train.threads)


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


def emb_path(name: str) -> Path:
    return Path("data/emb") / f"{name}.zarr"
