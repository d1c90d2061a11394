"""ROS 2 adapter: camera topic in, Twist out, LaserScan for the guard, Odometry for the robot's
motion; rclpy only inside `connect_ros2`.

The message handling is plain Python on message objects (rclpy's or rosbags'): an image
message -> RGB frame, a LaserScan -> nearest distance ahead in the guard fan, a velocity
-> Twist fields, a nav_msgs/Odometry -> its pose (x, y, yaw). `Ros2Io` keeps the latest
frame, scan and odometry pose with their arrival time and is the `Camera`, `VelocityBase`,
`RangeSensor` and `Odometer` of a `DriverRobot`; `connect_ros2` wires it to a live rclpy
node spun in a background thread (subscribing to odometry where `ros2.odometry_topic` names it).
"""

from __future__ import annotations

import math
import threading
from typing import Callable

import numpy as np

from minav_core.config import CameraConfig, Ros2Config, RobotConfig
from minav_core.drivers.base import Clock, DriverError, MonotonicClock
from minav_core.importers.images import FitMode, image_message_to_rgb
from minav_core.importers.odometry import odometry_message_pose


# ---------------------------------------------------------------- pure message handling
def scan_nearest_ahead(ranges, angle_min: float, angle_increment: float, range_min: float, range_max: float,
                       fov_deg: float, yaw_deg: float = 0.0, x_offset: float = 0.0) -> float:
    """Nearest return within +-fov/2 of the robot's heading, as a distance from the body centre (inf if clear).

    Readings outside [range_min, range_max] or NaN are invalid and ignored; +inf means no return.
    The scanner sits x_offset ahead of the centre with its zero angle at yaw_deg from the heading.
    """
    r = np.asarray(ranges, dtype=np.float64)
    theta = np.radians(yaw_deg) + angle_min + angle_increment * np.arange(r.size)
    theta = (theta + math.pi) % (2 * math.pi) - math.pi  # bearing from the robot's heading
    valid = np.isfinite(r) & (r >= range_min) & (r <= range_max) & (np.abs(theta) <= math.radians(fov_deg) / 2)
    if not valid.any():
        return math.inf
    x, y = x_offset + r[valid] * np.cos(theta[valid]), r[valid] * np.sin(theta[valid])
    return float(np.min(np.hypot(x, y)))


def laserscan_nearest_ahead(msg, fov_deg: float, yaw_deg: float = 0.0, x_offset: float = 0.0) -> float:
    """sensor_msgs/LaserScan -> `scan_nearest_ahead`."""
    return scan_nearest_ahead(msg.ranges, msg.angle_min, msg.angle_increment, msg.range_min, msg.range_max,
                              fov_deg, yaw_deg, x_offset)


def fill_twist(msg, vx: float, vy: float, wz: float):
    """Write a robot-frame velocity into a geometry_msgs/Twist (all other components zero); -> msg."""
    msg.linear.x, msg.linear.y, msg.linear.z = float(vx), float(vy), 0.0
    msg.angular.x, msg.angular.y, msg.angular.z = 0.0, 0.0, float(wz)
    return msg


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
        self._scan: tuple[float, float] | None = None  # (arrival time, nearest distance ahead)
        self._odometry: tuple[float, tuple[float, float, float]] | None = None  # (arrival time, pose)

    def on_image(self, msg) -> None:
        with self._lock:
            self._image = (self.clock.now(), msg)

    def on_scan(self, msg) -> None:
        nearest = laserscan_nearest_ahead(msg, self.robot_cfg.guard_fov_deg, self.cfg.scan_yaw_deg,
                                          self.cfg.scan_x_offset)
        with self._lock:
            self._scan = (self.clock.now(), nearest)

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
    def nearest_ahead(self) -> float | None:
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
    """An rclpy node with the image, scan (and odometry) subscriptions and the Twist publisher, spinning in a thread."""

    def __init__(self, cfg: Ros2Config, robot_cfg: RobotConfig):
        try:
            import rclpy
            from geometry_msgs.msg import Twist
            from rclpy.executors import SingleThreadedExecutor
            from rclpy.qos import qos_profile_sensor_data
            from sensor_msgs.msg import CompressedImage, Image, LaserScan
            if cfg.odometry_topic:
                from nav_msgs.msg import Odometry
        except ImportError as exc:
            raise DriverError(f"--robot ros2 needs a sourced ROS 2 installation with rclpy ({exc})") from None
        if not rclpy.ok():
            rclpy.init()
        self._rclpy = rclpy
        self.node = rclpy.create_node(cfg.node_name)
        publisher = self.node.create_publisher(Twist, cfg.command_topic, 10)
        self.io = Ros2Io(cfg, robot_cfg, lambda vx, vy, wz: publisher.publish(fill_twist(Twist(), vx, vy, wz)))
        image_type = Image if cfg.image_type == "raw" else CompressedImage
        self.node.create_subscription(image_type, cfg.image_topic, self.io.on_image, qos_profile_sensor_data)
        self.node.create_subscription(LaserScan, cfg.scan_topic, self.io.on_scan, qos_profile_sensor_data)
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
    The robot reads odometry where cfg.odometry_topic names a topic."""
    from minav_core.drivers.robot import DriverRobot

    conn = Ros2Connection(cfg, robot_cfg)
    topics = ", ".join(t for t in (cfg.image_topic, cfg.scan_topic, cfg.odometry_topic) if t)
    robot = DriverRobot(conn.io, conn.io, conn.io, robot_cfg, camera_cfg, fit=fit,
                        sensor_timeout=cfg.sensor_timeout, description=f"ros2 ({topics} -> {cfg.command_topic})",
                        odometer=conn.io if cfg.odometry_topic else None)
    return robot, conn
