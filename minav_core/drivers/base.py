"""What a real robot offers a driver: a camera, a velocity-commanded base, a range sensor (the guard's), a clock,
and where it has one, an odometer.

A middleware adapter (ROS 2 in `ros2.py`) implements these small protocols;
`DriverRobot` turns them into the `Robot` interface the collection and navigation loops use.
"""

from __future__ import annotations

import time
from typing import Protocol, runtime_checkable

import numpy as np

from minav_core.drivers.ranges import RangePoints


class DriverError(ValueError):
    """A live robot that cannot be reached or stopped delivering (no camera frame, range reading or odometry in time)."""


@runtime_checkable
class Camera(Protocol):
    def latest_frame(self) -> np.ndarray | None:
        """The newest RGB frame, uint8 [h, w, 3] at the camera's own size, or None before the first one."""


@runtime_checkable
class VelocityBase(Protocol):
    def command(self, vx: float, vy: float, wz: float) -> None:
        """Publish a robot-frame velocity command (m/s, m/s, rad/s); the base holds it until the next."""


@runtime_checkable
class RangeSensor(Protocol):
    def latest_ranges(self) -> RangePoints | None:
        """The newest obstacle points in the body frame (bearing, distance from the centre, what the
        sensor sees); None before the first reading."""


@runtime_checkable
class Odometer(Protocol):
    def latest_pose(self) -> tuple[float, float, float] | None:
        """The newest odometry pose (x, y in metres, yaw in rad) in the odometry frame; None before
        the first reading."""


class Clock(Protocol):
    def now(self) -> float:
        """Seconds on a monotonic clock."""

    def sleep_until(self, t: float) -> None:
        """Return at time t (at once if t has passed)."""


class MonotonicClock:
    """Wall time for a live robot."""

    def now(self) -> float:
        return time.monotonic()

    def sleep_until(self, t: float) -> None:
        delay = t - time.monotonic()
        if delay > 0:
            time.sleep(delay)
