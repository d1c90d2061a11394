"""The privileged path follower (minav_core/expert.py), the ceiling of benchmarks/oracle.py."""

import numpy as np
import torch

from minav_core.config import CameraConfig, RobotConfig, WorldConfig
from minav_core.expert import PathFollower
from minav_core.relabel import pose_reached
from minav_core.sim.robot import SimBatch
from minav_core.sim.world import World

CAM = CameraConfig(width=32, height=32)
ROBOT = RobotConfig()


def test_path_follower_reaches_goals_behind_walls_near_the_shortest_time():
    """The privileged expert (benchmarks/oracle.py's ceiling) in the rooms-and-doorways world."""
    world = World.from_config(WorldConfig(name="complex"))
    rng = np.random.default_rng(0)
    goals = world.sample_free_poses(rng, 6, clearance=0.35)
    starts = world.sample_free_poses(rng, 6, clearance=ROBOT.radius)
    shortest = world.shortest_path_length(starts[:, :2], goals[:, :2], clearance=ROBOT.radius)
    assert (shortest > 1.2 * np.linalg.norm(starts[:, :2] - goals[:, :2], axis=1)).any()  # a detour to drive
    expert, steps = PathFollower(world, ROBOT), np.full(6, -1)
    with SimBatch(world, ROBOT, CAM, n=6) as sim:
        sim.reset(starts)
        for t in range(1, 121):
            stop = (steps >= 0)[:, None]
            sim.step(np.where(stop, [-1.0, 0.0, 0.0], expert.act(sim.poses, goals)))
            reached = pose_reached(torch.from_numpy(sim.poses), torch.from_numpy(goals), 0.5, 45.0).numpy()
            steps[(steps < 0) & reached] = t
    assert (steps > 0).all(), steps
    # time against T* (shortest path at full surge speed): under twice it, plus turning at the ends
    assert (steps / ROBOT.control_hz < 2.0 * shortest / ROBOT.vx_max + 6.0).all(), (steps, shortest)
