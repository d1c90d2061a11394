"""The ROS 2 bridge end to end: minav (this process) drives rclpy_side.py as a real child process
under the Pythons ROS 2 ships for (3.10: Humble, 3.12: Jazzy; where neither is installed, this
one), with the fake rclpy (tests/_fake_rclpy.py) on its PYTHONPATH: frames, scans and odometry in,
commands out, the stale-sensor stop, the protocol check, a crashed bridge and a dead minav."""

import base64
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from minav_core.config import CameraConfig, RobotConfig, Ros2Config
from minav_core.drivers import rclpy_side
from minav_core.drivers.base import DriverError
from minav_core.drivers.ros2 import connect_ros2

ROOT = Path(__file__).resolve().parents[1]
FAKE_ROS = ROOT / "tests" / "fake_ros"
CAMERA = CameraConfig(width=32, height=32)
FRAME = np.random.default_rng(0).integers(0, 256, (48, 64, 3), dtype=np.uint8)


def _pythons() -> list[str]:
    """ROS 2's Pythons where this machine has them (pyenv's too), else this test's own."""
    found = []
    for version in ("3.10", "3.12"):
        candidates = [f"python{version}", *sorted(Path.home().glob(f".pyenv/versions/{version}.*/bin/python{version}"))]
        for exe in map(str, candidates):
            try:
                out = subprocess.run([exe, "-c", "import sys; print(sys.version_info[:2])"], capture_output=True,
                                     text=True, timeout=30)
            except OSError:
                continue
            if out.returncode == 0 and out.stdout.strip() == str(tuple(map(int, version.split(".")))):
                found.append(exe)
                break
    return found or [sys.executable]


PYTHONS = _pythons()


def _ring(obstacle_ahead: float | None = None, n=360):
    r = [5.0] * n
    if obstacle_ahead is not None:
        r[n // 2] = obstacle_ahead  # bearing 0 of a scan from -pi
    return {"type": "LaserScan", "angle_min": -np.pi, "angle_increment": 2 * np.pi / n, "range_min": 0.05,
            "range_max": 10.0, "ranges": r}


def _topics(scan=None, odometry=True):
    image = {"type": "Image", "height": 48, "width": 64, "encoding": "rgb8", "step": 64 * 3,
             "data": base64.b64encode(FRAME.tobytes()).decode()}
    topics = {"/camera/image_raw": image, "/scan": scan or _ring()}
    return topics | ({"/odom": {"type": "Odometry", "pose": [1.5, -0.25, 0.5]}} if odometry else {})


class FakeRos:
    """The fake ROS 2 a bridge process sees: its latched topics and the log of what it published."""

    def __init__(self, tmp_path: Path, topics: dict, crash_after=None):
        self.log = tmp_path / "ros.jsonl"
        self.setup = tmp_path / "ros.json"
        self.setup.write_text(json.dumps({"latched": topics, "log": str(self.log), "crash_after": crash_after}))

    def env(self, monkeypatch):
        monkeypatch.setenv("MINAV_FAKE_ROS", str(self.setup))
        monkeypatch.setenv("PYTHONPATH", str(FAKE_ROS))

    def records(self, name: str) -> list:
        lines = self.log.read_text().splitlines() if self.log.exists() else []
        return [r[name] for r in map(json.loads, lines) if name in r]


def _connect(python, **cfg):
    return connect_ros2(Ros2Config(python=python, **cfg), RobotConfig(), CAMERA)


@pytest.mark.parametrize("python", PYTHONS)
def test_frames_scans_and_odometry_in_commands_out(python, tmp_path, monkeypatch):
    ros = FakeRos(tmp_path, _topics())
    ros.env(monkeypatch)
    robot, connection = _connect(python, sensor_timeout=30, command_type="twist_stamped")
    assert dict(ros.records("subscribed")) == {"/camera/image_raw": "Image", "/scan": "LaserScan", "/odom": "Odometry"}
    from minav_core.importers.images import fit_frame

    np.testing.assert_array_equal(robot.observe(), fit_frame(FRAME, 32, 32, "center_crop"))
    np.testing.assert_allclose(connection.io.latest_pose(), (1.5, -0.25, 0.5), atol=1e-9)
    robot.send(np.array([1.0, 0.0, 0.5]))
    robot.step()
    connection.close()
    published = ros.records("published")
    assert len(published) == 11 and published[0][1] > 0 and published[-1][1:] == [0.0, 0.0, 0.0]  # 10 ticks, stop
    assert ros.records("publisher_types") == [["/cmd_vel", "TwistStamped"]] and ros.records("events") == [["shutdown"]]
    assert connection.proc.returncode == 0


def test_the_guard_reads_the_scan_through_the_bridge(tmp_path, monkeypatch):
    ros = FakeRos(tmp_path, _topics(scan=_ring(obstacle_ahead=0.3), odometry=False))
    ros.env(monkeypatch)
    robot, connection = _connect(PYTHONS[0], sensor_timeout=30, odometry_topic=None)
    robot.observe()
    robot.send(np.array([1.0, 0.0, 0.0]))
    robot.step()
    connection.close()
    assert robot.guard_hits == 10 and all(p[1] == 0.0 for p in ros.records("published"))


def test_a_stale_sensor_stops_the_robot_with_one_line(tmp_path, monkeypatch):
    ros = FakeRos(tmp_path, _topics())
    ros.env(monkeypatch)
    robot, connection = _connect(PYTHONS[0], sensor_timeout=0.5)
    robot.observe()  # the latched frame is fresh yet
    time.sleep(0.7)  # ... and older than sensor_timeout now: the bridge's age says so
    with pytest.raises(DriverError) as err:
        robot.observe()
    connection.close()
    assert str(err.value) == ("ros2 (/camera/image_raw, /scan, /odom -> /cmd_vel): no camera frame within 0.5 s")
    assert ros.records("published") == [["/cmd_vel", 0.0, 0.0, 0.0]] * 2  # the driver's stop, the bridge's on close


def test_a_protocol_mismatch_is_one_line_before_anything_is_opened(tmp_path, monkeypatch):
    ros = FakeRos(tmp_path, _topics())
    ros.env(monkeypatch)
    monkeypatch.setattr(rclpy_side, "PROTOCOL", 99)  # this minav speaks another version than the bridge file
    with pytest.raises(DriverError) as err:
        _connect(PYTHONS[0])
    assert str(err.value) == (f"ros2 bridge ({PYTHONS[0]}): it speaks bridge protocol 1, this minav 99 (run the "
                              "bridge of this minav installation)")
    assert not ros.records("subscribed")


def test_a_bridge_without_rclpy_says_what_to_source(tmp_path, monkeypatch):
    monkeypatch.delenv("MINAV_FAKE_ROS", raising=False)
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))  # no ROS 2 here
    with pytest.raises(DriverError) as err:
        _connect(PYTHONS[0])
    assert "\n" not in str(err.value)
    assert str(err.value).startswith(f"ros2 bridge ({PYTHONS[0]}): ") and "cannot import rclpy (No module named" \
        in str(err.value) and str(err.value).endswith("source the ROS 2 setup (e.g. /opt/ros/jazzy/setup.bash) before minav")
    with pytest.raises(DriverError, match=r"^ros2.python /no/such/python3: cannot run it \(No such file or directory\)$"):
        _connect("/no/such/python3")
    echo = shutil.which("echo")  # not a Python: it prints the bridge's path, which is no bridge frame
    with pytest.raises(DriverError, match=rf"^ros2 bridge \({echo}\): not a bridge frame \(it starts b'/"):
        _connect(echo)


