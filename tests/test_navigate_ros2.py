"""`minav navigate --robot ros2` and the ROS 2 wiring on a stand-in rclpy (tests/_fake_rclpy.py):
the odometry subscription, the check before the first command of what the artifact needs
against what the robot gives (a map-mode policy: odometry; frames no smaller than its input),
and the whole run through the bridge process (ros2.python)."""

import json
import shutil

import numpy as np
import pytest
from PIL import Image

from minav_core.config import CameraConfig, RobotConfig, Ros2Config
from minav_core.drivers.ros2 import connect_ros2
from tests import _fake_rclpy

pytest.importorskip("rosbags")
from tests._odometry_msgs import odometry_msg  # noqa: E402
from tests.test_drivers import _image_msg, _ring, _scan  # noqa: E402
from tests.test_navigate import _map_artifact, _untrained_artifact  # noqa: E402

CAMERA = {"width": 32, "height": 32}  # tiny_params' camera, which the test artifacts were made for


def _deployable(source, target):
    """A copy of a test artifact (it carries tiny_params' robot, camera and fit, as a shipped one does)."""
    return shutil.copytree(source, target)


@pytest.fixture(scope="module")
def map_policy(tmp_path_factory):
    root = tmp_path_factory.mktemp("ros2_map")
    return _deployable(_map_artifact(root / "made"), root / "policy")


@pytest.fixture(scope="module")
def image_policy(tmp_path_factory):
    root = tmp_path_factory.mktemp("ros2_image")
    return _deployable(_untrained_artifact(root / "made"), root / "policy")


def _latched(odometry: bool = True, size=(32, 32)) -> dict:
    frame = np.random.default_rng(0).integers(0, 256, (*size, 3), dtype=np.uint8)
    topics = {"/camera/image_raw": _image_msg(frame), "/scan": _scan(_ring())}
    return topics | ({"/odom": odometry_msg((0.0, 0.0, 0.0))} if odometry else {})


def _run(tmp_path, monkeypatch, policy, robot_yaml: str, max_steps: int = 2):
    from stages.navigate import RobotKind, main

    Image.fromarray(np.zeros((32, 32, 3), np.uint8)).save(tmp_path / "goal.png")
    (tmp_path / "robot.yaml").write_text(robot_yaml)
    monkeypatch.chdir(tmp_path)
    main(policy=policy, goal=tmp_path / "goal.png", robot=RobotKind.ros2, robot_config=tmp_path / "robot.yaml",
         max_steps=max_steps, log=tmp_path / "nav.jsonl")


def test_the_driver_subscribes_to_the_odometry_topic_and_reads_it(monkeypatch):
    bus = _fake_rclpy.install(monkeypatch, _latched())
    robot, connection = connect_ros2(Ros2Config(odometry_topic="/wheel/odom"), RobotConfig(), CameraConfig(**CAMERA))
    assert bus.subscribed == {"/camera/image_raw": "Image", "/scan": "LaserScan", "/wheel/odom": "Odometry"}
    assert robot.odometer is connection.io and "/wheel/odom" in robot.description
    connection.close()
    bus = _fake_rclpy.install(monkeypatch, _latched())
    robot, connection = connect_ros2(Ros2Config(odometry_topic=None), RobotConfig(), CameraConfig(**CAMERA))
    assert "/odom" not in bus.subscribed and robot.odometer is None
    connection.close()


def test_a_map_policy_runs_on_a_robot_with_odometry(map_policy, tmp_path, monkeypatch, capsys):
    bus = _fake_rclpy.install(monkeypatch, _latched())
    _run(tmp_path, monkeypatch, map_policy, "ros2:\n  sensor_timeout: 30\n")
    steps = [json.loads(line) for line in (tmp_path / "nav.jsonl").read_text().splitlines()]
    assert len(steps) == 3 and bus.subscribed["/odom"] == "Odometry"  # odometry reached the localizer
    assert any(vx != 0 for _, vx, _, _ in bus.published) and bus.published[-1][1:] == (0.0, 0.0, 0.0)
    assert "no arrival declared in 2 steps" in capsys.readouterr().out


