"""The arrival rule a shipped policy stops by (arrival.py) and the learning-free pursuit baseline."""

import math

import numpy as np
import pytest
import torch

from minav_core.arrival import ArrivalRule
from minav_core.checkpoint import CheckpointError
from minav_core.config import PursuitConfig, RobotConfig
from minav_core.controllers import PursuitController, RandomController


def test_the_map_rule_needs_the_pose_near_the_goal_in_place_and_heading():
    rule = ArrivalRule("map", distance=0.5, heading_deg=45.0)
    here = torch.tensor([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 3.1]], dtype=torch.float64)
    goal = torch.tensor([[0.3, 0.3, 0.5], [0.6, 0.0, 0.0], [0.1, 0.0, math.radians(50)], [0.0, 0.0, -3.1]],
                        dtype=torch.float64)
    sims = torch.tensor([0.0, 1.0, 1.0, 0.0])
    assert rule.arrived(sims, 0.9, here, goal).tolist() == [True, False, False, True]  # heading wraps at pi
    both = ArrivalRule("map_and_similarity", 0.5, 45.0)
    assert both.arrived(sims, 0.9, here, goal).tolist() == [False, False, False, False]
    assert ArrivalRule("similarity").arrived(sims, 0.9).tolist() == [False, True, True, False]


@pytest.mark.parametrize("meta, match", [
    (None, "no arrival rule .* re-ship it with `dvc repro ship`"),
    ({"rule": "teleport"}, "arrival.rule must be one of map, similarity, map_and_similarity"),
    ({"rule": "map", "distance": -1}, "distance > 0"),
    ({"distance": 0.5}, r"arrival must be \{rule, distance, heading_deg\}"),
])
def test_a_bad_arrival_rule_is_one_line_naming_the_key(meta, match):
    with pytest.raises(CheckpointError, match=match) as err:
        ArrivalRule.from_meta(meta, "policy")
    assert "\n" not in str(err.value) and str(err.value).startswith("policy: config.json")


def test_pursuit_drives_toward_a_waypoint_ahead_and_turns_on_the_spot_for_one_behind():
    robot = RobotConfig().model_dump()
    pursuit = PursuitController(PursuitConfig(), robot, 3)
    here = torch.zeros(3, 3, dtype=torch.float64)
    waypoint = torch.tensor([[2.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.05, 0.0, 1.0]], dtype=torch.float64)
    c = pursuit.command(np.arange(3), None, None, here, waypoint)
    assert c[0, 0] == pytest.approx(1.0) and c[0, 2] == pytest.approx(0.0)  # straight ahead at full speed
    assert c[1, 0] == -1.0 and c[1, 2] > 0.9  # 90 deg to the left: turn left without driving
    assert c[2, 0] == -1.0 and c[2, 2] > 0  # on the goal: turn to its heading
    assert np.all(np.abs(c) <= 1) and np.all(c[:, 1] == 0)


def test_random_commands_repeat_per_robot_stream():
    a, b = RandomController(5, 2), RandomController(5, 1)
    a.start(np.arange(2), np.array([11, 12]))
    b.start(np.arange(1), np.array([12]))
    np.testing.assert_array_equal(a.command(np.arange(2))[1], b.command(np.arange(1))[0])
