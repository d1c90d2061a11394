"""ROS 2 adapter: camera topic in, Twist or TwistStamped out, LaserScan or PointCloud2 for the
guard, Odometry for the robot's motion; rclpy only inside `connect_ros2`.

`connect_ros2` feeds a `Ros2Io` (ros2_io.py: the latest frame, obstacle points and odometry
pose with their arrival times) from the rclpy node (rclpy_side.py) in this process, or from one
in a bridge process under `ros2.python` (bridge.py), and makes the `DriverRobot` that reads it.
"""

from __future__ import annotations

import sys

from minav_core.config import CameraConfig, Ros2Config, RobotConfig
from minav_core.drivers.base import DriverError
from minav_core.drivers.rclpy_side import Ros2Node
from minav_core.drivers.ros2_io import Ros2Io
from minav_core.importers.images import FitMode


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
