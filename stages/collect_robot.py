"""`minav collect-robot`: autonomous exploration through a robot driver -> data/traj/<name>.zarr.

    minav collect-robot lab0 --robot ros2 --seed 0 --minutes 60

Noise at control_hz from the collect params, smoothing to smooth_hz and the collision guard
on the robot's own range sensor (LaserScan on ros2). The robot's odometry (Odometry on
ros2.odometry_topic; null: none) becomes the shard's odometry array, which the map stage maps.
--robot sim drives the simulator of params.yaml through the same loop without resets (a check
of the driver path, with pose and the wheel odometer). Ctrl-C keeps the episodes completed so far.
"""

from __future__ import annotations

import re
import time
from pathlib import Path
from typing import Annotated

import typer

from minav_core.drivers.kinds import RobotKind
from stages.common import params_of, stage, traj_path


@stage
def main(name: Annotated[str, typer.Argument(help="shard name: data/traj/<name>.zarr")],
         robot: Annotated[RobotKind, typer.Option(help="ros2: live topics (params ros2); sim: the simulator")] = RobotKind.ros2,
         seed: Annotated[int, typer.Option(min=0, help="seeds the noise (and the sim's start pose)")] = 0,
         minutes: Annotated[float, typer.Option(min=0.01, help="robot-minutes to collect")] = 60.0,
         params: Path = Path("params.yaml")) -> None:
    import numpy as np
    from tqdm import tqdm

    from minav_core.drivers.collect import collect_with_robot, write_driver_shard

    if not re.fullmatch(r"[A-Za-z0-9_-]+", name):
        raise ValueError(f"shard name '{name}': use letters, digits, '_' and '-' only")
    p = params_of(params)
    if robot is RobotKind.sim:
        from minav_core.sim.robot import SimRobot
        from minav_core.sim.world import World

        world = World.from_config(p.world)
        bot = SimRobot(world, p.robot, p.camera, odometer=p.odometer, odometer_seed=[p.odometer.seed, seed])
        bot.reset(world.sample_free_poses(np.random.default_rng(seed), 1, clearance=p.robot.radius)[0])
        close, description = bot.close, f"sim {p.world.name}"
    else:
        from minav_core.drivers.ros2 import connect_ros2

        bot, connection = connect_ros2(p.ros2, p.robot, p.camera, p.ingest.fit)
        close, description = connection.close, bot.description
    out = traj_path(name)
    started = time.perf_counter()
    try:
        total = int(round(minutes * 60 * p.robot.control_hz))
        with tqdm(total=total, desc=f"collect-robot {name}", unit="step", mininterval=1.0) as bar:
            data, stopped = collect_with_robot(bot, p, seed, minutes, progress=bar.update)
    finally:
        close()
    write_driver_shard(out, data, p, name, seed, len(data.actions) / p.robot.control_hz / 60, description)
    print(f"collect-robot {name}: {len(data.actions)} frames in {len(data.episode_ends)} episodes on {description} "
          f"(noise {p.collect.noise}, seed {seed}) -> {out} in {time.perf_counter() - started:.0f} s"
          + (f"; stopped early: {stopped}" if stopped else ""))


if __name__ == "__main__":
    typer.run(main)