def test_a_map_policy_stops_before_any_command_where_no_odometry_arrives(map_policy, tmp_path, monkeypatch, capsys):
    bus = _fake_rclpy.install(monkeypatch, _latched(odometry=False))
    with pytest.raises(SystemExit) as exit_info:
        _run(tmp_path, monkeypatch, map_policy, "ros2:\n  sensor_timeout: 0.2\n")
    err = capsys.readouterr().err
    assert exit_info.value.code == 1 and err.count("\n") == 1
    assert err == (f"error: {map_policy}: a map-mode policy localizes by the robot's odometry, and ros2 "
                   "(/camera/image_raw, /scan, /odom -> /cmd_vel): no odometry message within 0.2 s\n")
    assert bus.published and all(p[1:] == (0.0, 0.0, 0.0) for p in bus.published)  # standstill only
    assert not (tmp_path / "nav.jsonl").exists()


def test_a_map_policy_refuses_a_robot_file_without_an_odometry_topic(map_policy, tmp_path, monkeypatch, capsys):
    bus = _fake_rclpy.install(monkeypatch, _latched())
    with pytest.raises(SystemExit):
        _run(tmp_path, monkeypatch, map_policy, "ros2:\n  odometry_topic: null\n")
    assert capsys.readouterr().err == (f"error: {tmp_path / 'robot.yaml'}: ros2.odometry_topic is null, but {map_policy} "
                                       "is a map-mode policy, which localizes by the robot's odometry (name its "
                                       "nav_msgs/Odometry topic)\n")
    assert not bus.subscribed and not bus.published  # it never connected


def test_an_image_policy_needs_no_odometry(image_policy, tmp_path, monkeypatch):
    bus = _fake_rclpy.install(monkeypatch, _latched(odometry=False))
    _run(tmp_path, monkeypatch, image_policy, "ros2:\n  sensor_timeout: 30\n", max_steps=1)
    assert "/odom" not in bus.subscribed and len((tmp_path / "nav.jsonl").read_text().splitlines()) == 2


def test_twist_stamped_commands_carry_a_stamp_and_the_frame(monkeypatch):
    bus = _fake_rclpy.install(monkeypatch, _latched())
    cfg = Ros2Config(command_type="twist_stamped", command_frame_id="base_footprint", odometry_topic=None)
    robot, connection = connect_ros2(cfg, RobotConfig(), CameraConfig(**CAMERA))
    robot.observe()
    robot.send(np.array([1.0, 0.0, 0.5]))
    robot.step()
    connection.close()
    assert bus.publisher_types == {"/cmd_vel": "TwistStamped"}
    assert len(bus.headers) == len(bus.published) == 11  # ten ticks and the stop on close
    assert [h[1] for h in bus.headers] == ["base_footprint"] * 11 and bus.headers[-1][0] > bus.headers[0][0]
    assert bus.published[0][1] > 0 and bus.published[-1][1:] == (0.0, 0.0, 0.0)


def test_a_pointcloud_guard_subscribes_to_pointcloud2(monkeypatch):
    from tests.test_drivers import _cloud

    latched = _latched() | {"/lidar/points": _cloud([[0.3, 0.0, 0.1]])}  # an obstacle right ahead
    bus = _fake_rclpy.install(monkeypatch, latched)
    cfg = Ros2Config(guard_type="pointcloud2", scan_topic="/lidar/points", odometry_topic=None)
    robot, connection = connect_ros2(cfg, RobotConfig(), CameraConfig(**CAMERA))
    assert bus.subscribed == {"/camera/image_raw": "Image", "/lidar/points": "PointCloud2"}
    robot.send(np.array([1.0, 0.0, 0.0]))
    robot.step()
    connection.close()
    assert robot.guard_hits == 10 and all(p[1] == 0.0 for p in bus.published)


def test_an_unguarded_robot_is_only_one_asked_for_and_it_warns(monkeypatch, capsys):
    bus = _fake_rclpy.install(monkeypatch, _latched())
    robot, connection = connect_ros2(Ros2Config(guard_type="none", odometry_topic=None), RobotConfig(),
                                     CameraConfig(**CAMERA))
    assert "/scan" not in bus.subscribed and robot.ranges is None and "/scan" not in robot.description
    assert capsys.readouterr().err.startswith("warning: ros2.guard_type is none: the robot drives with no collision guard")
    connection.close()


