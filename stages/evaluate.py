"""evaluate: the shipped policy (data/select/policy/) and the baselines in simulation.

Tasks, episodes and metrics are defined in minav_core/evaluate.py (evaluate.goals x
evaluate.starts episodes, batched). With evaluate.baselines the first evaluate.baseline_episodes of
those episodes (0: all) are run by a random policy (uniform actions) and by the
behaviour-cloning policy at --bc (the trainer with its RL term off: an artifact, or a
checkpoints directory whose last step_* is used); with a multiple of evaluate.batch they are
exactly the episodes the baselines would give in a run of all. The
policies' chunks of evaluate.batch episodes run side by side, one single-threaded process per
usable core taking the next chunk when it finishes one, the selected policy's first; every chunk
is seeded on its own (minav_core/evaluate.py), so the episodes are those of one process running
them all in turn. Writes
- metrics/eval.json           success_rate, stl, spl, mean_time_s, similarity_success_rate,
                              agreement, episodes, eval_seconds (summed over the policy's chunks),
                              plus random_* and bc_* (flat);
                              mean_time_s is null when no episode succeeded
- plots/eval_episodes.csv     one row per episode and policy
- plots/eval_trajectories.png the selected policy's trajectories over the map, goals marked
"""

from __future__ import annotations

import math
from concurrent.futures import as_completed
from pathlib import Path
from typing import Annotated, Callable

import typer

from stages.common import limit_threads, params_of, stage, usable_cores, worker_pool, write_metrics

POLICY = Path("data/select/policy")
BC_POLICY = Path("data/train_bc/checkpoints")
METRICS = Path("metrics/eval.json")
EPISODES = Path("plots/eval_episodes.csv")
TRAJ_PLOT = Path("plots/eval_trajectories.png")


def resolve_policy(path: Path) -> Path:
    """An artifact directory as is; a checkpoints directory -> its last step_* checkpoint."""
    from minav_core.checkpoint import CONFIG

    if (path / CONFIG).exists() or not path.is_dir():
        return path  # read_config names what is wrong with it
    from stages.fqe_select import checkpoint_dirs

    return checkpoint_dirs(path)[-1][1]


def _flat(prefix: str, summary: dict) -> dict:
    """Prefixed flat scalars; NaN (no successes to time) becomes null, valid JSON."""
    return {f"{prefix}{k}": (None if isinstance(v, float) and math.isnan(v) else v) for k, v in summary.items()}


def _evaluator(params: Path):
    from minav_core.evaluate import Evaluator

    p = params_of(params)
    limit_threads(p)
    return Evaluator(p)


_PROCESS_CACHE: dict = {}  # per process: its Evaluator and prepared policies, built once, reused by its chunks


def _run_chunk(params: Path, name: str, directory: Path | None, chunk: int, episodes: int | None):
    """(name, ChunkResult) of one chunk of one policy (None: random) on the first `episodes`
    tasks (None: all), in whichever process runs it."""
    if params not in _PROCESS_CACHE:
        _PROCESS_CACHE.clear()
        _PROCESS_CACHE[params] = _evaluator(params)
    evaluator = _PROCESS_CACHE[params]
    key = (params, name, directory)
    if key not in _PROCESS_CACHE:
        _PROCESS_CACHE[key] = evaluator.prepared(directory, name)
    return name, evaluator.chunks(_PROCESS_CACHE[key], [chunk], episodes=episodes)[0]


def run_policies(params: Path, runs: list[tuple[str, Path | None]], processes: int,
                 done: Callable[[str], None] = lambda name: None, tasks=None,
                 episodes: dict[str, int] | None = None) -> dict:
    """{name: EvalResult} of each (name, policy dir or None for random): their chunks in order, up
    to `processes` at once, each single-threaded in a spawned process (the stage would otherwise
    leave all cores but one idle); `done(name)` after each chunk. `tasks`: params' EvalTasks when
    the caller has built them already (make_tasks takes seconds). `episodes[name]`: that policy
    runs only the first so many tasks (with a multiple of evaluate.batch, the same episodes as in a
    run of all)."""
    from minav_core.evaluate import assemble, make_tasks, n_chunks
    from minav_core.sim.world import World

    p = params_of(params)
    tasks = tasks if tasks is not None else make_tasks(World.from_config(p.world), p)
    heads = {name: tasks.head((episodes or {}).get(name)) for name, _ in runs}
    jobs = [(params, name, directory, k, len(heads[name])) for name, directory in runs
            for k in range(n_chunks(p, heads[name]))]
    chunks: dict[str, list] = {name: [] for name, _ in runs}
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
    return {name: assemble(p, heads[name], name, chunks[name]) for name, _ in runs}