def test_a_crashed_bridge_is_one_line(tmp_path, monkeypatch):
    ros = FakeRos(tmp_path, _topics(), crash_after=3)
    ros.env(monkeypatch)
    robot, connection = _connect(PYTHONS[0], sensor_timeout=30)
    robot.observe()
    robot.send(np.array([1.0, 0.0, 0.0]))
    with pytest.raises(DriverError) as err:
        robot.step()
    assert str(err.value) == f"ros2 bridge ({PYTHONS[0]}) stopped (killed by signal {signal.SIGSEGV.value})"
    connection.close()  # nothing left to close: no second error


def test_the_bridge_stops_a_command_older_than_one_period(tmp_path, monkeypatch):
    ros = FakeRos(tmp_path, _topics())
    ros.env(monkeypatch)
    _, connection = _connect(PYTHONS[0], sensor_timeout=30)  # RobotConfig: 2 Hz, a 0.5 s period
    connection.io.command(0.3, 0.0, 0.0)
    time.sleep(0.8)  # minav hangs: no newer command
    assert ros.records("published") == [["/cmd_vel", 0.3, 0.0, 0.0], ["/cmd_vel", 0.0, 0.0, 0.0]]
    connection.close()


MINAV_SIDE = """
import sys, time
from minav_core.config import CameraConfig, RobotConfig, Ros2Config
from minav_core.drivers.ros2 import connect_ros2
robot, connection = connect_ros2(Ros2Config(python=sys.argv[1], sensor_timeout=30), RobotConfig(control_hz=0.1),
                                 CameraConfig(width=32, height=32))
connection.io.command(0.3, 0.0, 0.0)
print(connection.proc.pid, flush=True)
time.sleep(60)
"""


