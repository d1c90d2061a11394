"""Kill `dvc repro` at random points on a small config; the rerun must end with the same bytes.

In a temporary repository with the pipeline's code and tests/pipeline_params.py's tiny params:
an uninterrupted `dvc repro` gives the reference (every file under data/). Each trial then
starts `dvc repro -f`, kills it with SIGKILL at a uniformly drawn moment of the reference run's
duration (either the whole process tree, or `dvc` alone, whose stage must then die by itself),
and reruns `dvc repro --no-run-cache` (the killed stage computes again instead of DVC restoring
it from its run cache). A trial passes when no process of the killed run outlives it, the rerun
leaves data/ byte-identical to the reference, no `*.tmp` is left anywhere and `dvc status` is
clean. Exit status 1 when a trial fails.

    MUJOCO_GL=egl .venv/bin/python benchmarks/reliability.py --trials 3 --seed 0
"""

from __future__ import annotations

import argparse
import hashlib
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.dvc_repo import alive_in_group, env, make_repo, ran_stages, run  # noqa: E402
from tests.pipeline_params import tiny_params  # noqa: E402

ORPHAN_WAIT_S = 30  # how long the killed run's processes may take to die


def data_digest(repo: Path) -> dict[str, str]:
    """sha256 of every file under data/ (relative path -> digest)."""
    root = repo / "data"
    return {p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def leftovers(repo: Path) -> list[str]:
    """Temporaries anywhere in the work tree (DVC's and git's own folders aside)."""
    return sorted(p.relative_to(repo).as_posix() for p in repo.rglob("*.tmp")
                  if p.relative_to(repo).parts[0] not in {".dvc", ".git"})


def killed_run(repo: Path, after_s: float, dvc_only: bool) -> tuple[str, list[int]]:
    """Start `dvc repro -f`, SIGKILL it after `after_s` seconds: (the stage it was running, survivors)."""
    log = repo / "killed.log"
    with log.open("w") as out:
        proc = subprocess.Popen(["dvc", "repro", "-f"], cwd=repo, env=env(), stdout=out, stderr=subprocess.STDOUT,
                                start_new_session=True)
        time.sleep(after_s)
        if dvc_only:
            os.kill(proc.pid, signal.SIGKILL)
        else:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    deadline = time.time() + ORPHAN_WAIT_S
    while alive_in_group(proc.pid) and time.time() < deadline:
        time.sleep(0.2)
    survivors = alive_in_group(proc.pid)
    if survivors:
        os.killpg(proc.pid, signal.SIGKILL)
    started = [line.split("'")[1] for line in log.read_text().splitlines() if line.startswith("Running stage '")]
    log.unlink()
    return (started[-1] if started else "-"), survivors


def trial(repo: Path, reference: dict[str, str], after_s: float, dvc_only: bool) -> tuple[str, list[str]]:
    """One killed run and its rerun: (the stage killed, what went wrong)."""
    stage, survivors = killed_run(repo, after_s, dvc_only)
    problems = [f"processes {survivors} outlived the killed dvc repro"] if survivors else []
    rerun = run(repo, "dvc", "repro", "--no-run-cache", check=False)
    if rerun.returncode != 0:
        return stage, problems + [f"the rerun failed: {rerun.stderr.strip().splitlines()[-1:]}"]
    digest = data_digest(repo)
    changed = sorted(k for k in reference.keys() | digest.keys() if reference.get(k) != digest.get(k))
    if changed:
        problems.append(f"{len(changed)} files under data/ differ from the uninterrupted run: {changed[:5]}")
    if leftovers(repo):
        problems.append(f"temporaries left: {leftovers(repo)}")
    status = run(repo, "dvc", "status", check=False).stdout.strip()
    if status != "Data and pipelines are up to date.":
        problems.append(f"dvc status after the rerun: {status.splitlines()[:3]}")
    return stage, problems


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0, help="seeds the kill moments and kinds")
    args = parser.parse_args()
    rng = random.Random(args.seed)
    with tempfile.TemporaryDirectory(prefix="minav-reliability-") as tmp:
        repo = make_repo(Path(tmp), tiny_params())
        t0 = time.perf_counter()
        ran = ran_stages(run(repo, "dvc", "repro").stdout)
        duration = time.perf_counter() - t0
        reference = data_digest(repo)
        print(f"uninterrupted dvc repro: {len(ran)} stages in {duration:.0f} s, {len(reference)} files under data/")
        print("| trial | killed after (s) | killed | stage running | result |\n|---|---|---|---|---|")
        failed = 0
        for k in range(args.trials):
            after_s, dvc_only = rng.uniform(0.05, 0.95) * duration, rng.random() < 0.5
            stage, problems = trial(repo, reference, after_s, dvc_only)
            failed += bool(problems)
            print(f"| {k} | {after_s:.1f} | {'dvc alone' if dvc_only else 'process tree'} | {stage} | "
                  f"{'; '.join(problems) or 'same bytes, nothing left'} |", flush=True)
    raise SystemExit(1 if failed else 0)


if __name__ == "__main__":
    main()
