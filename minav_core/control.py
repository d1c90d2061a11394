"""Velocity control shared by the simulator and real-robot drivers (numpy only, no MuJoCo).

Action mapping: a = [a_x, a_y, a_z] in [-1, 1]^3 means vx = (a_x + 1) / 2 * vx_max,
vy = a_y * vy_max, wz = a_z * w_max (a_x = -1 stops).
Smoothing: the policy-rate command is upsampled to smooth_hz by a first-order filter,
v <- v + alpha * (command - v), alpha = 1 - exp(-1 / (smooth_hz * smooth_tau)).
Collision guard: when the nearest obstacle in the direction of the commanded translation
(from the body centre, in the guard fan around it: `motion_direction`) is closer than
guard_distance + radius, translation stops: the command's vx and vy become 0 and the
smoothed ones are zeroed (a hard stop, as a LiDAR safety layer does); turning goes on.
"""

from __future__ import annotations

import math

import numpy as np


def action_to_velocity(a, robot_cfg) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Normalized actions [..., 3] in [-1, 1] -> robot-frame (vx, vy, wz) in m/s, m/s, rad/s."""
    a = np.clip(np.asarray(a, dtype=float), -1.0, 1.0)
    vx = (a[..., 0] + 1.0) * 0.5 * robot_cfg.vx_max
    vy = a[..., 1] * robot_cfg.vy_max
    wz = a[..., 2] * robot_cfg.w_max
    return vx, vy, wz


def velocity_to_action(vx, vy, wz, robot_cfg) -> np.ndarray:
    """Inverse of `action_to_velocity`: robot-frame velocities -> float32 [..., 3] in [-1, 1]."""
    ax = 2.0 * np.asarray(vx) / robot_cfg.vx_max - 1.0
    ay = np.asarray(vy) / robot_cfg.vy_max if robot_cfg.vy_max > 0 else np.zeros_like(ax)
    az = np.asarray(wz) / robot_cfg.w_max
    return np.clip(np.stack([ax, ay, az], axis=-1), -1.0, 1.0).astype(np.float32)


def step_timing(robot_cfg) -> tuple[int, int]:
    """(smoothing ticks per policy step, physics steps per smoothing tick); RobotConfig checks both are whole."""
    ticks = round(robot_cfg.smooth_hz / robot_cfg.control_hz)
    substeps = round(1.0 / (robot_cfg.smooth_hz * robot_cfg.physics_dt))
    return int(ticks), int(substeps)


def guard_limit(robot_cfg) -> float:
    """Distance from the body centre below which the guard stops translation, metres."""
    return robot_cfg.guard_distance + robot_cfg.radius


class VelocitySmoother:
    """The smoothing filter of n robots, with the guard's hard stop on translation."""

    def __init__(self, robot_cfg, n: int = 1):
        self.robot_cfg = robot_cfg
        tau = robot_cfg.smooth_tau
        self.alpha = 1.0 if tau == 0 else 1.0 - math.exp(-1.0 / (robot_cfg.smooth_hz * tau))
        self.v = np.zeros((n, 3))  # robot-frame velocity after smoothing, m/s, rad/s

    def reset(self) -> None:
        self.v[:] = 0.0

    def guard(self, command: np.ndarray, nearest: np.ndarray, forward_only: bool = False) -> np.ndarray:
        """Stop translation in place where the nearest obstacle in its direction [n] is too close
        (forward_only: a sensor that sees only ahead, which stops vx alone); -> blocked bool [n]."""
        blocked = np.asarray(nearest, dtype=float).reshape(-1) < guard_limit(self.robot_cfg)
        axes = slice(0, 1) if forward_only else slice(0, 2)
        command[blocked, axes] = 0.0
        self.v[blocked, axes] = 0.0
        return blocked

    def advance(self, command: np.ndarray, ticks: int) -> np.ndarray:
        """`ticks` smooth_hz ticks towards command [n, 3] (m/s, rad/s) -> smoothed velocity of each tick [n, ticks, 3].

        After k ticks of v <- v + alpha (c - v): v_k = c + (v_0 - c) (1 - alpha)^k."""
        decay = (1.0 - self.alpha) ** np.arange(1, ticks + 1)
        ramp = command[:, None] + (self.v - command)[:, None] * decay[None, :, None]
        self.v = ramp[:, -1].copy()
        return ramp


def motion_direction(command: np.ndarray) -> np.ndarray:
    """The commanded translation's direction [n] from the heading, rad (0 when it does not translate)."""
    moving = np.hypot(command[:, 0], command[:, 1]) > 1e-9
    return np.where(moving, np.arctan2(command[:, 1], command[:, 0]), 0.0)