def test_ctrl_c_during_navigation_stops_the_robot(image_policy, tmp_path, monkeypatch):
    from minav_core.deploy import Navigator
    from minav_core.drivers.navigate import navigate

    bus = _fake_rclpy.install(monkeypatch, _latched(odometry=False))
    robot, connection = connect_ros2(Ros2Config(odometry_topic=None, sensor_timeout=30), RobotConfig(),
                                     CameraConfig(**CAMERA))
    navigator = Navigator(image_policy)
    calls = {"n": 0}
    act = navigator.act

    def operator_presses_ctrl_c_at_the_third_step(*args, **kw):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return act(*args, **kw)

    monkeypatch.setattr(navigator, "act", operator_presses_ctrl_c_at_the_third_step)
    with pytest.raises(KeyboardInterrupt):
        navigate(robot, navigator, np.zeros((32, 32, 3), np.uint8), max_steps=10)
    assert any(p[1] != 0 for p in bus.published) and bus.published[-1][1:] == (0.0, 0.0, 0.0)
    connection.close()


def test_navigator_fits_a_frame_of_another_size_as_import_and_the_driver_do(image_policy):
    from minav_core.deploy import Navigator
    from minav_core.importers.images import fit_frame

    wide = np.random.default_rng(1).integers(0, 256, (48, 96, 3), dtype=np.uint8)
    goal = np.random.default_rng(2).integers(0, 256, (32, 32, 3), dtype=np.uint8)
    fitted = fit_frame(wide, 32, 32, "center_crop")
    commands = []
    for frame in (wide, fitted, np.ascontiguousarray(wide[:, ::3][:, :32])):  # the last: a different view
        navigator = Navigator(image_policy)
        commands.append(navigator.act(frame, goal)[0])
    np.testing.assert_array_equal(commands[0], commands[1])
    assert not np.array_equal(commands[0], commands[2])


@pytest.mark.parametrize("size, kept", [((24, 24), ""), ((20, 96), ", centre-cropped to 20x20,")])
def test_frames_the_input_would_be_enlarged_from_stop_it_before_any_command(image_policy, tmp_path, monkeypatch, capsys,
                                                                            size, kept):
    bus = _fake_rclpy.install(monkeypatch, _latched(odometry=False, size=size))
    with pytest.raises(SystemExit):
        _run(tmp_path, monkeypatch, image_policy, "ros2:\n  sensor_timeout: 30\n")
    assert capsys.readouterr().err == (
        f"error: {image_policy}: ros2 (/camera/image_raw, /scan -> /cmd_vel) gives {size[1]}x{size[0]} frames{kept} "
        "smaller than the 32x32 input (config.json camera, fit center_crop): enlarged, they would be unlike any frame "
        "the policy was trained on\n")
    assert all(p[1:] == (0.0, 0.0, 0.0) for p in bus.published) and not (tmp_path / "nav.jsonl").exists()


def test_larger_frames_of_another_aspect_ratio_are_centre_cropped_and_run(image_policy, tmp_path, monkeypatch):
    from minav_core.importers.images import fit_upscales

    assert fit_upscales(40, 24, 32, 32, "stretch") == "24x40 frames smaller than the 32x32 input"
    assert fit_upscales(48, 96, 32, 32, "stretch") is None
    bus = _fake_rclpy.install(monkeypatch, _latched(odometry=False, size=(48, 96)))
    _run(tmp_path, monkeypatch, image_policy, "ros2:\n  sensor_timeout: 30\n", max_steps=1)
    assert len((tmp_path / "nav.jsonl").read_text().splitlines()) == 2 and any(p[1] != 0 for p in bus.published)


def test_a_map_policy_navigates_through_the_bridge(map_policy, tmp_path, monkeypatch, capsys):
    """`ros2.python` set: rclpy runs in the bridge process under that Python; the same run as in-process."""
    from tests.test_ros2_bridge import PYTHONS, FakeRos, _topics

    ros = FakeRos(tmp_path, _topics())
    ros.env(monkeypatch)
    _run(tmp_path, monkeypatch, map_policy, f"ros2:\n  sensor_timeout: 30\n  python: {PYTHONS[-1]}\n")
    assert len((tmp_path / "nav.jsonl").read_text().splitlines()) == 3
    published = ros.records("published")
    assert any(p[1] != 0 for p in published) and published[-1][1:] == [0.0, 0.0, 0.0]
    assert ros.records("events") == [["shutdown"]] and "no arrival declared in 2 steps" in capsys.readouterr().out
