"""Waypoints: the policy's next goal lies `lookahead` metres along the map's path to the goal."""

import math

import numpy as np
import pytest
import torch

from minav_core.config import MapConfig
from minav_core.waypoints import Waypoints


def corner_map() -> torch.Tensor:
    """Recorded frames along an L (east 0-4 m on y = 0, then north 0-4 m on x = 4), facing along
    it, and an unreachable track far away (y = 10)."""
    s = torch.arange(0, 4.01, 0.2, dtype=torch.float64)
    east = torch.stack([s, torch.zeros_like(s), torch.zeros_like(s)], 1)
    north = torch.stack([torch.full_like(s, 4.0), s, torch.full_like(s, math.pi / 2)], 1)
    island = torch.stack([s, torch.full_like(s, 10.0), torch.zeros_like(s)], 1)
    return torch.cat([east, north, island])


def test_the_waypoint_follows_the_recorded_path_round_the_corner():
    planner = Waypoints(corner_map(), MapConfig(lookahead=1.9, link=0.3))
    goal = torch.tensor([4.0, 4.0, math.pi / 2], dtype=torch.float64)
    route = planner.route(goal)
    start = torch.tensor([0.05, 0.0, 0.0], dtype=torch.float64)
    assert route.length[0] == pytest.approx(7.88, abs=0.01)  # along the L (cutting its corner by 0.12 m), not 5.7 m straight
    assert planner.waypoint(route, start).tolist() == pytest.approx([2.0, 0.0, 0.0], abs=1e-6)  # east, not north-east
    at_corner = planner.waypoint(route, torch.tensor([3.95, 0.05, 0.0], dtype=torch.float64))
    assert at_corner.tolist() == pytest.approx([4.0, 2.0, math.pi / 2], abs=1e-6)  # round it, facing north


def test_near_goals_unreachable_frames_and_no_lookahead_give_the_goal_itself():
    goal = torch.tensor([4.0, 4.0, 1.0], dtype=torch.float64)
    planner = Waypoints(corner_map(), MapConfig(lookahead=2.0, link=0.3))
    route = planner.route(goal)
    assert torch.equal(planner.waypoint(route, torch.tensor([4.0, 2.5, 0.0], dtype=torch.float64)), goal)  # 1.5 m to go
    assert not np.isfinite(route.length[-1])
    assert torch.equal(planner.waypoint(route, torch.tensor([2.0, 10.0, 0.0], dtype=torch.float64)), goal)  # no path
    off = Waypoints(corner_map(), MapConfig(lookahead=0.0))
    assert torch.equal(off.waypoint(off.route(goal), torch.tensor([0.0, 0.0, 0.0], dtype=torch.float64)), goal)
