"""Wheel odometry of simulated robots: what their wheels report for each policy step.

The wheels report the motion they were driven at (the smoothed, guarded velocity targets of
the step's ticks, integrated in the body frame: `wheel_motion`), not the motion the body
made: where a wall holds the body, the wheels slip and report motion it did not make.
Each robot's reading of a step's wheel motion z = (dx, dy, dyaw) is

    z_k * s_k * (1 + relative_noise * n_k) + floor_k * m_k,   dyaw += b * dt

with s_k = 1 + scale_std * N(0, 1) drawn once per robot (a scale error that persists), b a
yaw-rate bias that wanders as an Ornstein-Uhlenbeck process (standard deviation
yaw_bias_std_deg_s, correlation time yaw_bias_tau_s), and n, m fresh N(0, 1) every step.
`error_scale` multiplies every error. numpy only: the simulator does not import torch.
"""

from __future__ import annotations

import math

import numpy as np


def wheel_motion(ramp: np.ndarray, tick_dt: float) -> np.ndarray:
    """Body-frame velocities of each tick [n, ticks, 3] (m/s, m/s, rad/s) held for tick_dt ->
    the motion they drive [n, 3] (dx, dy, dyaw) in the axes of the step's start."""
    n = ramp.shape[0]
    x, y, yaw = np.zeros(n), np.zeros(n), np.zeros(n)
    for k in range(ramp.shape[1]):
        vx, vy, wz = ramp[:, k, 0], ramp[:, k, 1], ramp[:, k, 2]
        mid = yaw + 0.5 * wz * tick_dt  # the tick's mean heading
        x += (vx * np.cos(mid) - vy * np.sin(mid)) * tick_dt
        y += (vx * np.sin(mid) + vy * np.cos(mid)) * tick_dt
        yaw += wz * tick_dt
    return np.column_stack([x, y, yaw])


class WheelOdometer:
    """The odometers of n robots, each with its own seeded draws (`seeds[i]`: an int or a list
    of ints for numpy's SeedSequence), so a robot's readings do not depend on the others."""

    def __init__(self, cfg, seeds: list, step_dt: float):
        self.cfg, self.step_dt = cfg, step_dt
        self.rngs = [np.random.default_rng(s) for s in seeds]
        e = cfg.error_scale
        self.scale = np.array([1.0 + e * cfg.scale_std * r.standard_normal(3) for r in self.rngs]).reshape(-1, 3)
        self.bias_std = math.radians(cfg.yaw_bias_std_deg_s) * e
        self.bias = np.array([self.bias_std * r.standard_normal() for r in self.rngs])  # rad/s, stationary start
        self.phi = math.exp(-step_dt / cfg.yaw_bias_tau_s)
        self.floor = e * np.array([cfg.translation_noise_m, cfg.translation_noise_m, cfg.yaw_noise_rad])

    def read(self, motion: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """The readings [len(rows), 3] of robots `rows` (None: all) for their wheel motion [len(rows), 3]."""
        rows = np.arange(len(self.rngs)) if rows is None else np.asarray(rows)
        out = np.empty((len(rows), 3))
        kick = math.sqrt(1.0 - self.phi ** 2) * self.bias_std
        for j, i in enumerate(rows.tolist()):
            r = self.rngs[i]
            self.bias[i] = self.phi * self.bias[i] + kick * r.standard_normal()
            noise = 1.0 + self.cfg.error_scale * self.cfg.relative_noise * r.standard_normal(3)
            out[j] = motion[j] * self.scale[i] * noise + self.floor * r.standard_normal(3)
            out[j, 2] += self.bias[i] * self.step_dt
        return out
