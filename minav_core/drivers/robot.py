"""`DriverRobot`: the `Robot` interface on a live base, with the simulator's smoothing and guard.

One policy step (`step`, 1 / control_hz seconds of wall time) runs smooth_hz / control_hz
ticks on an absolute schedule: at each tick the guard reads the range sensor's newest points
(`guard_tick`), the smoothing filter moves towards the (guarded) command and the result is
published. A period starts where the previous one ended (the first: at the observation the
command was computed from), so the time the caller spends between steps (encoding, the policy)
eats into the period instead of stretching it; ticks already past are skipped. A command is
never executed longer than one control period after its frame was observed: one that is already
older when `step` runs publishes a stop instead (`stale_steps` counts them). The filter and guard
rule are the simulator's (`minav_core.control`), so a policy sees the same command dynamics on both.
Without a range sensor (`ranges=None`: the operator asked for it) nothing is guarded.

`executed` is the command after the guard averaged over the step's ticks, normalized:
what the base was asked to track, as the simulator records it. With an odometer, each
observation also reads the odometry pose (a stale one stops the robot like a stale frame), and
`odometry` is the motion between the last two observations' poses, in the earlier one's axes.
"""

from __future__ import annotations

import numpy as np

from minav_core.config import CameraConfig, RobotConfig
from minav_core.control import VelocitySmoother, action_to_velocity, motion_direction, step_timing, velocity_to_action
from minav_core.drivers.base import Camera, Clock, DriverError, MonotonicClock, Odometer, RangeSensor, VelocityBase
from minav_core.drivers.ranges import RangePoints
from minav_core.importers.images import FitMode, fit_frame
from minav_core.importers.odometry import relative_motion


def guard_tick(smoother: VelocitySmoother, command: np.ndarray, points: RangePoints) -> bool:
    """The simulator's guard on one tick's command [1, 3] (m/s, rad/s; in place): translation stops
    where the nearest point in the fan around the direction of the commanded translation
    (`motion_direction`) is inside guard_distance + radius, or where the sensor does not see that
    fan; turning stops where a point lies inside the body's radius (the footprint's circumscribed
    circle, which a turn sweeps: the simulator's round body never has one). -> whether it stopped either."""
    cfg = smoother.robot_cfg
    nearest = points.nearest(float(motion_direction(command)[0]), cfg.guard_fov_deg)
    blocked = bool(smoother.guard(command, np.array([nearest]))[0])
    if points.nearest_any() < cfg.radius:
        command[:, 2] = 0.0
        smoother.v[:, 2] = 0.0
        blocked = True
    return blocked


