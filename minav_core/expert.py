"""A privileged expert for the simulator: the true map's shortest path, followed from the true pose.

(Outside minav_core/sim, which the collect and evaluate stages depend on as a whole: the
expert is a benchmark's, and adding it reruns no stage.)

It is the ceiling of a task set under the evaluator's dynamics and success test (the 2 Hz
control, smoothing, collision guard, time limit and goal tolerance), never part of the method:
it reads the ground-truth pose and the map, which no learned policy sees.

Per step and robot (pose p, goal g):
- the carrot: among `directions` points at `lookahead` metres from p whose straight segment
  from p keeps the robot's disk `margin` metres off walls and obstacles (and g itself when it is
  that close and in sight), the one with the least `lookahead` + shortest path to g
  (`FloorGrid.path_length`, the path keeping the margin too); where none is found, the
  segment's clearance is relaxed to the robot's radius, then to free cells alone (obstacles fill
  90% of their cell, so a robot pressed against one lies off the floor at its own radius),
  then the path's the same way;
- the heading: towards the carrot, or the goal's yaw once within `align_radius` of g;
- the command: wz = heading error * `turn_gain` (clipped to w_max); the translation towards
  the carrot at v = min(vx_max, `speed_gain` * |g - p|) split into the body frame, vx >= 0
  (the robot cannot reverse) and |vy| <= vy_max; no sideways motion towards a carrot behind
  while far from g (it pressed the robot into furniture, whose friction then held its turn).
"""

from __future__ import annotations

import numpy as np

from minav_core.config import RobotConfig
from minav_core.control import velocity_to_action
from minav_core.sim.geodesic import FloorGrid
from minav_core.sim.world import World


def wrap(angle: np.ndarray) -> np.ndarray:
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


class PathFollower:
    def __init__(self, world: World, robot_cfg: RobotConfig, lookahead: float = 0.6, directions: int = 32, margin: float = 0.15,
                 align_radius: float = 0.7, turn_gain: float = 1.5, speed_gain: float = 1.0):
        self.robot_cfg = robot_cfg
        self.lookahead, self.align_radius = lookahead, align_radius
        self.turn_gain, self.speed_gain = turn_gain, speed_gain
        wide, own = robot_cfg.radius + margin, robot_cfg.radius
        # (clearance of the carrot's path to the goal, clearance of the segment to the carrot), in order
        self.levels = ((wide, wide), (wide, own), (wide, 0.0), (own, own), (own, 0.0), (0.0, 0.0))
        self.floors = {c: FloorGrid(world.is_free, world.extent, world.cell_size, c) for c in (wide, own, 0.0)}
        angles = np.linspace(-np.pi, np.pi, directions, endpoint=False)
        self.ring = lookahead * np.column_stack([np.cos(angles), np.sin(angles)])  # [K, 2]

    def carrots(self, xy: np.ndarray, goal_xy: np.ndarray) -> np.ndarray:
        """[n, 2] the point each robot drives towards (see the module doc)."""
        n, k = len(xy), len(self.ring)
        cand = np.concatenate([xy[:, None] + self.ring[None], goal_xy[:, None]], axis=1)  # [n, K + 1, 2]
        start = np.broadcast_to(xy[:, None], cand.shape)
        goal = np.broadcast_to(goal_xy[:, None], cand.shape)
        reach = np.linalg.norm(cand - start, axis=-1)
        in_reach = np.ones((n, k + 1), bool)
        in_reach[:, k] = reach[:, k] <= self.lookahead
        carrot, found = goal_xy.copy(), np.zeros(n, bool)
        for path_clearance, segment_clearance in self.levels:
            todo = ~found
            if not todo.any():
                break
            c, s, g = (a[todo].reshape(-1, 2) for a in (cand, start, goal))
            cost = np.full(len(c), np.inf)
            ok = in_reach[todo].reshape(-1) & self.floors[segment_clearance].segment_free(s, c)
            path = self.floors[path_clearance].path_length(np.ascontiguousarray(c[ok]), np.ascontiguousarray(g[ok]))
            cost[ok] = reach[todo].reshape(-1)[ok] + path  # inf where the carrot lies off that floor
            cost = cost.reshape(-1, k + 1)
            best = cost.argmin(axis=1)
            hit = np.isfinite(cost[np.arange(len(cost)), best])
            rows = np.flatnonzero(todo)
            carrot[rows[hit]] = cand[rows[hit], best[hit]]
            found[rows[hit]] = True
        return carrot  # robots with no free carrot at all aim at the goal itself (they turn in place)

    def act(self, poses: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """Normalized actions [n, 3] for true poses [n, 3] towards goal poses [n, 3]."""
        poses, goals = np.asarray(poses, float).reshape(-1, 3), np.asarray(goals, float).reshape(-1, 3)
        cfg = self.robot_cfg
        to_goal = np.linalg.norm(goals[:, :2] - poses[:, :2], axis=1)
        delta = self.carrots(poses[:, :2], goals[:, :2]) - poses[:, :2]
        bearing = np.arctan2(delta[:, 1], delta[:, 0])
        heading = np.where(to_goal < self.align_radius, goals[:, 2], bearing)
        wz = np.clip(self.turn_gain * wrap(heading - poses[:, 2]), -cfg.w_max, cfg.w_max)
        speed = np.minimum(cfg.vx_max, self.speed_gain * to_goal)
        rel = wrap(bearing - poses[:, 2])  # the carrot's direction in the body frame
        ahead = (np.cos(rel) > 0) | (to_goal < self.align_radius)  # far carrots behind: turn first
        vx = np.maximum(0.0, speed * np.cos(rel))
        vy = np.where(ahead, np.clip(speed * np.sin(rel), -cfg.vy_max, cfg.vy_max), 0.0)
        return velocity_to_action(vx, vy, wz, cfg)
