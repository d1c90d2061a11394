"""What a robot-side run drives with, without params.yaml: the artifact's robot, camera and frame
fit (its config.json, as it was trained), and the robot file's ROS 2 topics and collision guard.

    # robot.yaml, for `minav navigate --robot ros2 --robot-config robot.yaml`; every key optional
    ros2:                          # minav_core.config.Ros2Config
      image_topic: /camera/image_raw
      image_type: raw              # raw | compressed
      command_topic: /cmd_vel
      scan_topic: /scan
      scan_yaw_deg: 0.0            # the scanner's zero angle from the robot's forward axis
      scan_x_offset: 0.0           # metres ahead of the body centre
      sensor_timeout: 1.0          # seconds: an older frame, scan or odometry stops the robot
      odometry_topic: /odom        # nav_msgs/Odometry (null: none; a map-mode policy then refuses to start)
      node_name: minav
    guard:                         # default: the artifact's (the robot it was trained for)
      guard_distance: 0.3          # stop forward motion this close to an obstacle ahead, metres
      guard_fov_deg: 60.0          # width of the scan fan the guard reads, degrees
      radius: 0.15                 # the body's radius, metres (the guard keeps guard_distance from it)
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
