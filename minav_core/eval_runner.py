"""Scoring policies spread over worker processes: what the evaluate, fqe-select and fqe-audit stages (and the
benchmarks that time them) run.

- `policy_specs`: the evaluate stage's policies (the shipped one and its baselines).
- `run_policies`: policies (evaluate.PolicySpec) on a simulated task set, in chunks of
  evaluate.batch episodes spread over single-threaded spawned workers; each worker builds its
  Evaluator and prepared policies once and reuses them for its later chunks.
- `score_all`: the FQE scores of a training run's checkpoints (fqe.score_checkpoints), the
  checkpoints shared out over processes.

Every episode and every FQE fit is seeded on its own: the results do not depend on the split.
"""

from __future__ import annotations

import time
from concurrent.futures import as_completed
from pathlib import Path
from typing import Callable

from minav_core.config import load_params
from minav_core.workers import limit_threads, worker_pool

_PROCESS_CACHE: dict = {}  # per process: its Evaluators and prepared policies, built once, reused by its chunks


def _run_chunk(params: Path, seed: int, spec, chunk: int, episodes: int | None):
    """(name, ChunkResult) of one chunk of one policy spec on the first `episodes` tasks (None:
    all) of task set `seed`, in whichever process runs it."""
    from minav_core.evaluate import Evaluator

    if (params, seed) not in _PROCESS_CACHE:
        p = load_params(params)
        limit_threads(p)
        _PROCESS_CACHE[(params, seed)] = Evaluator(p, seed)
    evaluator = _PROCESS_CACHE[(params, seed)]
    key = (params, seed, spec.key())
    if key not in _PROCESS_CACHE:
        _PROCESS_CACHE[key] = evaluator.prepared(spec)
    return spec.name, evaluator.chunks(_PROCESS_CACHE[key], [chunk], episodes=episodes)[0]


def run_policies(params: Path, runs: list, processes: int, seed: int | None = None,
                 done: Callable[[str], None] = lambda name: None, episodes: dict[str, int] | None = None) -> dict:
    """{name: EvalResult} of each PolicySpec on task set `seed` (default: evaluate.seed): their
    chunks in order, up to `processes` at once, each single-threaded in a spawned process;
    `done(name)` after each chunk. `episodes[name]`: that policy runs only the first so many
    tasks (with a multiple of evaluate.batch, the same episodes as in a run of all)."""
    from minav_core.evaluate import assemble, make_tasks, n_chunks
    from minav_core.sim.world import World

    p = load_params(params)
    seed = p.evaluate.seed if seed is None else seed
    tasks = make_tasks(World.from_config(p.world), p, seed)
    heads = {spec.name: tasks.head((episodes or {}).get(spec.name)) for spec in runs}
    jobs = [(params, seed, spec, k, len(heads[spec.name])) for spec in runs for k in range(n_chunks(p, heads[spec.name]))]
    chunks: dict[str, list] = {spec.name: [] for spec in runs}
    if processes <= 1 or len(jobs) == 1:
        try:
            for job in jobs:
                name, chunk = _run_chunk(*job)
                chunks[name].append(chunk)
                done(name)
        finally:
            _PROCESS_CACHE.clear()
    else:
        with worker_pool(min(processes, len(jobs))) as pool:
            for future in as_completed([pool.submit(_run_chunk, *job) for job in jobs]):
                name, chunk = future.result()
                chunks[name].append(chunk)
                done(name)
    return {spec.name: assemble(p, heads[spec.name], spec.name, chunks[spec.name]) for spec in runs}


def policy_specs(p, policy: Path, bc: Path | None) -> list:
    """The shipped policy, and with evaluate.baselines BC, random and (map policies) pure pursuit,
    each stopped by the shipped policy's own arrival rule (BC localized with its localizer settings too)."""
    from minav_core.checkpoint import read_config
    from minav_core.evaluate import PolicySpec

    meta = read_config(policy)
    specs = [PolicySpec("policy", policy)]
    if p.evaluate.baselines:
        arrival = meta.get("arrival")  # the BC checkpoint is not shipped: it runs with the policy's settings
        specs += [PolicySpec("bc", bc, arrival=arrival, localizer=meta.get("localizer"), unblock=meta.get("unblock")),
                  PolicySpec("random", policy, "random")]
        if meta["mode"] == "map":
            specs.append(PolicySpec("pursuit", policy, "pursuit"))
    return specs


def _score_share(params: Path, dirs: list[Path], only: list[int] | None = None,
                 on_scored: Callable[[int, float, float], None] | None = None):
    """FQE of the checkpoints `only` (all by default) on this process's own copy of the data."""
    from minav_core import fqe
    from minav_core.dataset import load_offline_data

    p = load_params(params)
    limit_threads(p)
    return fqe.score_checkpoints(dirs, load_offline_data(p), p, on_scored=on_scored, only=only)


def score_all(params: Path, dirs: list[Path], processes: int, advance: Callable[[int], None] = lambda n: None):
    """The FQE result of every checkpoint. With several processes each fits the shared anchor
    itself, then every processes-th checkpoint: the anchor's fit costs its wall time either way,
    the checkpoints' fits split, and every score is the one process's (seeded; one thread each).
    Its seconds: the wall time of it all, processes' start and data loading included."""
    from minav_core.fqe import FQEResult

    if processes <= 1 or len(dirs) == 1:
        return _score_share(params, dirs, on_scored=lambda i, score, loss: advance(1))
    t0 = time.perf_counter()
    shares = [list(range(k, len(dirs), processes)) for k in range(processes)]
    with worker_pool(len(shares)) as pool:
        futures = {pool.submit(_score_share, params, dirs, share): share for share in shares}
        for future in as_completed(futures):
            advance(len(futures[future]))
    scores, losses = [0.0] * len(dirs), [0.0] * len(dirs)
    for future, share in futures.items():
        part = future.result()
        for i, score, loss in zip(share, part.scores, part.losses):
            scores[i], losses[i] = score, loss
    return FQEResult(scores, losses, time.perf_counter() - t0, part.n_start_states, part.n_eval_goals)
