"""coverage: entropies of every shard -> metrics/collect.json, plots/collect_trajectories.png.

Simulated shards (collect.shards) pool their ground-truth poses into the top-level entropies and
the plot on the world map. Each imported shard (ingest.shards) is scored alone under `imported`
on the positions its odometry integrates to (one panel each); one without odometry is listed
with its frames only. With no simulated shard the top level counts the imported ones.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from stages.common import params_of, require_writable, stage, traj_path, write_metrics

METRICS = Path("metrics/collect.json")
PLOT = Path("plots/collect_trajectories.png")


def _simulated(names: list[str]):
    """-> (pose, actions, episode_ends) pooled over the simulated shards."""
    from minav_core.store import StoreError, open_trajectory_shard

    poses, actions, ends, offset = [], [], [], 0
    for name in names:
        shard = open_trajectory_shard(traj_path(name))
        if shard.pose is None:
            raise StoreError(f"{shard.path}: no 'pose' array; a collect.shards shard is simulated and has one")
        poses.append(shard.pose)
        actions.append(shard.actions)
        ends.append(shard.episode_ends + offset)
        offset += len(shard)
    return np.concatenate(poses), np.concatenate(actions), np.concatenate(ends)


def _imported(name: str) -> tuple[dict, np.ndarray | None, np.ndarray]:
    """One imported shard -> (its metrics, its odometry track or None, its episode ends)."""
    from minav_core.coverage import coverage_metrics, odometry_track
    from minav_core.store import open_trajectory_shard

    shard = open_trajectory_shard(traj_path(name))
    found = {"frames": int(len(shard)), "episodes": int(len(shard.episode_ends))}
    if shard.odometry is None:
        return found | {"state": "none: imported without odometry"}, None, shard.episode_ends
    track = odometry_track(shard.odometry[:])
    return found | {"state": "odometry", **coverage_metrics(track, shard.actions[:])}, track, shard.episode_ends


@stage
def main(params: Path = Path("params.yaml")) -> None:
    """Coverage metrics (paper V-B) and a top-down trajectory plot over every shard in PARAMS."""
    from minav_core.coverage import coverage_metrics
    from minav_core.sim.draw import draw_map, draw_trajectories, save_figure  # sets the headless backend
    from minav_core.sim.world import World

    import matplotlib.pyplot as plt

    p = params_of(params)
    require_writable(METRICS, PLOT)
    sim_names, real_names = [s.name for s in p.collect.shards], [s.name for s in p.ingest.shards]
    imported = {name: _imported(name) for name in real_names}
    panels = int(bool(sim_names)) + sum(track is not None for _, track, _ in imported.values())
    fig, axes = plt.subplots(1, max(panels, 1), figsize=(6 * max(panels, 1), 6.6), squeeze=False)
    axes = list(axes[0])
    if sim_names:
        pose, action, episode_ends = _simulated(sim_names)
        metrics = {"frames": int(len(pose)), "episodes": int(len(episode_ends)), **coverage_metrics(pose, action)}
        world = World.from_config(p.world)
        ax = axes.pop(0)
        draw_map(ax, world)
        draw_trajectories(ax, pose, episode_ends)
        ax.set_title(f"{world.name}, {p.collect.noise}: {metrics['frames']} frames, "
                     f"eta(s)={metrics['state_entropy']:.3f} eta(a)={metrics['action_entropy']:.3f} "
                     f"eta(s,a)={metrics['state_action_entropy']:.3f}", fontsize=8)
        line = (f"{metrics['frames']} simulated frames, {metrics['episodes']} episodes, "
                f"state {metrics['state_entropy']:.3f}, action {metrics['action_entropy']:.3f}, "
                f"state-action {metrics['state_action_entropy']:.3f}")
    else:
        metrics = {"frames": sum(m["frames"] for m, _, _ in imported.values()),
                   "episodes": sum(m["episodes"] for m, _, _ in imported.values())}
        line = f"no simulated shard; {metrics['frames']} imported frames"
    if imported:
        metrics["imported"] = {name: m for name, (m, _, _) in imported.items()}
    for name, (m, track, ends) in imported.items():
        if track is None:
            continue
        ax = axes.pop(0)
        draw_trajectories(ax, track, ends)
        ax.autoscale()
        ax.set_aspect("equal")
        ax.set_xlabel("x [m] (its odometry frame)")
        ax.set_ylabel("y [m]")
        ax.set_title(f"{name} (imported): {m['frames']} frames, eta(s)={m['state_entropy']:.3f} "
                     f"eta(a)={m['action_entropy']:.3f}", fontsize=8)
        line += f"; {name}: state {m['state_entropy']:.3f} by its odometry, action {m['action_entropy']:.3f}"
    for ax in axes:  # no shard to draw: the reason in the figure
        ax.axis("off")
        ax.text(0.5, 0.5, "no shard with a pose or odometry", ha="center", va="center")
    save_figure(fig, PLOT)
    write_metrics(METRICS, metrics)
    print(f"coverage: {line} -> {METRICS}, {PLOT}")


if __name__ == "__main__":
    import typer

    typer.run(main)
