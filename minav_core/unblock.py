"""Getting a held robot moving again, from its own odometry.

A robot whose guard (or a contact) holds it in front of an obstacle reports, in its wheel
odometry, far less forward motion than it commanded. The next command then slides sideways
instead of pressing on (turns in place on a robot without sideways motion), to the side the
controller turns to (else the side it slid to last), keeping the controller's turn: the robot
moves along the obstacle until the way ahead is clear. Nothing but the commands and the
odometry is read, so it runs the same on a robot and in the simulator.
"""

from __future__ import annotations

import numpy as np

STOP = np.array([-1.0, 0.0, 0.0], dtype=np.float32)  # a_x = -1 is standstill


class Unblocker:
    """n robots' last commands; `adjust(rows, commands, odometry)` replaces the commands of the
    robots held on their last step. cfg: config.json "unblock" (None or enabled false: off)."""

    def __init__(self, cfg: dict | None, robot: dict, n: int):
        self.on = bool(cfg and cfg["enabled"])
        self.progress = float(cfg["progress"]) if self.on else 0.0
        self.step_m = float(robot["vx_max"]) / float(robot["control_hz"])  # forward metres per step at a_x = 1
        self.sideways = float(robot["vy_max"]) > 0
        self.last = np.tile(STOP, (n, 1))
        self.side = np.ones(n, dtype=np.float32)

    def reset(self, rows: np.ndarray) -> None:
        self.last[np.asarray(rows)] = STOP

    def adjust(self, rows: np.ndarray, commands: np.ndarray, odometry) -> np.ndarray:
        """Commands [B, 3] of robots rows, given their odometry since the last step [B, 3] (None: none yet)."""
        rows, commands = np.asarray(rows), np.array(commands, dtype=np.float32)
        if self.on and odometry is not None:
            forward = np.asarray(odometry, dtype=np.float64).reshape(-1, 3)[:, 0]
            wanted = (self.last[rows, 0] + 1.0) / 2.0 * self.step_m
            held = (wanted > 0.2 * self.step_m) & (forward < self.progress * wanted) & (commands[:, 0] > -0.5)
            if held.any():
                turn = commands[held, 2]
                side = np.where(np.abs(turn) > 0.1, np.sign(turn), self.side[rows[held]]).astype(np.float32)
                self.side[rows[held]] = side
                commands[held] = (np.stack([-np.ones_like(side), side, turn], 1) if self.sideways
                                  else np.stack([-np.ones_like(side), np.zeros_like(side), side], 1))
        self.last[rows] = commands
        return commands
