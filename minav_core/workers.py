"""Worker processes and CPU threads: what the stages and benchmarks that spread work over cores share.

Standard library only (torch is imported by `limit_threads` when it sets a count).
"""

from __future__ import annotations

import multiprocessing
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from pathlib import Path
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


SHELLS = {"sh", "dash", "bash", "zsh", "ksh", "mksh", "fish"}


def die_with_dvc() -> None:
    """die_with_parent for a stage, whose parent may be the shell that `dvc` runs its command in
    (dash does not exec a `-c` command, and outlives a killed `dvc`): the stage also watches the
    first ancestor that is no shell and kills itself when that process ends."""
    parent = os.getppid()
    die_with_parent(parent)
    ancestor, above = parent, _parent_of(parent)
    while _command_name(ancestor) in SHELLS and above > 1:
        ancestor, above = above, _parent_of(above)
    if ancestor != parent and hasattr(os, "pidfd_open"):
        _kill_self_when_ends(ancestor)


def _kill_self_when_ends(pid: int) -> None:
    import select
    import signal
    import threading

    try:
        fd = os.pidfd_open(pid)
    except ProcessLookupError:  # it ended already
        os.kill(os.getpid(), signal.SIGKILL)
        return

    def watch() -> None:
        select.select([fd], [], [])  # a pidfd turns readable when its process ends
        os.kill(os.getpid(), signal.SIGKILL)

    threading.Thread(target=watch, name=f"die-with-{pid}", daemon=True).start()


def _command_name(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/comm").read_text().strip()
    except OSError:
        return ""


def _parent_of(pid: int) -> int:
    try:  # /proc/<pid>/stat: "pid (comm) state ppid ..."
        return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
    except (OSError, IndexError, ValueError):
        return 0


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
