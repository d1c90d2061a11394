"""What every stage shares: params loading and one-line failures."""

from __future__ import annotations

import functools
import json
import multiprocessing
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator

from minav_core.config import Params, ParamsError, load_params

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
            die_with_parent(os.getppid())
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


def limit_threads(params: Params) -> None:
    """Use train.threads CPU threads for torch (0 = torch's default): on small shared CPUs,
    extra threads spin while descheduled and run many times slower."""
    if params.train.threads:
        import torch

        torch.set_num_threads(params.train.threads)


def usable_cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def die_with_parent(parent: int) -> None:
    """On Linux, have the kernel kill this process when its parent (pid `parent`) dies
    (PR_SET_PDEATHSIG): a stage dies with its `dvc`, a worker with its stage, so a kill -9 leaves
    nothing writing on into a rerun's outputs."""
    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # 1 = PR_SET_PDEATHSIG
    if os.getppid() != parent or parent == 1:  # the parent died before the line above took effect
        os._exit(1)


@contextmanager
def worker_pool(processes: int) -> Iterator[ProcessPoolExecutor]:
    """Spawned worker processes (fresh interpreters: no forked torch threads) that die with the
    stage; on an error in the stage's own work the workers are killed at once instead of awaited.
    Each task limits its own threads (limit_threads): a worker per core, one thread each."""
    pool = ProcessPoolExecutor(processes, mp_context=multiprocessing.get_context("spawn"),
                               initializer=die_with_parent, initargs=(os.getpid(),))
    try:
        yield pool
    except BaseException:
        for child in multiprocessing.active_children():
            child.kill()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()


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