def test_no_motion_after_the_minav_side_dies(tmp_path, monkeypatch):
    """minav killed mid-command (SIGKILL: no finally runs): the bridge sees its stdin close and
    stops the robot long before its 10 s hold would."""
    ros = FakeRos(tmp_path, _topics())
    ros.env(monkeypatch)
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{FAKE_ROS}"}
    minav = subprocess.Popen([sys.executable, "-c", MINAV_SIDE, PYTHONS[0]], stdout=subprocess.PIPE, text=True, env=env)
    bridge_pid = int(minav.stdout.readline())
    minav.kill()
    minav.wait()
    deadline = time.monotonic() + 5
    while not ros.records("events") and time.monotonic() < deadline:
        time.sleep(0.05)
    assert ros.records("published") == [["/cmd_vel", 0.3, 0.0, 0.0], ["/cmd_vel", 0.0, 0.0, 0.0]]
    assert ros.records("events") == [["shutdown"]]
    deadline = time.monotonic() + 5
    while Path(f"/proc/{bridge_pid}").exists() and "Z" not in _state(bridge_pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not Path(f"/proc/{bridge_pid}").exists() or "Z" in _state(bridge_pid)  # the bridge exited


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return "Z"


def test_collect_robot_records_a_shard_through_the_bridge(tmp_path, monkeypatch):
    import yaml

    from minav_core import store
    from stages.collect_robot import main
    from stages.navigate import RobotKind
    from tests.pipeline_params import tiny_params

    ros = FakeRos(tmp_path, _topics())
    ros.env(monkeypatch)
    raw = tiny_params()
    raw["collect"].update(episode_steps=8)
    raw["ros2"].update(python=PYTHONS[0], sensor_timeout=30)
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(raw))
    monkeypatch.chdir(tmp_path)
    main("lab", robot=RobotKind.ros2, seed=0, minutes=8 / 120)  # 8 steps at 2 Hz: 4 s of driving
    shard = store.open_trajectory_shard(tmp_path / "data/traj/lab.zarr")
    from minav_core.importers.images import fit_frame

    np.testing.assert_array_equal(store.read_frames(shard, 0, 8), np.stack([fit_frame(FRAME, 32, 32)] * 8))
    np.testing.assert_allclose(shard.odometry, np.zeros((8, 3)), atol=1e-6)  # the latched pose never moves
    assert shard.attrs["robot"]["kind"] == "ros2 (/camera/image_raw, /scan, /odom -> /cmd_vel)"
    published = ros.records("published")
    assert len(published) == 81 and published[-1][1:] == [0.0, 0.0, 0.0]  # 8 steps of 10 ticks, the stop on close
    assert ros.records("events") == [["shutdown"]]


def test_a_reply_left_unread_by_a_ctrl_c_does_not_answer_the_next_request(tmp_path, monkeypatch):
    ros = FakeRos(tmp_path, _topics())
    ros.env(monkeypatch)
    _, connection = _connect(PYTHONS[0], sensor_timeout=30)
    rclpy_side.write_frame(connection.proc.stdin.write, {"op": "latest", "role": "image", "id": 0})  # never read
    assert connection.request({"op": "command", "vx": 0.0, "vy": 0.0, "wz": 0.0})[0]["op"] == "ok"
    assert connection.request({"op": "latest", "role": "odometry"})[0]["type"] == "Odometry"
    connection.close()


def test_every_message_kind_reads_the_same_through_the_wire():
    """What minav's message handling makes of a message is the same after pack -> unpack."""
    pytest.importorskip("rosbags")
    from minav_core.drivers.ranges import laserscan_points, pointcloud2_points
    from minav_core.importers.images import image_message_to_rgb
    from minav_core.importers.odometry import odometry_message_pose
    from tests._odometry_msgs import odometry_msg
    from tests.test_drivers import _cloud, _compressed_msg, _image_msg, _ring as ring, _scan

    def wire(kind, msg):  # as the bridge sends it: the fields through JSON, the payload as bytes
        fields, payload = rclpy_side.pack_message(kind, msg)
        return rclpy_side.unpack_message(kind, json.loads(json.dumps(fields)), payload)

    for kind, msg in (("Image", _image_msg(FRAME)), ("CompressedImage", _compressed_msg(FRAME))):
        np.testing.assert_array_equal(image_message_to_rgb(wire(kind, msg)), FRAME)
    for kind, msg, points in (("LaserScan", _scan(ring({30: 0.8})), laserscan_points),
                              ("PointCloud2", _cloud([[0.7, 0.1, 0.0], [1.0, -2.0, 0.2]]), pointcloud2_points)):
        direct, through = points(msg), points(wire(kind, msg))
        np.testing.assert_allclose(through.bearing, direct.bearing, rtol=1e-6)
        np.testing.assert_allclose(through.distance, direct.distance, rtol=1e-6)
        assert through.seen == pytest.approx(direct.seen) if direct.seen else through.seen is None
    msg = odometry_msg((1.5, -0.25, 3.0))
    assert odometry_message_pose(wire("Odometry", msg)) == pytest.approx(odometry_message_pose(msg))
