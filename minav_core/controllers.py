"""What turns a robot's state into commands: the learned policy, or a baseline beside it.

Every controller has one interface: `start(rows, streams)` begins the episodes of robots
`rows`, each with its own random stream (an int), and `command(rows, stack, goal, here,
waypoint)` gives their commands [B, 3] in [-1, 1]^3 from the policy's stacked state
[B, H, D], its goal features [B, D], and on a map the localized pose and waypoint [B, 3].
Per-robot streams make a robot's commands the same whether it runs alone or in a batch.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from minav_core.choice import CriticChoice


def stream_generator(seed: int, stream: int) -> torch.Generator:
    return torch.Generator().manual_seed(seed * 2**32 + 1 + int(stream))


class LearnedController:
    """The artifact's actor, or its critic's choice among candidates drawn per robot."""

    def __init__(self, policy, n: int):
        self.policy = policy
        self.choice = isinstance(policy, CriticChoice)
        self.gens: list[torch.Generator | None] = [None] * n

    def start(self, rows: np.ndarray, streams: np.ndarray) -> None:
        if self.choice:
            for row, stream in zip(rows.tolist(), np.asarray(streams).tolist()):
                self.gens[row] = stream_generator(self.policy.seed, stream)

    @torch.no_grad()
    def command(self, rows, stack, goal, here=None, waypoint=None) -> np.ndarray:
        if not self.choice:
            return self.policy(stack.flatten(1).float(), goal.float()).cpu().numpy().astype(np.float32)
        obs = torch.cat([stack.flatten(1).float(), goal.float()], dim=1)
        u = torch.cat([self.policy.draw(1, self.gens[row]) for row in rows.tolist()])
        return self.policy.choose(obs, u).cpu().numpy().astype(np.float32)


class RandomController:
    """Uniform commands in [-1, 1]^3 (the random baseline)."""

    def __init__(self, seed: int, n: int):
        self.seed, self.rngs = seed, [np.random.default_rng([seed]) for _ in range(n)]

    def start(self, rows: np.ndarray, streams: np.ndarray) -> None:
        for row, stream in zip(rows.tolist(), np.asarray(streams).tolist()):
            self.rngs[row] = np.random.default_rng([self.seed, int(stream)])

    def command(self, rows, stack=None, goal=None, here=None, waypoint=None) -> np.ndarray:
        return np.stack([self.rngs[row].uniform(-1.0, 1.0, 3) for row in rows.tolist()]).astype(np.float32)


class PursuitController:
    """Pure pursuit of the map's waypoint (no learning): turn toward it, drive when it lies
    ahead; at the goal itself, turn to the goal image's heading."""

    def __init__(self, cfg, robot: dict, n: int):
        self.cfg, self.robot = cfg, robot

    def start(self, rows: np.ndarray, streams: np.ndarray) -> None:
        pass

    def command(self, rows, stack, goal, here, waypoint) -> np.ndarray:
        here, waypoint = here.double().numpy(), waypoint.double().numpy()
        d = waypoint[:, :2] - here[:, :2]
        dist = np.linalg.norm(d, axis=1)
        bearing = np.arctan2(d[:, 1], d[:, 0]) - here[:, 2]
        at_goal = dist < 0.15  # the waypoint is the goal itself and the robot is on it
        bearing = np.where(at_goal, waypoint[:, 2] - here[:, 2], bearing)
        bearing = (bearing + np.pi) % (2 * np.pi) - np.pi
        wz = np.clip(self.cfg.turn_gain * bearing / self.robot["w_max"], -1.0, 1.0)
        ahead = (np.abs(bearing) < math.radians(self.cfg.turn_in_place_deg)) & ~at_goal
        vx = np.where(ahead, self.cfg.speed * np.cos(bearing) * np.minimum(1.0, dist / 0.5), 0.0)
        ax = 2.0 * np.clip(vx, 0.0, 1.0) - 1.0  # a_x = -1 is standstill
        return np.column_stack([ax, np.zeros_like(ax), wz]).astype(np.float32)
