"""Worker processes and CPU threads: what the stages and benchmarks that spread work over cores share.

Standard library only (torch is imported by `limit_threads` when it sets a count).
"""

from __future__ import annotations

import multiprocessing
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from typing import TYPE_CHECKING, Iterator

if TYPE_CHECKING:
    from minav_core.config import Params


def limit_threads(params: "Params") -> None:
    """Use train.threads CPU threads for torch (0 = torch's default): on small shared CPUs,
    extra threads spin while descheduled and run many times slower."""
    if params.train.threads:
        import torch

        torch.set_num_threads(params.train.threads)


def usable_cores() -> int:
    """The CPU cores this process may run on (its affinity), at least 1."""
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
