"""The simulated wheel odometer (minav_core/sim/odometer.py): what a robot's wheels report."""

import math

import numpy as np
import pytest

from minav_core.config import CameraConfig, OdometerConfig, RobotConfig, WorldConfig
from minav_core.sim.odometer import WheelOdometer, wheel_motion
from minav_core.sim.robot import SimRobot
from minav_core.sim.world import World

EXACT = OdometerConfig(error_scale=0.0)


def test_wheel_motion_integrates_a_constant_twist_into_its_arc():
    v, w, dt, ticks = 0.4, 0.8, 0.05, 10
    ramp = np.tile([v, 0.0, w], (1, ticks, 1))
    t = dt * ticks
    exact = [v / w * math.sin(w * t), v / w * (1 - math.cos(w * t)), w * t]
    np.testing.assert_allclose(wheel_motion(ramp, dt)[0], exact, atol=1e-4)
    side = wheel_motion(np.tile([0.0, 0.2, 0.0], (2, ticks, 1)), dt)  # pure sway: along y
    np.testing.assert_allclose(side, [[0.0, 0.1, 0.0]] * 2, atol=1e-12)


def test_exact_odometer_reads_the_wheel_motion():
    z = np.array([[0.2, -0.05, 0.3], [0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(WheelOdometer(EXACT, [0, 1], 0.5).read(z), z)


def test_scale_error_persists_per_robot_and_bias_wanders_slowly():
    cfg = OdometerConfig(relative_noise=0.0, translation_noise_m=0.0, yaw_noise_rad=0.0)
    odo = WheelOdometer(cfg, list(range(400)), 0.5)
    z = np.tile([0.25, 0.1, 0.0], (400, 1))
    first, later = odo.read(z), odo.read(z)
    ratio_first, ratio_later = first[:, :2] / z[:, :2], later[:, :2] / z[:, :2]
    np.testing.assert_allclose(ratio_first, ratio_later)  # the same scale error every step
    assert np.std(ratio_first) == pytest.approx(cfg.scale_std, rel=0.15)
    bias = first[:, 2] / 0.5  # no turn: the reading is the yaw-rate bias
    assert np.std(np.degrees(bias)) == pytest.approx(cfg.yaw_bias_std_deg_s, rel=0.15)
    assert np.corrcoef(first[:, 2], later[:, 2])[0, 1] > 0.99  # 120 s correlation: one step barely moves it


def test_each_robot_reads_the_same_alone_and_in_a_batch():
    cfg = OdometerConfig()
    z = np.random.default_rng(0).normal(size=(3, 3))
    batch = WheelOdometer(cfg, [[0, 7, 0], [0, 7, 1], [0, 7, 2]], 0.5)
    alone = WheelOdometer(cfg, [[0, 7, 1]], 0.5)
    for _ in range(3):
        np.testing.assert_array_equal(batch.read(z)[1], alone.read(z[1:2])[0])
    assert not np.allclose(batch.read(z)[0], batch.read(z)[1])


def test_wheels_slip_where_a_wall_holds_the_body():
    """Driven into a wall (no guard), the wheels report motion the body does not make."""
    world, cam = World.from_config(WorldConfig(name="simple")), CameraConfig(width=32, height=32)
    unguarded = RobotConfig(guard_distance=0.0)
    with SimRobot(world, unguarded, cam, odometer=EXACT) as robot:
        robot.reset([8.5, 5.0, 0.0])  # facing the east wall, its face at x = 9
        reported = 0.0
        for _ in range(8):
            robot.send([1.0, 0.0, 0.0])
            robot.step()
            reported += robot.odometry[0]
        moved = robot.pose[0] - 8.5
        assert moved < 0.5 - unguarded.radius + 0.02  # held by the wall (its face 0.5 m from the centre)
        assert reported > 2 * moved  # the wheels went on
