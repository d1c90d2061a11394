"""Live-robot drivers without ROS: message handling, the DriverRobot schedule with smoothing and
guard, collection through any Robot, and the navigation loop on a real (untrained) artifact.

ROS messages here are `rosbags` message objects: the same field names rclpy gives. Time is a
test clock that jumps instead of sleeping; the robot fixtures below are test doubles of the
*hardware* (camera, base, scanner), never of the components under test.
"""

import io
import subprocess
import sys

import numpy as np
import pytest
import torch
from PIL import Image

from minav_core.collect import episode_noise
from minav_core.config import CameraConfig, Params, Ros2Config, RobotConfig
from minav_core.control import VelocitySmoother, action_to_velocity, velocity_to_action
from minav_core.drivers.base import DriverError
from minav_core.drivers.collect import collect_with_robot, write_driver_shard
from minav_core.drivers.robot import DriverRobot
from minav_core.drivers.ranges import laserscan_points, pointcloud2_points, pointcloud2_xyz
from minav_core.drivers.rclpy_side import fill_twist
from minav_core.drivers.ros2_io import Ros2Io
from minav_core import store
from minav_core.posegraph import relative_pose
from tests.pipeline_params import ROOT, tiny_params

rosbags = pytest.importorskip("rosbags")
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from tests._odometry_msgs import odometry_msg  # noqa: E402

TS = get_typestore(Stores.ROS2_HUMBLE)
ROBOT = RobotConfig()  # 2 Hz policy, 20 Hz smoothing, guard at 0.3 m + 0.15 m radius, 60 degree fan
CAMERA = CameraConfig(width=32, height=32)


class TestClock:
    """Simulated wall time: sleep_until jumps; `at` schedules callbacks (message arrivals)."""

    __test__ = False

    def __init__(self):
        self.t = 100.0
        self.events: list[tuple[float, object]] = []

    def now(self) -> float:
        return self.t

    def sleep_until(self, t: float) -> None:
        self.t = max(self.t, t)
        due = [e for e in self.events if e[0] <= self.t]
        self.events = [e for e in self.events if e[0] > self.t]
        for _, fn in sorted(due, key=lambda e: e[0]):
            fn()

    def at(self, t: float, fn) -> None:
        self.events.append((t, fn))


def _scan(ranges, angle_min=-np.pi, fov=2 * np.pi, range_min=0.05, range_max=10.0):
    ranges = np.asarray(ranges, dtype=np.float32)
    header = TS.types["std_msgs/msg/Header"](stamp=TS.types["builtin_interfaces/msg/Time"](sec=0, nanosec=0),
                                             frame_id="laser")
    return TS.types["sensor_msgs/msg/LaserScan"](
        header=header, angle_min=angle_min, angle_max=angle_min + fov, angle_increment=fov / len(ranges),
        time_increment=0.0, scan_time=0.1, range_min=range_min, range_max=range_max, ranges=ranges,
        intensities=np.zeros(0, np.float32))


def _ring(obstacles: dict[float, float] | None = None, n=360, clear=5.0):
    """Ranges of a full n-beam scan from -pi: `clear` everywhere, {bearing in degrees: range} elsewhere."""
    r = np.full(n, clear)
    for bearing, dist in (obstacles or {}).items():
        r[int(round((bearing + 180) * n / 360)) % n] = dist
    return r


def _image_msg(rgb):
    header = TS.types["std_msgs/msg/Header"](stamp=TS.types["builtin_interfaces/msg/Time"](sec=0, nanosec=0),
                                             frame_id="camera")
    return TS.types["sensor_msgs/msg/Image"](header=header, height=rgb.shape[0], width=rgb.shape[1], encoding="rgb8",
                                             is_bigendian=0, step=rgb.shape[1] * 3, data=rgb.reshape(-1).copy())


def _compressed_msg(rgb):
    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, format="PNG")
    header = TS.types["std_msgs/msg/Header"](stamp=TS.types["builtin_interfaces/msg/Time"](sec=0, nanosec=0),
                                             frame_id="camera")
    return TS.types["sensor_msgs/msg/CompressedImage"](header=header, format="png",
                                                       data=np.frombuffer(buf.getvalue(), np.uint8))


