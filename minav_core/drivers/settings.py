"""What a robot-side run drives with, without params.yaml: the artifact's robot, camera and frame
fit (its config.json, as it was trained), and the robot file's ROS 2 topics and collision guard.

    # robot.yaml, for `minav navigate --robot ros2 --robot-config robot.yaml`; every key optional
    ros2:                          # minav_core.config.Ros2Config
      image_topic: /camera/image_raw
      image_type: raw              # raw | compressed
      command_topic: /cmd_vel
      command_type: twist          # twist | twist_stamped (ROS 2 Jazzy's diff_drive_controller)
      command_frame_id: base_link  # twist_stamped: header.frame_id
      guard_type: laserscan        # laserscan | pointcloud2 (a Go2's LiDAR) | none (unguarded, with a warning)
      scan_topic: /scan            # the guard's LaserScan or PointCloud2
      scan_yaw_deg: 0.0            # the scanner's zero angle from the robot's forward axis
      scan_x_offset: 0.0           # metres ahead of the body centre
      cloud_z_min: -0.1            # pointcloud2: obstacles between these heights in the sensor frame, metres
      cloud_z_max: 0.5
      cloud_range_min: 0.0         # pointcloud2: closer points are the robot's own body
      sensor_timeout: 1.0          # seconds: an older frame, scan or odometry stops the robot
      odometry_topic: /odom        # nav_msgs/Odometry (null: none; a map-mode policy then refuses to start)
      node_name: minav
      python: /usr/bin/python3     # ROS 2's Python (Humble 3.10, Jazzy 3.12): rclpy runs in a bridge (null: in-process)
    guard:                         # default: the artifact's (the robot it was trained for)
      guard_distance: 0.3          # stop translation this close to an obstacle in its direction, metres
      guard_fov_deg: 60.0          # width of the fan around the direction of motion the guard reads, degrees
      radius: 0.15                 # the footprint's circumscribed radius, metres (the guard keeps guard_distance
                                   # from it; an obstacle inside it stops turning)
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, ValidationError

from minav_core.checkpoint import CONFIG, CheckpointError
from minav_core.config import CameraConfig, RobotConfig, Ros2Config, Section, _format_error, load_model


class GuardConfig(Section):
    guard_distance: float | None = Field(None, ge=0)  # metres; None: the artifact's robot.guard_distance
    guard_fov_deg: float | None = Field(None, gt=0, le=180)  # degrees; None: the artifact's
    radius: float | None = Field(None, gt=0)  # metres; None: the artifact's


class RobotFile(Section):
    ros2: Ros2Config = Ros2Config()
    guard: GuardConfig = GuardConfig()


class ArtifactRobot(Section):
    """config.json's robot (ranges, rates, smoothing, guard), camera (the image size frames are
    fitted to) and fit (center_crop | stretch), as training saw them."""

    robot: RobotConfig
    camera: CameraConfig
    fit: Literal["center_crop", "stretch"]


def load_robot_file(path: str | Path) -> RobotFile:
    """A robot file (YAML: ros2, guard); ParamsError with one line naming the key."""
    return load_model(path, RobotFile, "a robot file with ros2 and guard sections")


def artifact_robot(policy_dir: str | Path, meta: dict, guard: GuardConfig = GuardConfig()) -> ArtifactRobot:
    """The artifact's robot, camera and fit, with the guard keys the robot file sets."""
    try:
        found = ArtifactRobot.model_validate({k: meta[k] for k in ("robot", "camera", "fit") if k in meta})
    except ValidationError as err:
        raise CheckpointError(f"{_format_error(Path(policy_dir) / CONFIG, err)} (an artifact shipped by this "
                              "version carries robot, camera and fit)") from None
    return found.model_copy(update={"robot": found.robot.model_copy(update=guard.model_dump(exclude_none=True))})