class DriverRobot:
    def __init__(self, camera: Camera, base: VelocityBase, ranges: RangeSensor | None, robot_cfg: RobotConfig,
                 camera_cfg: CameraConfig, *, fit: FitMode = "center_crop", clock: Clock | None = None,
                 sensor_timeout: float = 2.0, description: str = "driver", odometer: Odometer | None = None):
        self.camera, self.base, self.ranges, self.odometer = camera, base, ranges, odometer
        self.robot_cfg, self.camera_cfg, self.fit = robot_cfg, camera_cfg, fit
        self.clock = clock or MonotonicClock()
        self.sensor_timeout = sensor_timeout  # seconds to wait for a first frame / range reading
        self.description = description
        self.ticks = step_timing(robot_cfg)[0]
        self.period = 1.0 / robot_cfg.control_hz
        self.smoother = VelocitySmoother(robot_cfg, n=1)
        self.executed = np.zeros(3, dtype=np.float32)
        self.guard_hits = 0  # ticks of the last step on which the guard stopped translation or turning
        self.stale_steps = 0  # steps whose command was older than a period: a stop was published instead
        self._observed_at: float | None = None  # clock time of the last observation
        self._action_at: float | None = None  # ... the one the current command was computed from
        self._action = np.array([-1.0, 0.0, 0.0])  # standstill until the first send
        self._period_start: float | None = None
        self._observed_poses: list[np.ndarray] = []  # the odometry poses of the last two observations

    # ------------------------------------------------------------ Robot protocol
    def observe(self) -> np.ndarray:
        rgb = self._wait_for(self.camera.latest_frame, "camera frame")
        if self.odometer is not None:
            pose = np.asarray(self._wait_for(self.odometer.latest_pose, "odometry message"), dtype=np.float64)
            self._observed_poses = [*self._observed_poses[-1:], pose]
        self._observed_at = self.clock.now()
        return fit_frame(rgb, self.camera_cfg.width, self.camera_cfg.height, self.fit)

    def send(self, action: np.ndarray) -> None:
        self._action = np.clip(np.asarray(action, dtype=float).reshape(3), -1.0, 1.0)
        self._action_at = self._observed_at if self._observed_at is not None else self.clock.now()

    def step(self) -> None:
        now = self.clock.now()
        made = self._action_at if self._action_at is not None else now
        if now - made > self.period:  # the command is older than one period: stop, never execute it
            self.stop()
            self.executed = velocity_to_action(0.0, 0.0, 0.0, self.robot_cfg)
            self.guard_hits = 0
            self.stale_steps += 1
            return
        if self._period_start is None or now - self._period_start > self.period:
            self._period_start = made  # first step, or fell a period behind: the period starts at the observation
        command = np.column_stack(action_to_velocity(self._action[None], self.robot_cfg))
        tick_dt = self.period / self.ticks
        tick_times = self._period_start + tick_dt * np.arange(self.ticks)
        late = int(np.searchsorted(tick_times, now, side="right")) - 1  # ticks whose time has come; run the last
        guarded = []
        hits = 0
        for t in tick_times[max(late, 0):]:
            self.clock.sleep_until(t)
            tick_command = command.copy()
            if self.ranges is not None:
                hits += guard_tick(self.smoother, tick_command, self._wait_for(self.ranges.latest_ranges, "range reading"))
            v = self.smoother.advance(tick_command, 1)[0, 0]
            self.base.command(float(v[0]), float(v[1]), float(v[2]))
            guarded.append(tick_command[0])
        mean = np.mean(guarded, axis=0)
        self.executed = velocity_to_action(mean[0], mean[1], mean[2], self.robot_cfg)
        self.guard_hits = hits
        self._period_start += self.period
        self.clock.sleep_until(self._period_start)

    @property
    def pose(self) -> None:
        return None  # a real robot has no ground-truth pose

    @property
    def odometry(self) -> np.ndarray | None:
        """(dx, dy, dyaw) from the previous observation's odometry pose to the last one's, in the
        previous one's axes; None before the second observation or without an odometer."""
        if len(self._observed_poses) < 2:
            return None
        return relative_motion(*self._observed_poses)

    def frame_size(self) -> tuple[int, int]:
        """(height, width) of the camera's own frames, before `fit_frame` (waits for one)."""
        return self._wait_for(self.camera.latest_frame, "camera frame").shape[:2]

    def odometry_missing(self) -> str | None:
        """Why the robot gives no odometry (no odometer, or no reading within the sensor timeout), else None."""
        if self.odometer is None:
            return f"{self.description}: no odometry source"
        try:
            self._wait_for(self.odometer.latest_pose, "odometry message")
        except DriverError as exc:
            return str(exc)
        return None

    # ------------------------------------------------------------ helpers
    def stop(self) -> None:
        """Publish standstill and forget the filter state (end of a run, or on an error)."""
        self.smoother.reset()
        self._action = np.array([-1.0, 0.0, 0.0])
        self._period_start = None
        self.base.command(0.0, 0.0, 0.0)

    def _wait_for(self, read, what: str):
        value = read()
        deadline = self.clock.now() + self.sensor_timeout
        while value is None:
            if self.clock.now() >= deadline:
                self.stop()  # never keep driving blind
                raise DriverError(f"{self.description}: no {what} within {self.sensor_timeout:g} s")
            self.clock.sleep_until(self.clock.now() + 0.01)
            value = read()
        return value

    def close(self) -> None:
        self.stop()

    def __enter__(self) -> "DriverRobot":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
