"""ROS 2 odometry messages as `rosbags` objects (the field names rclpy gives): nav_msgs/Odometry
and tf2_msgs/TFMessage of planar poses (x, y, yaw), for the importer and driver tests."""

import math

import numpy as np
from rosbags.typesys import Stores, get_typestore

TS = get_typestore(Stores.ROS2_HUMBLE)
NS = 1_000_000_000


def quaternion(yaw: float):
    return TS.types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def header(t_ns: int, frame: str):
    stamp = TS.types["builtin_interfaces/msg/Time"](sec=t_ns // NS, nanosec=t_ns % NS)
    return TS.types["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)


def odometry_msg(pose, t_ns: int = 0):
    """nav_msgs/Odometry of base_link at pose (x, y, yaw) in odom."""
    types = TS.types
    vec = types["geometry_msgs/msg/Vector3"]
    p = types["geometry_msgs/msg/Pose"](position=types["geometry_msgs/msg/Point"](x=float(pose[0]), y=float(pose[1]), z=0.0),
                                        orientation=quaternion(float(pose[2])))
    still = types["geometry_msgs/msg/Twist"](linear=vec(x=0.0, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=0.0))
    return types["nav_msgs/msg/Odometry"](
        header=header(t_ns, "odom"), child_frame_id="base_link",
        pose=types["geometry_msgs/msg/PoseWithCovariance"](pose=p, covariance=np.zeros(36)),
        twist=types["geometry_msgs/msg/TwistWithCovariance"](twist=still, covariance=np.zeros(36)))


def tf_msg(transforms: list[tuple[str, str, np.ndarray]], t_ns: int = 0):
    """tf2_msgs/TFMessage of (parent, child, pose of child in parent) transforms."""
    types = TS.types
    vec = types["geometry_msgs/msg/Vector3"]
    return types["tf2_msgs/msg/TFMessage"](transforms=[
        types["geometry_msgs/msg/TransformStamped"](
            header=header(t_ns, parent), child_frame_id=child,
            transform=types["geometry_msgs/msg/Transform"](translation=vec(x=float(p[0]), y=float(p[1]), z=0.0),
                                                           rotation=quaternion(float(p[2]))))
        for parent, child, p in transforms])
