"""Coverage of one drive against shards set down at random places (`collect.shard_start`).

    python benchmarks/shard_starts.py [--buildings standard complex office65] [--samples 3]

For each building of benchmarks/buildings.py and each `collect.shard_start` (continue: each shard
starts where the one before it ended; random: each at its own random free pose), the default
collection (four 30-min shards) is driven with the collect stage's own loop (`shard_starts`, then
`collect.explore` from each start; no frames rendered). Sample k uses shard seeds 4k .. 4k + 3.
Prints, per building and scheme, the mean over the samples of the share of free floor within
0.5 m and 1 m of the drive (4,000 free points drawn with seed 123) and the state entropy of
metrics/collect.json (`coverage_metrics`).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy as np  # noqa: E402
from scipy.spatial import cKDTree  # noqa: E402

from buildings import building, building_params  # noqa: E402
from minav_core.collect import explore, shard_starts, shard_steps  # noqa: E402
from minav_core.coverage import coverage_metrics  # noqa: E402
from minav_core.sim.world import World  # noqa: E402

SCHEMES = ("continue", "random")
RADII = (0.5, 1.0)


def drive(world, params) -> np.ndarray:
    """The poses of the whole collection of `params`, shard after shard, from their starts."""
    poses = []
    for spec, start in zip(params.collect.shards, shard_starts(world, params)):
        data = explore(world, params.robot, params.camera, params.collect, spec.seed,
                       shard_steps(spec.minutes, params.robot.control_hz), with_frames=False,
                       start_pose=start.pose)
        poses.append(data.pose)
    return np.concatenate(poses)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--buildings", nargs="+", default=["simple", "standard", "complex", "office65"])
    parser.add_argument("--samples", type=int, default=3)
    args = parser.parse_args()
    begin = time.perf_counter()
    print("| building | shard_start | floor within 0.5 m | within 1 m | state entropy |")
    print("|---|---|---|---|---|")
    for name in args.buildings:
        base = building_params(building(name))
        world = World.from_config(base.world)
        free = world.sample_free_poses(np.random.default_rng(123), 4000, clearance=base.robot.radius)[:, :2]
        for scheme in SCHEMES:
            rows = []
            for k in range(args.samples):
                shards = [s.model_copy(update={"seed": 4 * k + i}) for i, s in enumerate(base.collect.shards)]
                params = base.model_copy(update={"collect": base.collect.model_copy(
                    update={"shard_start": scheme, "shards": shards})})
                pose = drive(world, params)
                near, _ = cKDTree(pose[:, :2]).query(free)
                rows.append([*(float((near < r).mean()) for r in RADII),
                             coverage_metrics(pose, np.zeros_like(pose))["state_entropy"]])
            mean = np.mean(rows, axis=0)
            print(f"| `{name}` | {scheme} | {mean[0]:.3f} | {mean[1]:.3f} | {mean[2]:.3f} |", flush=True)
    print(f"\n({args.samples} sample(s) each, {time.perf_counter() - begin:.0f} s)")


if __name__ == "__main__":
    main()