@stage
def main(params: Path = Path("params.yaml"),
         policy: Annotated[Path, typer.Option(help="policy artifact to evaluate")] = POLICY,
         bc: Annotated[Path, typer.Option(help="behaviour-cloning baseline: artifact or checkpoints dir (last step)")] = BC_POLICY) -> None:
    import pandas as pd
    from rich.console import Console
    from rich.progress import Progress
    from rich.table import Table

    from minav_core.checkpoint import read_config
    from minav_core.evaluate import make_tasks, n_chunks, summarize
    from minav_core.sim.world import World

    p = params_of(params)
    read_config(policy)  # a missing or corrupt artifact fails before the simulator starts
    runs: list[tuple[str, Path | None]] = [("policy", policy)]
    if p.evaluate.baselines:
        if not bc.exists():
            raise FileNotFoundError(f"{bc}: behaviour-cloning baseline not found (train it with the RL term off, "
                                    "train.alpha: 0, or set evaluate.baselines: false)")
        bc = resolve_policy(bc)
        read_config(bc)
        runs += [("bc", bc), ("random", None)]  # the longest first: the cores finish together soonest
    world = World.from_config(p.world)
    tasks = make_tasks(world, p)
    baseline_episodes = {name: p.evaluate.baseline_episodes or len(tasks) for name in ("bc", "random")}
    with Progress(transient=True) as bar:
        task = bar.add_task(f"evaluate {', '.join(n for n, _ in runs)} (chunks of {p.evaluate.batch} episodes)",
                            total=sum(n_chunks(p, tasks.head(baseline_episodes.get(n))) for n, _ in runs))
        results = run_policies(params, runs, usable_cores(), done=lambda name: bar.advance(task), tasks=tasks,
                               episodes=baseline_episodes)
    prefixes = {"policy": "", "random": "random_", "bc": "bc_"}
    shown = [n for n in prefixes if n in results]  # the metrics', CSV's and table's order of before
    metrics = {}
    for name in shown:
        res = results[name]
        metrics |= _flat(prefixes[name], summarize(res.episodes)) | {f"{prefixes[name]}eval_seconds": round(res.seconds, 3)}

    EPISODES.parent.mkdir(parents=True, exist_ok=True)
    tmp = EPISODES.with_name(EPISODES.name + ".tmp")
    pd.concat([results[n].episodes for n in shown]).to_csv(tmp, index=False)
    tmp.replace(EPISODES)
    _plot_trajectories(world, tasks.goal_poses, results["policy"])
    write_metrics(METRICS, metrics)

    n = len(tasks)
    table = Table(title=f"evaluate: {n} episodes in {p.world.name} ({p.evaluate.goals} goals x {p.evaluate.starts} starts)"
                        + (f", the baselines the first {len(results['random'].episodes)}" if "random" in results else ""))
    for col in ("policy", "SR", "time (s)", "STL", "SPL", "proxy SR", "agreement"):
        table.add_column(col, justify="right")
    for name in shown:
        s = summarize(results[name].episodes)
        table.add_row(name, f"{s['success_rate']:.0%}", "-" if math.isnan(s["mean_time_s"]) else f"{s['mean_time_s']:.1f}",
                      f"{s['stl']:.0%}", f"{s['spl']:.0%}", f"{s['similarity_success_rate']:.0%}", f"{s['agreement']:.0%}")
    Console().print(table)


def _plot_trajectories(world, goals, result) -> None:
    import numpy as np

    from minav_core.sim.draw import draw_points, new_figure, save_figure

    fig, ax = new_figure(world)
    df = result.episodes
    for ok, tr in zip(df["success"], result.trajectories):
        ax.plot(tr[:, 0], tr[:, 1], "-", lw=1.0, alpha=0.8, color="#2ca02c" if ok else "#d62728")
    starts = np.column_stack([df["start_x"], df["start_y"]])
    draw_points(ax, starts, s=12, color="#555555", zorder=3, label="start")
    draw_points(ax, goals[:, :2], marker="*", s=180, color="#ffbf00", edgecolors="black", zorder=4, label="goal")
    ax.quiver(goals[:, 0], goals[:, 1], np.cos(goals[:, 2]), np.sin(goals[:, 2]), color="black", zorder=5,
              scale=25, width=0.004)
    ax.plot([], [], color="#2ca02c", label="success")
    ax.plot([], [], color="#d62728", label="failure")
    sr = df["success"].mean()
    ax.set_title(f"evaluation trajectories: SR {sr:.0%} over {len(df)} episodes")
    ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    save_figure(fig, TRAJ_PLOT)


if __name__ == "__main__":
    typer.run(main)
