"""ROS 2 adapter: camera topic in, Twist or TwistStamped out, LaserScan or PointCloud2 for the
guard, Odometry for the robot's motion; rclpy only inside `connect_ros2`.

The message handling is plain Python on message objects (rclpy's or rosbags'): an image
message -> RGB frame, a LaserScan or PointCloud2 -> body-frame obstacle points (ranges.py), a
velocity -> Twist fields, a nav_msgs/Odometry -> its pose (x, y, yaw). `Ros2Io` keeps the latest
frame, obstacle points and odometry pose with their arrival time and is the `Camera`, `VelocityBase`,
`RangeSensor` and `Odometer` of a `DriverRobot`; `connect_ros2` wires it to a live rclpy
node spun in a background thread (subscribing to odometry where `ros2.odometry_topic` names it).
"""

from __future__ import annotations

import sys
import threading
from typing import Callable

import numpy as np

from minav_core.config import CameraConfig, Ros2Config, RobotConfig
from minav_core.drivers.base import Clock, DriverError, MonotonicClock
from minav_core.drivers.ranges import RangePoints, laserscan_points, pointcloud2_points
from minav_core.importers.images import FitMode, image_message_to_rgb
from minav_core.importers.odometry import odometry_message_pose


# ---------------------------------------------------------------- pure message handling
def fill_twist(msg, vx: float, vy: float, wz: float):
    """Write a robot-frame velocity into a geometry_msgs/Twist (all other components zero); -> msg."""
    msg.linear.x, msg.linear.y, msg.linear.z = float(vx), float(vy), 0.0
    msg.angular.x, msg.angular.y, msg.angular.z = 0.0, 0.0, float(wz)
    return msg


def fill_twist_stamped(msg, vx: float, vy: float, wz: float, stamp, frame_id: str):
    """The same into a geometry_msgs/TwistStamped with its header (stamp: a builtin_interfaces/Time); -> msg."""
    msg.header.stamp, msg.header.frame_id = stamp, frame_id
    fill_twist(msg.twist, vx, vy, wz)
    return msg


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
    callbacks); one older than `cfg.sensor_timeout` reads as missing, which makes the driver stop.
    """

    def __init__(self, cfg: Ros2Config, robot_cfg: RobotConfig, publish: Callable[[float, float, float], None],
                 clock: Clock | None = None):
        self.cfg, self.robot_cfg, self.publish = cfg, robot_cfg, publish
        self.clock = clock or MonotonicClock()
        self._lock = threading.Lock()
        self._image: tuple[float, object] | None = None  # (arrival time, message): decoded only when read
        self._scan: tuple[float, RangePoints] | None = None  # (arrival time, the guard's obstacle points)
        self._odometry: tuple[float, tuple[float, float, float]] | None = None  # (arrival time, pose)

    def on_image(self, msg) -> None:
        with self._lock:
            self._image = (self.clock.now(), msg)

    def on_scan(self, msg) -> None:
        points = guard_points(msg, self.cfg)
        with self._lock:
            self._scan = (self.clock.now(), points)

    def on_odometry(self, msg) -> None:
        pose = odometry_message_pose(msg)
        with self._lock:
            self._odometry = (self.clock.now(), pose)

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
    """An rclpy node with the image, guard (and odometry) subscriptions and the velocity publisher, spinning in a thread."""

    def __init__(self, cfg: Ros2Config, robot_cfg: RobotConfig):
        try:
            import rclpy
            from geometry_msgs.msg import Twist, TwistStamped
            from rclpy.executors import SingleThreadedExecutor
            from rclpy.qos import qos_profile_sensor_data
            from sensor_msgs.msg import CompressedImage, Image, LaserScan, PointCloud2
            if cfg.odometry_topic:
                from nav_msgs.msg import Odometry
        except ImportError as exc:
            raise DriverError(f"--robot ros2 needs a sourced ROS 2 installation with rclpy ({exc})") from None
        if not rclpy.ok():
            rclpy.init()
        self._rclpy = rclpy
        self.node = rclpy.create_node(cfg.node_name)
        if cfg.command_type == "twist_stamped":
            publisher = self.node.create_publisher(TwistStamped, cfg.command_topic, 10)
            clock = self.node.get_clock()

            def publish(vx, vy, wz):
                publisher.publish(fill_twist_stamped(TwistStamped(), vx, vy, wz, clock.now().to_msg(),
                                                     cfg.command_frame_id))
        else:
            publisher = self.node.create_publisher(Twist, cfg.command_topic, 10)

            def publish(vx, vy, wz):
                publisher.publish(fill_twist(Twist(), vx, vy, wz))
        self.io = Ros2Io(cfg, robot_cfg, publish)
        image_type = Image if cfg.image_type == "raw" else CompressedImage
        self.node.create_subscription(image_type, cfg.image_topic, self.io.on_image, qos_profile_sensor_data)
        if cfg.guard_type != "none":
            guard_type = PointCloud2 if cfg.guard_type == "pointcloud2" else LaserScan
            self.node.create_subscription(guard_type, cfg.scan_topic, self.io.on_scan, qos_profile_sensor_data)
        if cfg.odometry_topic:
            self.node.create_subscription(Odometry, cfg.odometry_topic, self.io.on_odometry, qos_profile_sensor_data)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self.executor.spin, name="minav-ros2", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self.io.command(0.0, 0.0, 0.0)
        self.executor.shutdown()
        self.node.destroy_node()
        if self._rclpy.ok():
            self._rclpy.shutdown()


def connect_ros2(cfg: Ros2Config, robot_cfg: RobotConfig, camera_cfg: CameraConfig, fit: FitMode = "center_crop"):
    """-> (DriverRobot on the live topics, the connection to close afterwards). The pipeline passes
    params.yaml's sections; `minav navigate` the artifact's robot and camera and a robot file's topics.
    The robot reads odometry where cfg.odometry_topic names a topic; with cfg.guard_type none it
    drives unguarded, after a warning on stderr."""
    from minav_core.drivers.robot import DriverRobot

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
