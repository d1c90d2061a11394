"""evaluate: the shipped policy (data/select/policy/) and the baselines in simulation, run as a robot runs them.

Tasks, episodes and metrics are defined in minav_core/evaluate.py: the policy declares arrival
itself (its artifact's arrival rule) and is judged by the truth only then. Two task sets: the
tuning set (evaluate.seed, on which defaults are chosen) and the held-out set
(evaluate.heldout_seed) of the headline. With evaluate.baselines, on the headline's tasks:
behaviour cloning (--bc: an artifact, or a checkpoints directory whose last step_* is used) and
random commands on the first evaluate.baseline_episodes (0: all), and pure pursuit along the
map's waypoints on all; each is stopped by the shipped policy's arrival rule. Chunks of
evaluate.batch episodes run one single-threaded process per usable core; every episode is
seeded on its own, so the results do not depend on the split. Writes
- metrics/eval.json           success_rate, stl, spl, mean_time_s (held-out, the policy stopping
                              itself), passthrough_success_rate (privileged diagnostic),
                              arrival_precision, arrival_recall, false_stop_rate, missed_stop_rate,
                              map error medians; the same with tuning_ (tuning set), compare_ (at
                              evaluate.compare_steps), bc_, random_, pursuit_; NaN becomes null
- plots/eval_episodes.csv     one row per episode, policy and task set
- plots/eval_trajectories.png the selected policy's trajectories over the map, goals marked
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer

from minav_core.checkpoint_set import BC_CHECKPOINTS, SELECTED, resolve_policy
from minav_core.eval_runner import policy_specs, run_policies
from stages.common import params_of, stage, usable_cores, write_metrics

POLICY, BC_POLICY = SELECTED, BC_CHECKPOINTS  # the shipped policy; the BC baseline's run (its last step)
METRICS = Path("metrics/eval.json")
EPISODES = Path("plots/eval_episodes.csv")
TRAJ_PLOT = Path("plots/eval_trajectories.png")


def _flat(prefix: str, summary: dict) -> dict:
    """Prefixed flat scalars; NaN (no successes to time) becomes null, valid JSON."""
    return {f"{prefix}{k}": (None if isinstance(v, float) and math.isnan(v) else v) for k, v in summary.items()}


def _skip(p) -> None:
    """No simulated shard: the policy learnt a real robot's world, which the simulator is not. Say so
    in one line and write the declared outputs with that reason (dvc.yaml's metrics and plots)."""
    from minav_core.sim.draw import save_figure

    import matplotlib.pyplot as plt

    reason = (f"no simulator evaluation: collect.shards is empty, so the policy was trained on imported shards "
              f"({', '.join(s.name for s in p.ingest.shards)}) of a world the simulator's {p.world.name} is not; "
              "evaluate it on the robot (minav navigate --robot ros2)")
    EPISODES.parent.mkdir(parents=True, exist_ok=True)
    tmp = EPISODES.with_name(EPISODES.name + ".tmp")
    tmp.write_text("skipped\n" + reason.replace(",", ";") + "\n")
    tmp.replace(EPISODES)
    fig, ax = plt.subplots(figsize=(6, 1.5))
    ax.axis("off")
    ax.text(0.5, 0.5, "no simulator evaluation:\nthe policy was trained on imported shards only", ha="center", va="center")
    save_figure(fig, TRAJ_PLOT)
    write_metrics(METRICS, {"skipped": reason})
    print(f"evaluate: {reason}")


@stage
def main(params: Path = Path("params.yaml"),
         policy: Annotated[Path, typer.Option(help="policy artifact to evaluate")] = POLICY,
         bc: Annotated[Path, typer.Option(help="behaviour-cloning baseline: artifact or checkpoints dir (last step)")]
         = BC_POLICY) -> None:
    import pandas as pd
    from rich.console import Console
    from rich.progress import Progress
    from rich.table import Table

    from minav_core.arrival import ArrivalRule
    from minav_core.checkpoint import read_config
    from minav_core.evaluate import summarize

    p = params_of(params)
    if not p.collect.shards:
        return _skip(p)
    ArrivalRule.from_meta(read_config(policy).get("arrival"), str(policy))  # fails before the simulator starts
    if p.evaluate.baselines:
        if not bc.exists():
            raise FileNotFoundError(f"{bc}: behaviour-cloning baseline not found (train it with the RL term off, "
                                    "train.alpha: 0, or set evaluate.baselines: false)")
        bc = resolve_policy(bc)
        read_config(bc)
    specs = policy_specs(p, policy, bc)
    sets = {"tuning": p.evaluate.seed} | ({"heldout": p.evaluate.heldout_seed} if p.evaluate.heldout else {})
    headline = "heldout" if p.evaluate.heldout else "tuning"
    baseline_episodes = {s.name: p.evaluate.baseline_episodes or None for s in specs if s.name in ("bc", "random")}
    results: dict[str, dict] = {}
    with Progress(transient=True) as bar:
        task = bar.add_task(f"evaluate on {', '.join(sets)}", total=None)
        for set_name, seed in sets.items():
            runs = specs if set_name == headline else specs[:1]  # the baselines on the headline's tasks
            results[set_name] = run_policies(params, runs, usable_cores(), seed=seed, done=lambda name: bar.advance(task),
                                             episodes=baseline_episodes)
    metrics, shown = {}, []
    for set_name, by_policy in results.items():
        for name, res in by_policy.items():
            prefix = ("" if name == "policy" else f"{name}_") + ("" if set_name == headline else f"{set_name}_")
            metrics |= _flat(prefix, summarize(res.episodes)) | {f"{prefix}eval_seconds": round(res.seconds, 3)}
            if name == "policy" and set_name == headline and p.evaluate.compare_steps:
                at = summarize(res.episodes, p.evaluate.compare_steps)
                metrics |= _flat("compare_", {k: at[k] for k in ("success_rate", "stl", "spl", "limit_steps")})
            shown.append((set_name, name, res))

    EPISODES.parent.mkdir(parents=True, exist_ok=True)
    tmp = EPISODES.with_name(EPISODES.name + ".tmp")
    pd.concat([res.episodes.assign(task_set=set_name) for set_name, _, res in shown]).to_csv(tmp, index=False)
    tmp.replace(EPISODES)
    _plot_trajectories(results[headline]["policy"], p)
    write_metrics(METRICS, metrics)

    table = Table(title=f"evaluate in {p.world.name}: the policy declares arrival itself; success = truly there then")
    for col in ("task set", "policy", "episodes", "limit", "SR", "STL", "SPL", "false stops", "missed", "passed through*"):
        table.add_column(col, justify="right")
    for set_name, name, res in shown:
        s = summarize(res.episodes)
        table.add_row(set_name, name, str(s["episodes"]), str(s["limit_steps"]), f"{s['success_rate']:.1%}",
                      f"{s['stl']:.1%}", f"{s['spl']:.1%}", f"{s['false_stop_rate']:.1%}", f"{s['missed_stop_rate']:.1%}",
                      f"{s['passthrough_success_rate']:.1%}")
    Console().print(table)
    print("* passed through: the truth put the robot at the goal at some step (a privileged diagnostic, not a result)")


def _plot_trajectories(result, p) -> None:
    import numpy as np

    from minav_core.evaluate import outcomes
    from minav_core.sim.draw import draw_points, new_figure, save_figure
    from minav_core.sim.world import World

    fig, ax = new_figure(World.from_config(p.world))
    df = result.episodes
    goals = df[["goal_x", "goal_y", "goal_yaw"]].drop_duplicates().to_numpy()
    ok_all = outcomes(df)["success"]
    for ok, tr in zip(ok_all, result.trajectories):
        ax.plot(tr[:, 0], tr[:, 1], "-", lw=1.0, alpha=0.8, color="#2ca02c" if ok else "#d62728")
    starts = np.column_stack([df["start_x"], df["start_y"]])
    draw_points(ax, starts, s=12, color="#555555", zorder=3, label="start")
    draw_points(ax, goals[:, :2], marker="*", s=180, color="#ffbf00", edgecolors="black", zorder=4, label="goal")
    ax.quiver(goals[:, 0], goals[:, 1], np.cos(goals[:, 2]), np.sin(goals[:, 2]), color="black", zorder=5,
              scale=25, width=0.004)
    ax.plot([], [], color="#2ca02c", label="success")
    ax.plot([], [], color="#d62728", label="failure")
    ax.set_title(f"evaluation trajectories (the policy stops itself): SR {ok_all.mean():.0%} over {len(df)} episodes")
    ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    save_figure(fig, TRAJ_PLOT)


if __name__ == "__main__":
    typer.run(main)
