"""stages.common.worker_pool: the workers die with the stage's process (a kill -9 of a stage must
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
    from stages.common import worker_pool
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


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_workers_die_with_a_killed_stage(tmp_path):
    pid_file = tmp_path / "worker.pid"
    stage = subprocess.Popen([sys.executable, "-c", STAGE, str(pid_file)], cwd=ROOT,
                             env={**os.environ, "PYTHONPATH": str(ROOT)})
    deadline = time.time() + 120
    while not pid_file.exists() or not pid_file.read_text():
        assert time.time() < deadline and stage.poll() is None, "the worker never started"
        time.sleep(0.1)
    worker = int(pid_file.read_text())
    assert _alive(worker)
    os.kill(stage.pid, signal.SIGKILL)
    stage.wait()
    deadline = time.time() + 30
    while _alive(worker) and time.time() < deadline:
        time.sleep(0.1)
    alive = _alive(worker)
    if alive:
        os.kill(worker, signal.SIGKILL)
    assert not alive, "a worker outlived its killed stage"
