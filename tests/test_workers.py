"""minav_core.workers.worker_pool: the workers die with the stage's process (a kill -9 of a stage must
leave no worker running on, to write into a rerun's outputs)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

STAGE = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from minav_core.workers import worker_pool
    from tests.test_workers import record_pid_then_sleep

    with worker_pool(1) as pool:
        pool.submit(record_pid_then_sleep, Path(sys.argv[1])).result()
""")


def record_pid_then_sleep(path: Path) -> None:
    path.write_text(str(os.getpid()))
    time.sleep(120)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return Path(f"/proc/{pid}/stat").exists() and Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"


def survives_its_parent(code: str, pid_file: Path) -> bool:
    """Run `code` (argv[1]: `pid_file`) in a child process; once the process it starts has written
    its pid to `pid_file`, kill the child: whether that process is still alive 30 s later."""
    parent = subprocess.Popen([sys.executable, "-c", code, str(pid_file)], cwd=ROOT,
                              env={**os.environ, "PYTHONPATH": str(ROOT)})
    deadline = time.time() + 120
    while not pid_file.exists() or not pid_file.read_text():
        assert time.time() < deadline and parent.poll() is None, "the process under test never started"
        time.sleep(0.1)
    child = int(pid_file.read_text())
    assert _alive(child)
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait()
    deadline = time.time() + 30
    while _alive(child) and time.time() < deadline:
        time.sleep(0.1)
    alive = _alive(child)
    if alive:
        os.kill(child, signal.SIGKILL)
    return alive


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_workers_die_with_a_killed_stage(tmp_path):
    assert not survives_its_parent(STAGE, tmp_path / "worker.pid"), "a worker outlived its killed stage"
