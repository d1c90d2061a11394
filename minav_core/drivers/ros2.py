"""ROS 2 adapter: camera topic in, Twist or TwistStamped out, LaserScan or PointCloud2 for the
guard, Odometry for the robot's motion; rclpy only inside `connect_ros2`.

The message handling is plain Python on message objects (rclpy's or rosbags'): an image
message -> RGB frame, a LaserScan or PointCloud2 -> body-frame obstacle points (ranges.py), a
nav_msgs/Odometry -> its pose (x, y, yaw). `Ros2Io` keeps the latest frame, obstacle points and
odometry pose with their arrival time and is the `Camera`, `VelocityBase`, `RangeSensor` and
`Odometer` of a `DriverRobot`; `connect_ros2` wires it to the rclpy node (rclpy_side.py) in this
process, or in a bridge process under `ros2.python` (bridge.py).
"""

from __future__ import annotations

import sys
import threading
from typing import Callable

import numpy as np

from minav_core.config import CameraConfig, Ros2Config, RobotConfig
from minav_core.drivers.base import Clock, DriverError, MonotonicClock
from minav_core.drivers.ranges import RangePoints, laserscan_points, pointcloud2_points
from minav_core.drivers.rclpy_side import Ros2Node
from minav_core.importers.images import FitMode, image_message_to_rgb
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


# ---------------------------------------------------------------- live wiring (needs a ROS 2 install)
class Ros2Connection:
    """The rclpy node in this process (its Python has rclpy), feeding a `Ros2Io`."""

    def __init__(self, cfg: Ros2Config, robot_cfg: RobotConfig):
        self.io = Ros2Io(cfg, robot_cfg, lambda vx, vy, wz: self.node.publish(vx, vy, wz))
        try:
            self.node = Ros2Node(cfg, self.io.on_image, self.io.on_scan, self.io.on_odometry)
        except ImportError as exc:
            raise DriverError(f"--robot ros2 needs a sourced ROS 2 installation with rclpy ({exc}); for a ROS 2 "
                              "built for another Python, set ros2.python to it (e.g. /usr/bin/python3)") from None

    def close(self) -> None:
        self.node.close()


def connect_ros2(cfg: Ros2Config, robot_cfg: RobotConfig, camera_cfg: CameraConfig, fit: FitMode = "center_crop"):
    """-> (DriverRobot on the live topics, the connection to close afterwards). The pipeline passes
    params.yaml's sections; `minav navigate` the artifact's robot and camera and a robot file's topics.
    The robot reads odometry where cfg.odometry_topic names a topic; with cfg.guard_type none it
    drives unguarded, after a warning on stderr. With cfg.python, rclpy runs in a bridge process
    under that interpreter (drivers/bridge.py)."""
    from minav_core.drivers.robot import DriverRobot

    if cfg.python:
        from minav_core.drivers.bridge import BridgeConnection

        conn = BridgeConnection(cfg, robot_cfg)
    else:
        conn = Ros2Connection(cfg, robot_cfg)
    guarded = cfg.guard_type != "none"
    if not guarded:
        print("warning: ros2.guard_type is none: the robot drives with no collision guard; nothing stops it "
              "before an obstacle", file=sys.stderr)
    topics = ", ".join(t for t in (cfg.image_topic, cfg.scan_topic if guarded else None, cfg.odometry_topic) if t)
    robot = DriverRobot(conn.io, conn.io, conn.io if guarded else None, robot_cfg, camera_cfg, fit=fit,
                        sensor_timeout=cfg.sensor_timeout, description=f"ros2 ({topics} -> {cfg.command_topic})",
                        odometer=conn.io if cfg.odometry_topic else None)
    return robot, conn
