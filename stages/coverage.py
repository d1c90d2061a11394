"""coverage: entropies of all collected shards -> metrics/collect.json, plots/collect_trajectories.png."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from stages.common import params_of, require_writable, stage, traj_path, write_metrics

METRICS = Path("metrics/collect.json")
PLOT = Path("plots/collect_trajectories.png")


@stage
def main(params: Path = Path("params.yaml")) -> None:
    """Coverage metrics (paper V-B) and a top-down trajectory plot over every shard in PARAMS."""
    from minav_core.coverage import coverage_metrics
    from minav_core.sim.draw import draw_trajectories, new_figure, save_figure
    from minav_core.sim.world import World
    from minav_core.store import StoreError, open_trajectory_shard

    p = params_of(params)
    require_writable(METRICS, PLOT)
    poses, actions, ends, offset = [], [], [], 0
    for name in [s.name for s in p.collect.shards]:  # simulated shards: the pose is known
        shard = open_trajectory_shard(traj_path(name))
        if shard.pose is None:
            raise StoreError(f"{shard.path}: no 'pose' array; coverage needs ground-truth poses (simulation)")
        poses.append(shard.pose)
        actions.append(shard.actions)
        ends.append(shard.episode_ends + offset)
        offset += len(shard)
    pose, action, episode_ends = np.concatenate(poses), np.concatenate(actions), np.concatenate(ends)
    metrics = {"frames": int(len(pose)), "episodes": int(len(episode_ends)), **coverage_metrics(pose, action)}

    world = World.from_config(p.world)
    fig, ax = new_figure(world)
    draw_trajectories(ax, pose, episode_ends)
    ax.set_title(f"{world.name}, {p.collect.noise}: {metrics['frames']} frames, "
                 f"eta(s)={metrics['state_entropy']:.3f} eta(a)={metrics['action_entropy']:.3f} "
                 f"eta(s,a)={metrics['state_action_entropy']:.3f}", fontsize=8)
    save_figure(fig, PLOT)
    write_metrics(METRICS, metrics)
    print(f"coverage: {metrics['frames']} frames, {metrics['episodes']} episodes, "
          f"state {metrics['state_entropy']:.3f}, action {metrics['action_entropy']:.3f}, "
          f"state-action {metrics['state_action_entropy']:.3f} -> {METRICS}, {PLOT}")


if __name__ == "__main__":
    import typer

    typer.run(main)
