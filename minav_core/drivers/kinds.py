"""The robots a command can drive (`--robot` of collect-robot and navigate)."""

from __future__ import annotations

import enum


class RobotKind(str, enum.Enum):
    sim = "sim"  # the simulator of params.yaml, through the same driver loop
    ros2 = "ros2"  # live ROS 2 topics (drivers/ros2.py)
