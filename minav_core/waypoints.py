"""Waypoints on the map: the policy is asked to reach a point a few metres along the map's path
to its goal, not the goal itself (a policy trained on recorded hindsight goals reaches near
goals far more often than far ones: docs/decisions.md, `map.lookahead`).

The path graph's nodes are the map's frames; an edge joins two frames whose map positions lie
within `link` metres, at the cost of that distance (recorded steps are under 0.25 m apart, so
the robot's own tracks are edges, and tracks that cross link up; walls are whole map cells, so
no edge crosses one where the map is right). Dijkstra from the goal's nearest frame gives each
frame its path length to the goal and its next frame on the way (scipy.sparse.csgraph). A robot
whose estimate lies nearest frame u is given, as its goal, the first frame along u's path at
least `lookahead` metres nearer the goal, facing the path's direction there; the goal itself
once it is within `lookahead` along the path, or when no path joins u to it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from minav_core.config import MapConfig

NEEDS_SCIPY = "a map-mode policy's waypoints need scipy (its path graph): pip install 'minav[map-mode]'"


@dataclass
class Route:
    goal: torch.Tensor  # [3] the goal's map pose
    length: np.ndarray  # [N] path length of every frame to the goal (inf: no path)
    next: np.ndarray  # [N] the next frame on the way (-9999 at the goal and off the graph)


class Waypoints:
    """The path graph of a map's frames (poses [N, 3]) and each robot's waypoint on it."""

    def __init__(self, poses: torch.Tensor, cfg: MapConfig = MapConfig()):
        try:  # imported here: a robot-side install runs image-mode policies without scipy
            from scipy.sparse import coo_matrix
            from scipy.spatial import cKDTree
        except ImportError:
            raise ImportError(NEEDS_SCIPY) from None
        self.xy, self.cfg = poses[:, :2].double().cpu().numpy(), cfg
        self.tree = cKDTree(self.xy)
        pairs = self.tree.query_pairs(cfg.link, output_type="ndarray")
        cost = np.linalg.norm(self.xy[pairs[:, 0]] - self.xy[pairs[:, 1]], axis=1) + 1e-6  # 0 would be no edge
        n = len(self.xy)
        self.graph = coo_matrix((cost, (pairs[:, 0], pairs[:, 1])), shape=(n, n)).tocsr()

    def route(self, goal: torch.Tensor) -> Route:
        """The paths of every frame to a goal's map pose [3]."""
        from scipy.sparse.csgraph import dijkstra  # present: __init__ imported scipy

        node = int(self.tree.query(goal[:2].double().cpu().numpy())[1])
        length, nxt = dijkstra(self.graph, directed=False, indices=node, return_predecessors=True)
        return Route(goal.double().cpu(), length, nxt)

    def waypoint(self, route: Route, estimate: torch.Tensor) -> torch.Tensor:
        """The map pose [3] that a robot at `estimate` [3] is given as its goal on `route`."""
        u = int(self.tree.query(estimate[:2].double().cpu().numpy())[1])
        if self.cfg.lookahead == 0 or not np.isfinite(route.length[u]) or route.length[u] <= self.cfg.lookahead:
            return route.goal
        stop, prev, v = route.length[u] - self.cfg.lookahead, u, u
        while route.length[v] > stop:
            prev, v = v, route.next[v]
        dx, dy = self.xy[v] - self.xy[prev]
        return torch.tensor([*self.xy[v], np.arctan2(dy, dx)], dtype=torch.float64)
