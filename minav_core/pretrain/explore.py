"""Exploration data for pretraining: the pipeline's own collector, run in procedural worlds.

Each procedural world is explored exactly as a collect shard is (`collect.explore`: noise-driven
episodes, random free reset poses, the default camera), with the world seed as the shard seed,
and all worlds are concatenated into one trajectory store. The store keeps poses for
diagnostics; pretraining itself reads only frames and episode boundaries.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from minav_core.collect import explore, package_version
from minav_core.config import CollectConfig, ShardConfig
from minav_core.pretrain.config import PretrainParams
from minav_core.pretrain.worlds import PRETRAIN_SEEDS, check_seed_disjoint, procedural_map, world_config
from minav_core.store import write_trajectory_shard


def explore_worlds(params: PretrainParams, seeds, progress: Callable[[int], None] | None = None) -> dict:
    """Frames, actions, poses and episode bookkeeping of every world in `seeds`, concatenated."""
    from minav_core.sim.world import World

    seeds = list(seeds)
    check_seed_disjoint(seeds, PRETRAIN_SEEDS, "pretrain worlds")
    ex = params.explore
    frames, actions, pose, lengths, episode_world, worlds = [], [], [], [], [], []
    for index, seed in enumerate(seeds):
        cfg = world_config(seed)
        collect_cfg = CollectConfig(shards=[ShardConfig(name=f"pretrain-{seed}", seed=seed, minutes=1)],
                                    episode_steps=ex.episode_steps, noise=ex.noise)
        world = World.from_config(cfg)
        data = explore(world, params.robot, params.camera, collect_cfg, seed, ex.steps_per_world, progress=progress)
        frames.append(data.frames)
        actions.append(data.actions)
        pose.append(data.pose)
        ends = data.episode_ends
        lengths.append(np.diff(ends, prepend=0))
        episode_world += [index] * len(ends)
        worlds.append({"seed": seed, "layout": procedural_map(seed)[0], **world.describe()})
    return {"frames": np.concatenate(frames), "actions": np.concatenate(actions), "pose": np.concatenate(pose),
            "episode_ends": np.cumsum(np.concatenate(lengths)), "episode_world": episode_world, "worlds": worlds}


def write_exploration(path: str | Path, params: PretrainParams,
                      progress: Callable[[int], None] | None = None) -> dict:
    """Explore every pretraining world and write one trajectory store atomically to `path`."""
    data = explore_worlds(params, params.worlds.seeds, progress)
    attrs = {
        "format": "minav-trajectory/1",
        "purpose": "encoder pretraining (procedural worlds only; never the pipeline's worlds)",
        "worlds": data["worlds"],
        "episode_world": data["episode_world"],
        "robot": params.robot.model_dump(),
        "camera": params.camera.model_dump(),
        "explore": params.explore.model_dump(),
        "image_size": [params.camera.height, params.camera.width],
        "package_version": package_version(),
    }
    write_trajectory_shard(path, data["frames"], data["actions"], data["episode_ends"], data["pose"], attrs,
                           chunk_rows=params.explore.frame_chunk)
    return data
