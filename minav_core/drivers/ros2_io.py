"""The ROS 2 adapter's state, rclpy-free: the latest frame, guard points and odometry pose from
message objects (rclpy's, rosbags', or the bridge's copies), read by a `DriverRobot`.

An image message -> RGB frame, a LaserScan or PointCloud2 -> body-frame obstacle points
(ranges.py), a nav_msgs/Odometry -> its pose (x, y, yaw). `Ros2Io` is the `Camera`,
`VelocityBase`, `RangeSensor` and `Odometer` of a `DriverRobot`; ros2.py feeds it from an rclpy
node in this process, bridge.py from one in a bridge process.
"""

from __future__ import annotations

import threading
from typing import Callable

import numpy as np

from minav_core.config import Ros2Config, RobotConfig
from minav_core.drivers.base import Clock, MonotonicClock
from minav_core.drivers.ranges import RangePoints, laserscan_points, pointcloud2_points
from minav_core.importers.images import image_message_to_rgb
from minav_core.importers.odometry import odometry_message_pose


# ---------------------------------------------------------------- pure message handling
def guard_points(msg, cfg: Ros2Config) -> RangePoints:
    """The guard's message (LaserScan or PointCloud2, as cfg.guard_type says) -> body-frame obstacle points."""
    if cfg.guard_type == "pointcloud2":
        return pointcloud2_points(msg, cfg.scan_yaw_deg, cfg.scan_x_offset, cfg.cloud_z_min, cfg.cloud_z_max,
                                  cfg.cloud_range_min)
    return laserscan_points(msg, cfg.scan_yaw_deg, cfg.scan_x_offset)


# ---------------------------------------------------------------- the adapter state
class Ros2Io:
    """Latest frame, scan and odometry pose with their arrival times; publishes velocities through `publish`.

    Feed it with `on_image(msg)`, `on_scan(msg)` and `on_odometry(msg)` (rclpy subscription
    callbacks; the bridge's client passes `age`, how long ago the bridge received it); one older
    than `cfg.sensor_timeout` reads as missing, which makes the driver stop.
    """

    def __init__(self, cfg: Ros2Config, robot_cfg: RobotConfig, publish: Callable[[float, float, float], None],
                 clock: Clock | None = None):
        self.cfg, self.robot_cfg, self.publish = cfg, robot_cfg, publish
        self.clock = clock or MonotonicClock()
        self._lock = threading.Lock()
        self._image: tuple[float, object] | None = None  # (arrival time, message): decoded only when read
        self._scan: tuple[float, RangePoints] | None = None  # (arrival time, the guard's obstacle points)
        self._odometry: tuple[float, tuple[float, float, float]] | None = None  # (arrival time, pose)

    def on_image(self, msg, age: float = 0.0) -> None:
        with self._lock:
            self._image = (self.clock.now() - age, msg)

    def on_scan(self, msg, age: float = 0.0) -> None:
        points = guard_points(msg, self.cfg)
        with self._lock:
            self._scan = (self.clock.now() - age, points)

    def on_odometry(self, msg, age: float = 0.0) -> None:
        pose = odometry_message_pose(msg)
        with self._lock:
            self._odometry = (self.clock.now() - age, pose)

    def _fresh(self, entry):
        if entry is None or self.clock.now() - entry[0] > self.cfg.sensor_timeout:
            return None
        return entry[1]

    # Camera
    def latest_frame(self) -> np.ndarray | None:
        with self._lock:
            msg = self._fresh(self._image)
        return None if msg is None else image_message_to_rgb(msg)

    # RangeSensor
    def latest_ranges(self) -> RangePoints | None:
        with self._lock:
            return self._fresh(self._scan)

    # Odometer
    def latest_pose(self) -> tuple[float, float, float] | None:
        with self._lock:
            return self._fresh(self._odometry)

    # VelocityBase
    def command(self, vx: float, vy: float, wz: float) -> None:
        self.publish(vx, vy, wz)