# ---------------------------------------------------------------- pure message handling
def _ahead(ranges, angle_min=-np.pi, fov=2 * np.pi, direction_deg=0.0, **mount):
    return laserscan_points(_scan(ranges, angle_min, fov), **mount).nearest(np.radians(direction_deg), 60)


def test_scan_points_keep_the_fan_and_drop_invalid_readings():
    assert _ahead(_ring({90: 0.2})) == pytest.approx(5.0)
    assert _ahead(_ring({20: 0.4})) == pytest.approx(0.4)
    assert _ahead(_ring({-25: 0.7})) == pytest.approx(0.7)
    assert _ahead(_ring({90: 0.2}), direction_deg=80) == pytest.approx(0.2)  # the fan follows the motion
    r = _ring({0: np.nan, 5: 0.01, 10: np.inf, 15: 12.0})  # NaN, below range_min, no return, beyond max
    assert _ahead(r) == pytest.approx(5.0)
    assert _ahead(np.full(8, np.inf)) == np.inf
    assert laserscan_points(_scan(_ring({170: 0.3}))).nearest_any() == pytest.approx(0.3)


def test_scan_mounting_yaw_and_offset():
    # a scanner mounted backwards: its bearing 180 degrees is the robot's forward direction
    assert _ahead(_ring({-180: 0.5, 0: 0.2}), yaw_deg=180) == pytest.approx(0.5)
    # 0.1 m ahead of the centre, an obstacle 0.3 m straight ahead of the scanner is 0.4 m from the centre
    assert _ahead(_ring({0: 0.3}), x_offset=0.1) == pytest.approx(0.4)


def test_a_fan_the_scanner_does_not_see_reads_as_blocked():
    front = np.full(180, 5.0)  # a 180 degree scanner, -90 to +90 degrees
    assert _ahead(front, angle_min=-np.pi / 2, fov=np.pi) == pytest.approx(5.0)
    assert _ahead(front, angle_min=-np.pi / 2, fov=np.pi, direction_deg=55) == pytest.approx(5.0)
    assert _ahead(front, angle_min=-np.pi / 2, fov=np.pi, direction_deg=90) == 0.0  # sideways is half unseen
    assert _ahead(front, angle_min=-np.pi / 2, fov=np.pi, direction_deg=-90) == 0.0


