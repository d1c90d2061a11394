"""Getting a held robot moving again from its odometry (minav_core/unblock.py)."""

import numpy as np

from minav_core.unblock import STOP, Unblocker

ROBOT = {"vx_max": 0.5, "vy_max": 0.25, "control_hz": 2.0}
AHEAD = np.array([[1.0, 0.0, 0.4]], dtype=np.float32)  # full speed ahead, turning left


def test_a_robot_whose_odometry_shows_no_forward_motion_slides_to_the_side_it_turns_to():
    u = Unblocker({"enabled": True, "progress": 0.3}, ROBOT, 1)
    assert np.array_equal(u.adjust([0], AHEAD, None), AHEAD)  # first step: nothing to judge
    held = u.adjust([0], AHEAD, [[0.01, 0.0, 0.2]])  # 0.25 m asked, 0.01 m done
    assert held.tolist() == [[-1.0, 1.0, np.float32(0.4)]]
    free = u.adjust([0], AHEAD, [[0.0, 0.12, 0.2]])  # it slid: the forward step was not asked
    assert np.array_equal(free, AHEAD)
    assert np.array_equal(u.adjust([0], AHEAD, [[0.2, 0.0, 0.2]]), AHEAD)  # it moved as asked


def test_a_robot_without_sideways_motion_turns_and_a_disabled_one_presses_on():
    diff = Unblocker({"enabled": True, "progress": 0.3}, ROBOT | {"vy_max": 0.0}, 2)
    diff.adjust([0, 1], np.repeat(AHEAD * [1, 1, -1], 2, 0), None)
    turned = diff.adjust([0, 1], np.repeat(AHEAD * [1, 1, -1], 2, 0), [[0.0, 0.0, 0.0], [0.2, 0.0, 0.0]])
    assert turned[0].tolist() == [-1.0, 0.0, -1.0] and np.array_equal(turned[1], AHEAD[0] * [1, 1, -1])
    off = Unblocker({"enabled": False, "progress": 0.3}, ROBOT, 1)
    off.adjust([0], AHEAD, None)
    assert np.array_equal(off.adjust([0], AHEAD, [[0.0, 0.0, 0.0]]), AHEAD)
    assert np.array_equal(Unblocker(None, ROBOT, 1).adjust([0], AHEAD, [[0.0, 0.0, 0.0]]), AHEAD)


def test_a_new_episode_forgets_the_last_command():
    u = Unblocker({"enabled": True, "progress": 0.3}, ROBOT, 1)
    u.adjust([0], AHEAD, None)
    u.reset([0])
    assert np.array_equal(u.last[0], STOP)
    assert np.array_equal(u.adjust([0], AHEAD, [[0.0, 0.0, 0.0]]), AHEAD)  # standing still was what it asked
