"""Recorded velocity commands: read Twist messages, measure what falls outside the robot's ranges.

The mapping to normalized actions is the simulator's own inverse (`velocity_to_action` in
minav_core.sim.robot): vx in [0, vx_max] -> a_x in [-1, 1], vy and wz symmetric, clipped.
"""

from __future__ import annotations

import numpy as np

from minav_core.config import RobotConfig


def out_of_range_fraction(velocity: np.ndarray, robot: RobotConfig) -> float:
    """Share of rows (vx, vy, wz) outside [0, vx_max] x [-vy_max, vy_max] x [-w_max, w_max], i.e. clipped."""
    v = np.asarray(velocity, dtype=np.float64)
    if len(v) == 0:
        return 0.0
    eps = 1e-9
    outside = ((v[:, 0] < -eps) | (v[:, 0] > robot.vx_max + eps)
               | (np.abs(v[:, 1]) > robot.vy_max + eps) | (np.abs(v[:, 2]) > robot.w_max + eps))
    return float(np.mean(outside))


def twist_to_velocity(msg) -> tuple[float, float, float]:
    """geometry_msgs/Twist or TwistStamped (rosbags or rclpy object) -> (vx, vy, wz)."""
    twist = msg.twist if hasattr(msg, "twist") else msg
    return float(twist.linear.x), float(twist.linear.y), float(twist.angular.z)