def _cloud(xyz, extra_field: bool = True):
    """sensor_msgs/PointCloud2 of float32 x, y, z (and an intensity field between y and z)."""
    xyz = np.asarray(xyz, np.float32).reshape(-1, 3)
    field = TS.types["sensor_msgs/msg/PointField"]
    names = ["x", "y", "intensity", "z"] if extra_field else ["x", "y", "z"]
    fields = [field(name=n, offset=4 * i, datatype=7, count=1) for i, n in enumerate(names)]
    columns = {"x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2], "intensity": np.ones(len(xyz), np.float32)}
    data = np.column_stack([columns[n] for n in names]).astype(np.float32).tobytes()
    header = TS.types["std_msgs/msg/Header"](stamp=TS.types["builtin_interfaces/msg/Time"](sec=0, nanosec=0),
                                             frame_id="lidar")
    return TS.types["sensor_msgs/msg/PointCloud2"](header=header, height=1, width=len(xyz), fields=fields,
                                                   is_bigendian=False, point_step=4 * len(names),
                                                   row_step=4 * len(names) * len(xyz),
                                                   data=np.frombuffer(data, np.uint8), is_dense=False)


def test_pointcloud_points_at_body_height_are_the_obstacles():
    cloud = _cloud([[0.5, 0.0, -0.3],  # the floor
                    [0.6, 0.05, 0.9],  # above the body
                    [0.05, 0.0, 0.0],  # the robot's own head, closer than range_min
                    [np.nan, 0.0, 0.0],
                    [0.8, 0.1, 0.1],  # an obstacle ahead
                    [0.0, -0.6, 0.2]])  # one on the right
    points = pointcloud2_points(cloud, z_min=-0.2, z_max=0.5, range_min=0.1)
    assert points.nearest(0.0, 60) == pytest.approx(np.hypot(0.8, 0.1))
    assert points.nearest(-np.pi / 2, 60) == pytest.approx(0.6) and points.nearest(np.pi / 2, 60) == np.inf
    np.testing.assert_allclose(pointcloud2_xyz(_cloud([[1, 2, 3]], extra_field=False)), [[1, 2, 3]])
    with pytest.raises(ValueError, match="PointCloud2 without field"):
        pointcloud2_xyz(TS.types["sensor_msgs/msg/PointCloud2"](
            header=cloud.header, height=1, width=0, fields=[], is_bigendian=False, point_step=0, row_step=0,
            data=np.zeros(0, np.uint8), is_dense=True))


def test_fill_twist_sets_only_the_planar_components():
    vec = TS.types["geometry_msgs/msg/Vector3"]
    msg = TS.types["geometry_msgs/msg/Twist"](linear=vec(x=9.0, y=9.0, z=9.0), angular=vec(x=9.0, y=9.0, z=9.0))
    fill_twist(msg, 0.4, -0.1, 0.7)
    assert (msg.linear.x, msg.linear.y, msg.linear.z) == (0.4, -0.1, 0.0)
    assert (msg.angular.x, msg.angular.y, msg.angular.z) == (0.0, 0.0, 0.7)


def test_ros2_io_decodes_frames_and_forgets_stale_readings():
    clock = TestClock()
    io_ = Ros2Io(Ros2Config(sensor_timeout=1.0), ROBOT, publish=lambda *v: None, clock=clock)
    assert io_.latest_frame() is None and io_.latest_ranges() is None
    rgb = np.random.default_rng(0).integers(0, 255, (48, 64, 3), dtype=np.uint8)
    io_.on_image(_image_msg(rgb))
    io_.on_scan(_scan(_ring({0: 0.8})))
    np.testing.assert_array_equal(io_.latest_frame(), rgb)
    assert io_.latest_ranges().nearest(0.0, 60) == pytest.approx(0.8)
    io_.on_image(_compressed_msg(rgb))
    np.testing.assert_array_equal(io_.latest_frame(), rgb)
    clock.sleep_until(clock.t + 1.5)  # nothing new for longer than sensor_timeout
    assert io_.latest_frame() is None and io_.latest_ranges() is None
    cloud_io = Ros2Io(Ros2Config(guard_type="pointcloud2"), ROBOT, publish=lambda *v: None, clock=clock)
    cloud_io.on_scan(_cloud([[0.7, 0.0, 0.0]]))
    assert cloud_io.latest_ranges().nearest(0.0, 60) == pytest.approx(0.7)


def test_ros2_io_reads_the_odometry_pose_and_forgets_a_stale_one():
    clock = TestClock()
    io_ = Ros2Io(Ros2Config(sensor_timeout=1.0), ROBOT, publish=lambda *v: None, clock=clock)
    assert io_.latest_pose() is None
    io_.on_odometry(odometry_msg((1.5, -0.25, 3.0)))
    np.testing.assert_allclose(io_.latest_pose(), (1.5, -0.25, 3.0))
    clock.sleep_until(clock.t + 1.5)
    assert io_.latest_pose() is None


def test_importing_the_adapter_does_not_import_rclpy():
    code = "import sys, minav_core.drivers.ros2, minav_core.drivers.robot; print('rclpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# ---------------------------------------------------------------- DriverRobot
class Hardware:
    """Test double of the hardware behind Ros2Io: records published Twists with their time."""

    def __init__(self, clock, image=None, scan=None, odometry=None):
        self.clock = clock
        self.published: list[tuple[float, float, float, float]] = []
        self.io = Ros2Io(Ros2Config(sensor_timeout=1.0), ROBOT,
                         publish=lambda vx, vy, wz: self.published.append((clock.now(), vx, vy, wz)), clock=clock)
        if image is not None:
            self.io.on_image(_image_msg(image))
        if scan is not None:
            self.io.on_scan(_scan(scan))
        if odometry is not None:
            self.io.on_odometry(odometry_msg(odometry))

    def robot(self, **kw) -> DriverRobot:
        return DriverRobot(self.io, self.io, self.io, ROBOT, CAMERA, clock=self.clock, **kw)

    def odometry_at(self, times, poses) -> None:
        """nav_msgs/Odometry of poses[k] arriving at times[k]."""
        for t, pose in zip(times, poses):
            self.clock.at(t, lambda pose=pose: self.io.on_odometry(odometry_msg(pose)))

    def keep_sensors_fresh(self, until: float, image, scan) -> None:
        for t in np.arange(self.clock.t, until, 0.1):
            self.clock.at(t, lambda: (self.io.on_image(_image_msg(image)), self.io.on_scan(_scan(scan))))


def test_one_step_publishes_the_smoothed_command_at_smooth_hz():
    clock = TestClock()
    hw = Hardware(clock, image=np.zeros((32, 32, 3), np.uint8), scan=_ring())
    hw.keep_sensors_fresh(110, np.zeros((32, 32, 3), np.uint8), _ring())
    robot = hw.robot()
    action = np.array([0.5, -0.4, 0.8])
    robot.send(action)
    robot.step()
    times = np.array([p[0] for p in hw.published])
    np.testing.assert_allclose(times, 100.0 + 0.05 * np.arange(10))  # 10 ticks at 20 Hz from the step's start
    assert clock.t == pytest.approx(100.5)  # the step lasts one policy period
    reference = VelocitySmoother(ROBOT).advance(np.column_stack(action_to_velocity(action[None], ROBOT)), 10)[0]
    np.testing.assert_allclose(np.array([p[1:] for p in hw.published]), reference)
    np.testing.assert_allclose(robot.executed, action, atol=1e-6)
    assert robot.pose is None and robot.guard_hits == 0


def test_guard_stops_forward_motion_on_the_robots_own_scan():
    clock = TestClock()
    frame = np.zeros((32, 32, 3), np.uint8)
    hw = Hardware(clock, image=frame, scan=_ring())
    clear, blocked = _ring(), _ring({10: 0.35})  # 0.35 m < guard_distance + radius = 0.45 m
    for t in np.arange(100.0, 100.25, 0.1):
        clock.at(t, lambda: hw.io.on_scan(_scan(clear)))
    for t in np.arange(100.26, 101.0, 0.1):  # an obstacle appears halfway through the step
        clock.at(t, lambda: hw.io.on_scan(_scan(blocked)))
    robot = hw.robot()
    robot.send(np.array([1.0, 0.0, 0.5]))
    robot.step()
    vx = np.array([p[1] for p in hw.published])
    wz = np.array([p[3] for p in hw.published])
    assert np.all(vx[:6] > 0) and np.all(vx[6:] == 0.0)  # stopped from the first tick that saw the obstacle
    assert np.all(np.diff(wz) > 0)  # turning is never blocked
    assert robot.guard_hits == 4
    # executed: the guarded command averaged over the step (6 ticks at vx_max, 4 at 0)
    assert robot.executed[0] == pytest.approx(velocity_to_action(0.6 * ROBOT.vx_max, 0, 0, ROBOT)[0], abs=1e-6)


def test_caller_latency_eats_into_the_period_instead_of_stretching_it():
    clock = TestClock()
    frame = np.zeros((32, 32, 3), np.uint8)
    hw = Hardware(clock, image=frame, scan=_ring())
    hw.keep_sensors_fresh(110, frame, _ring())
    robot = hw.robot()
    for k in range(4):
        robot.observe()
        clock.sleep_until(clock.t + 0.12)  # encoding + policy take 120 ms
        robot.send(np.array([0.0, 0.0, 0.0]))
        robot.step()
    assert clock.t == pytest.approx(100.0 + 4 * 0.5)  # 2 Hz kept: each period starts at its observation
    times = np.array([p[0] for p in hw.published])
    assert len(times) == 4 * 8  # every step skips the two ticks that passed during the 120 ms
    assert np.all(np.diff(times) > 0)


def test_a_command_older_than_one_period_is_never_executed():
    clock = TestClock()
    frame = np.zeros((32, 32, 3), np.uint8)
    hw = Hardware(clock, image=frame, scan=_ring())
    hw.keep_sensors_fresh(110, frame, _ring())
    robot = hw.robot()
    robot.observe()
    robot.send(np.array([1.0, 0.0, 0.0]))
    robot.step()
    assert robot.stale_steps == 0 and max(p[1] for p in hw.published) > 0
    robot.observe()
    clock.sleep_until(clock.t + 0.51)  # the policy took longer than a period
    robot.send(np.array([1.0, 0.0, 1.0]))
    before = len(hw.published)
    robot.step()
    assert hw.published[before:] == [(clock.t, 0.0, 0.0, 0.0)]  # one stop, at once, instead of the old command
    assert robot.stale_steps == 1 and robot.executed.tolist() == [-1.0, 0.0, 0.0]
    robot.observe()  # a fresh frame: its command runs again
    robot.send(np.array([1.0, 0.0, 0.0]))
    robot.step()
    assert robot.stale_steps == 1 and hw.published[-1][1] > 0


def _one_step(obstacles: dict, action, scan=None) -> tuple[np.ndarray, DriverRobot]:
    """Published (vx, vy, wz) of every tick of one step of `action` among `obstacles` ({bearing: range})."""
    clock = TestClock()
    frame = np.zeros((32, 32, 3), np.uint8)
    scan = _ring(obstacles) if scan is None else scan
    hw = Hardware(clock, image=frame, scan=scan)
    hw.keep_sensors_fresh(110, frame, scan)
    robot = hw.robot()
    robot.send(np.asarray(action, float))
    robot.step()
    return np.array([p[1:] for p in hw.published]), robot


def test_guard_stops_sideways_motion_towards_an_obstacle_on_the_side():
    left = {90: 0.35}  # inside guard_distance + radius on the left
    sway_left, robot = _one_step(left, [-1.0, 1.0, 0.0])
    assert np.all(sway_left == 0.0) and robot.guard_hits == 10
    sway_right, robot = _one_step(left, [-1.0, -1.0, 0.0])
    assert np.all(sway_right[:, 1] < 0) and robot.guard_hits == 0
    ahead, robot = _one_step(left, [1.0, 0.0, 0.0])  # the obstacle is outside the forward fan
    assert np.all(ahead[:, 0] > 0) and robot.guard_hits == 0


def test_a_front_scanner_lets_the_robot_drive_ahead_but_never_sideways_blind():
    front = np.full(180, 5.0)
    scan = _scan(front, angle_min=-np.pi / 2, fov=np.pi)
    clock = TestClock()
    hw = Hardware(clock, image=np.zeros((32, 32, 3), np.uint8))
    hw.io.on_scan(scan)
    robot = hw.robot()
    robot.send(np.array([-1.0, 1.0, 0.0]))
    robot.step()
    assert all(p[2] == 0.0 for p in hw.published) and robot.guard_hits == 10


def test_guard_stops_turning_where_an_obstacle_is_inside_the_body_radius():
    turns, robot = _one_step({100: 0.1}, [-1.0, 0.0, 1.0])  # 0.1 m < radius 0.15 m: a turn would sweep into it
    assert np.all(turns == 0.0) and robot.guard_hits == 10
    turns, robot = _one_step({100: 0.3}, [-1.0, 0.0, 1.0])  # outside the footprint: turning goes on
    assert np.all(turns[:, 2] > 0) and robot.guard_hits == 0


def test_an_unguarded_robot_drives_without_a_range_sensor():
    clock = TestClock()
    hw = Hardware(clock, image=np.zeros((32, 32, 3), np.uint8))
    robot = DriverRobot(hw.io, hw.io, None, ROBOT, CAMERA, clock=clock)
    robot.send(np.array([1.0, 0.0, 0.0]))
    robot.step()  # no scan ever arrived: with a guard this would stop with "no range reading"
    assert len(hw.published) == 10 and hw.published[-1][1] > 0


def test_missing_camera_stops_the_robot_with_one_line():
    clock = TestClock()
    hw = Hardware(clock, scan=_ring())
    robot = hw.robot(sensor_timeout=0.5, description="test base")
    with pytest.raises(DriverError, match=r"test base: no camera frame within 0.5 s"):
        robot.observe()
    assert hw.published[-1][1:] == (0.0, 0.0, 0.0)


def test_odometry_is_the_motion_between_the_last_two_observations_in_the_earlier_axes():
    clock = TestClock()
    frame = np.zeros((32, 32, 3), np.uint8)
    hw = Hardware(clock, image=frame, scan=_ring(), odometry=(1.0, 2.0, np.pi / 2))
    hw.keep_sensors_fresh(110, frame, _ring())
    hw.odometry_at([100.3], [(1.0, 2.5, np.pi / 2 + 0.2)])  # 0.5 m along its heading (+y), turning 0.2 rad
    robot = hw.robot(odometer=hw.io)
    robot.observe()
    assert robot.odometry is None  # before the second observation
    robot.send(np.array([0.0, 0.0, 0.0]))
    robot.step()
    robot.observe()
    np.testing.assert_allclose(robot.odometry, [0.5, 0.0, 0.2], atol=1e-12)
    assert robot.odometry_missing() is None
    assert hw.robot().odometry is None and hw.robot().odometry_missing() == "driver: no odometry source"


def test_stale_odometry_stops_the_robot_like_a_stale_frame():
    clock = TestClock()
    frame = np.zeros((32, 32, 3), np.uint8)
    hw = Hardware(clock, image=frame, scan=_ring(), odometry=(0.0, 0.0, 0.0))
    hw.keep_sensors_fresh(110, frame, _ring())  # frames and scans keep coming, odometry does not
    robot = hw.robot(odometer=hw.io, sensor_timeout=0.5, description="test base")
    robot.observe()
    robot.send(np.array([1.0, 0.0, 0.0]))
    robot.step()
    clock.sleep_until(clock.t + 1.0)  # 1.5 s: the odometry pose is older than the 1 s sensor timeout
    with pytest.raises(DriverError, match=r"^test base: no odometry message within 0.5 s$"):
        robot.observe()
    assert hw.published[-1][1:] == (0.0, 0.0, 0.0)


def test_observe_fits_the_camera_frame_to_the_configured_size():
    clock = TestClock()
    wide = np.zeros((48, 96, 3), np.uint8)
    wide[:, 24:72] = 200  # the centre square
    hw = Hardware(clock, image=wide, scan=_ring())
    np.testing.assert_array_equal(hw.robot().observe(), np.full((32, 32, 3), 200, np.uint8))


# ---------------------------------------------------------------- collection through a robot
class ScriptedBase:
    """Test double of a robot whose frame shows how many steps it has taken; no guard, no pose."""

    def __init__(self, fail_at: int | None = None):
        self.steps, self.fail_at = 0, fail_at
        self.action = np.zeros(3)
        self.executed = np.zeros(3, np.float32)
        self.pose = None

    def observe(self):
        return np.full((32, 32, 3), self.steps % 256, np.uint8)

    def send(self, action):
        self.action = np.clip(action, -1, 1)

    def step(self):
        if self.fail_at is not None and self.steps == self.fail_at:
            raise KeyboardInterrupt
        self.executed = self.action.astype(np.float32)
        self.steps += 1


def _params(**collect) -> Params:
    raw = tiny_params()
    raw["collect"].update(episode_steps=10, **collect)
    return Params.model_validate(raw)


def test_collection_drives_the_shard_noise_and_records_frame_before_action(tmp_path):
    params = _params()
    robot = ScriptedBase()
    data, stopped = collect_with_robot(robot, params, seed=3, minutes=25 / 120)  # 25 steps at 2 Hz
    assert stopped is None and data.pose is None
    np.testing.assert_array_equal(data.episode_ends, [10, 20, 25])
    _, noises = episode_noise(params.collect, 3, 25)
    np.testing.assert_array_equal(data.actions, np.concatenate(noises))  # the simulator shard's noise of seed 3
    np.testing.assert_array_equal(data.frames[:, 0, 0, 0], np.arange(25))  # frame t before action t
    assert np.abs(data.actions).max() <= 1 and np.std(data.actions) > 0.3  # pink-uniform spans the box
    path = write_driver_shard(tmp_path / "lab.zarr", data, params, "lab", 3, 25 / 120, "scripted")
    shard = store.open_trajectory_shard(path)
    assert shard.pose is None and shard.attrs["noise"]["kind"] == "pink_uniform" and len(shard) == 25


def test_operator_stop_keeps_completed_episodes():
    data, stopped = collect_with_robot(ScriptedBase(fail_at=14), _params(), seed=0, minutes=25 / 120)
    np.testing.assert_array_equal(data.episode_ends, [10])
    assert len(data.frames) == 10 and stopped == "KeyboardInterrupt"
    with pytest.raises(KeyboardInterrupt):
        collect_with_robot(ScriptedBase(fail_at=4), _params(), seed=0, minutes=25 / 120)


def test_collection_through_the_ros_message_path_records_the_guarded_command():
    clock = TestClock()
    frame = np.full((48, 64, 3), 90, np.uint8)
    wall = _ring({0: 0.3})  # a wall right ahead the whole time
    hw = Hardware(clock, image=frame, scan=wall)
    hw.keep_sensors_fresh(200, frame, wall)
    data, stopped = collect_with_robot(hw.robot(), _params(), seed=1, minutes=12 / 120)
    assert stopped is None and data.frames.shape == (12, 32, 32, 3)
    _, noises = episode_noise(_params().collect, 1, 12)
    sent = np.concatenate(noises)
    vx, vy, _ = action_to_velocity(sent, ROBOT)
    towards_wall = (vx > 0) & (np.abs(np.arctan2(vy, vx)) <= np.radians(30))  # the wall is in the motion's fan
    assert 0 < towards_wall.sum() < 12
    expected = np.where(towards_wall[:, None], [-1.0, 0.0, 0.0], sent)  # translation stopped, as the simulator does
    expected[:, 2] = sent[:, 2]  # turning goes on
    np.testing.assert_allclose(data.actions, expected, atol=1e-6)
    assert clock.t == pytest.approx(100 + 12 * 0.5)
    assert data.odometry is None  # this robot reads no odometry


def test_collection_records_the_drivers_odometry_from_each_frame_to_the_next(tmp_path):
    clock = TestClock()
    frame = np.full((48, 64, 3), 90, np.uint8)
    poses = np.column_stack([np.arange(14) * 0.1, np.sin(np.arange(14)), np.linspace(-3, 3, 14)])
    hw = Hardware(clock, image=frame, scan=_ring(), odometry=poses[0])
    hw.keep_sensors_fresh(200, frame, _ring())
    hw.odometry_at(100 + 0.5 * np.arange(1, 14) - 0.05, poses[1:])  # pose k arrives just before frame k
    params = _params()
    data, stopped = collect_with_robot(hw.robot(odometer=hw.io), params, seed=1, minutes=12 / 120)
    assert stopped is None and np.asarray(data.episode_ends).tolist() == [10, 12]
    # rows run on across the episode end; the last is read after one more observation
    expected = relative_pose(torch.from_numpy(poses[:12]), torch.from_numpy(poses[1:13])).numpy()
    np.testing.assert_allclose(data.odometry, expected, atol=1e-6)
    shard = store.open_trajectory_shard(write_driver_shard(tmp_path / "lab.zarr", data, params, "lab", 1, 0.1, "test"))
    np.testing.assert_allclose(shard.odometry, expected, atol=1e-6)
    assert shard.attrs["episode_start"] == "continue"


def test_a_collection_cut_short_keeps_the_odometry_of_its_episodes():
    clock = TestClock()
    frame = np.full((48, 64, 3), 90, np.uint8)
    hw = Hardware(clock, image=frame, scan=_ring(), odometry=(0.0, 0.0, 0.0))
    hw.keep_sensors_fresh(200, frame, _ring())
    hw.odometry_at(100 + 0.5 * np.arange(1, 12) - 0.05, [(0.1 * k, 0.0, 0.0) for k in range(1, 12)])  # to frame 11
    robot = hw.robot(odometer=hw.io)
    data, stopped = collect_with_robot(robot, _params(), seed=1, minutes=14 / 120)
    assert stopped == "driver: no odometry message within 2 s" and len(data.actions) == 10
    np.testing.assert_allclose(data.odometry, np.tile([0.1, 0.0, 0.0], (10, 1)), atol=1e-6)


def test_collect_robot_on_the_simulator_records_its_wheel_odometry(tmp_path, monkeypatch):
    import yaml

    from stages.collect_robot import main
    from stages.navigate import RobotKind

    raw = tiny_params()
    raw["collect"].update(episode_steps=8)
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(raw))
    monkeypatch.chdir(tmp_path)
    main("lab", robot=RobotKind.sim, seed=0, minutes=12 / 120)
    shard = store.open_trajectory_shard(tmp_path / "data/traj/lab.zarr")
    assert shard.odometry.shape == (12, 3) and shard.attrs["episode_start"] == "continue"
    true = relative_pose(torch.from_numpy(shard.pose[:-1]).double(), torch.from_numpy(shard.pose[1:]).double())
    assert np.median(np.abs(shard.odometry[:-1] - true.numpy())) < 0.02  # the odometer's reading of each step
