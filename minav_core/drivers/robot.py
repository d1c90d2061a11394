"""`DriverRobot`: the `Robot` interface on a live base, with the simulator's smoothing and guard.

One policy step (`step`, 1 / control_hz seconds of wall time) runs smooth_hz / control_hz
ticks on an absolute schedule: at each tick the nearest obstacle ahead is read, the guard
stops forward motion if it is too close, the smoothing filter moves towards the (guarded)
command and the result is published. The schedule starts where the previous step ended,
so the time the caller spends between steps (encoding, the policy) eats into the next
period instead of stretching it; ticks already past are skipped, and after falling more
than a period behind the schedule restarts from now. The filter and guard rule are the
simulator's (`minav_core.control`), so a policy sees the same command dynamics on both.

`executed` is the command after the guard averaged over the step's ticks, normalized:
what the base was asked to track, as the simulator records it. With an odometer, each
observation also reads the odometry pose (a stale one stops the robot like a stale frame), and
`odometry` is the motion between the last two observations' poses, in the earlier one's axes.
"""

from __future__ import annotations

import numpy as np

from minav_core.config import CameraConfig, RobotConfig
from minav_core.control import VelocitySmoother, action_to_velocity, step_timing, velocity_to_action
from minav_core.drivers.base import Camera, Clock, DriverError, MonotonicClock, Odometer, RangeSensor, VelocityBase
from minav_core.importers.images import FitMode, fit_frame
from minav_core.importers.odometry import relative_motion


class DriverRobot:
    def __init__(self, camera: Camera, base: VelocityBase, ranges: RangeSensor, robot_cfg: RobotConfig,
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
        self.guard_hits = 0  # ticks of the last step on which the guard stopped forward motion
        self._action = np.array([-1.0, 0.0, 0.0])  # standstill until the first send
        self._period_start: float | None = None
        self._observed_poses: list[np.ndarray] = []  # the odometry poses of the last two observations

    # ------------------------------------------------------------ Robot protocol
    def observe(self) -> np.ndarray:
        rgb = self._wait_for(self.camera.latest_frame, "camera frame")
        if self.odometer is not None:
            pose = np.asarray(self._wait_for(self.odometer.latest_pose, "odometry message"), dtype=np.float64)
            self._observed_poses = [*self._observed_poses[-1:], pose]
        return fit_frame(rgb, self.camera_cfg.width, self.camera_cfg.height, self.fit)

    def send(self, action: np.ndarray) -> None:
        self._action = np.clip(np.asarray(action, dtype=float).reshape(3), -1.0, 1.0)

    def step(self) -> None:
        now = self.clock.now()
        if self._period_start is None or now - self._period_start > self.period:
            self._period_start = now  # first step, or fell a period behind: restart the schedule
        command = np.column_stack(action_to_velocity(self._action[None], self.robot_cfg))
        tick_dt = self.period / self.ticks
        tick_times = self._period_start + tick_dt * np.arange(self.ticks)
        late = int(np.searchsorted(tick_times, now, side="right")) - 1  # ticks whose time has come; run the last
        guarded = []
        hits = 0
        for t in tick_times[max(late, 0):]:
            self.clock.sleep_until(t)
            nearest = self._wait_for(self.ranges.nearest_ahead, "range reading")
            tick_command = command.copy()
            hits += int(self.smoother.guard(tick_command, np.array([nearest]), forward_only=True)[0])  # it ranges ahead only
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
