"""On PYTHONPATH of a bridge process under test: the fake rclpy of tests/_fake_rclpy.py, set up
from $MINAV_FAKE_ROS, stands in for a sourced ROS 2 (no env variable: nothing happens)."""

import os
import sys

if os.environ.get("MINAV_FAKE_ROS"):
    sys.path.append(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    import _fake_rclpy

    sys.path.pop()
    _fake_rclpy.install_from_env()
