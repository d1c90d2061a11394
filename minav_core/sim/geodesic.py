"""Shortest collision-free path lengths over a world's floor (numpy + scipy).

The floor where a disk of radius `clearance` fits (`World.is_free`) is sampled on a square grid
of spacing h = cell_size / 20 (5 cm at the default 1 m cells). Each grid point is joined to its
16 neighbours (the 8 adjacent points and the 8 knight moves) whose joining segment stays free,
and Dijkstra gives the graph distances. A query point joins the nearest free grid point
within two spacings; when the straight segment between the two points is free, its exact
length is returned instead. Every length is that of a free polyline, so never shorter than the
true shortest path (up to the sampling of segments every half spacing). It is longer by at most
2.7% along straight runs (the worst direction lies between a knight move and a diagonal; 8
neighbours alone would be up to 8.2%), plus a few centimetres at each end and at each corner it
bends around, whose grid points lie off the corner: against exact detours around one obstacle
(tests/test_sim.py) 0.04-0.19 m (median 0.10 m, 3%) long at the default cell size.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

SPACINGS_PER_CELL = 20
NEIGHBOURS = [(1, 0), (0, 1), (1, 1), (1, -1), (2, 1), (1, 2), (2, -1), (1, -2)]  # half of the 16
EDGE_SAMPLES = (0.25, 0.5, 0.75)  # inner points of an edge that must be free too
SNAP_REACH = 2  # grid spacings a query point may lie from its grid point
SOURCES_KEPT = 64  # Dijkstra results kept per grid (evaluation tasks query one goal many times)


class FloorGrid:
    """The free floor of one world at one clearance as a grid graph with cached distances."""

    def __init__(self, is_free, extent: tuple[float, float, float, float], cell_size: float,
                 clearance: float):
        self.is_free = lambda xy: is_free(xy, clearance)
        self.h = cell_size / SPACINGS_PER_CELL
        self.nx = int(round(extent[1] / self.h))
        self.ny = int(round(extent[3] / self.h))
        ix, iy = np.meshgrid(np.arange(self.nx), np.arange(self.ny), indexing="ij")
        free = self.is_free(self._points(ix, iy))
        self.index = np.full(free.shape, -1, dtype=np.int64)
        self.index[free] = np.arange(int(free.sum()))
        self.graph = self._edges(free)
        self._from: dict[int, np.ndarray] = {}

    def _points(self, ix, iy) -> np.ndarray:
        return np.stack([(np.asarray(ix) + 0.5) * self.h, (np.asarray(iy) + 0.5) * self.h], axis=-1)

    def _edges(self, free: np.ndarray):
        ia, ja = np.nonzero(free)
        rows, cols, weights = [], [], []
        for di, dj in NEIGHBOURS:
            ib, jb = ia + di, ja + dj
            ok = (ib >= 0) & (ib < self.nx) & (jb >= 0) & (jb < self.ny)
            ok[ok] = free[ib[ok], jb[ok]]
            for f in EDGE_SAMPLES:
                ok[ok] = self.is_free(self._points(ia[ok] + f * di, ja[ok] + f * dj))
            a, b = self.index[ia[ok], ja[ok]], self.index[ib[ok], jb[ok]]
            rows += [a, b]
            cols += [b, a]
            weights.append(np.full(2 * len(a), self.h * math.hypot(di, dj)))
        n = int(free.sum())
        return coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(n, n)).tocsr()

    def segment_free(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """bool [m]: the segments a[i] -> b[i] stay free (sampled every half spacing)."""
        steps = int(np.ceil(np.linalg.norm(b - a, axis=-1).max(initial=0.0) / (0.5 * self.h))) + 1
        t = np.linspace(0.0, 1.0, steps + 1)[:, None, None]
        return self.is_free(a[None] + t * (b - a)[None]).all(axis=0)

    def snap(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest free grid point of each point [m, 2] that a free segment reaches:
        (node index, -1 for none; metres to it)."""
        base_i = np.floor(xy[:, 0] / self.h - 0.5).astype(np.int64)
        base_j = np.floor(xy[:, 1] / self.h - 0.5).astype(np.int64)
        best, gap = np.full(len(xy), -1), np.full(len(xy), np.inf)
        for di in range(-SNAP_REACH + 1, SNAP_REACH + 1):
            for dj in range(-SNAP_REACH + 1, SNAP_REACH + 1):
                i, j = base_i + di, base_j + dj
                inside = (i >= 0) & (i < self.nx) & (j >= 0) & (j < self.ny)
                node = np.where(inside, self.index[np.clip(i, 0, self.nx - 1), np.clip(j, 0, self.ny - 1)], -1)
                d = np.linalg.norm(self._points(i, j) - xy, axis=-1)
                better = (node >= 0) & (d < gap)
                better[better] = self.segment_free(xy[better], self._points(i[better], j[better]))
                best, gap = np.where(better, node, best), np.where(better, d, gap)
        return best, gap

    def distances_from(self, node: int) -> np.ndarray:
        if node not in self._from:
            if len(self._from) >= SOURCES_KEPT:
                self._from.pop(next(iter(self._from)))
            self._from[node] = dijkstra(self.graph, indices=node)
        return self._from[node]

    def path_length(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Metres from a[i] to b[i] ([m, 2] each); inf where either point has no free grid point
        in reach or they are not connected."""
        out = np.full(len(a), np.inf)
        na, ga = self.snap(a)
        nb, gb = self.snap(b)
        ok = (na >= 0) & (nb >= 0)
        straight = ok.copy()
        straight[ok] = self.segment_free(a[ok], b[ok])
        out[straight] = np.linalg.norm(a[straight] - b[straight], axis=-1)
        around = ok & ~straight  # only these need the graph
        # one Dijkstra per distinct node on the side with fewer of them (the graph is undirected)
        src, dst = (na, nb) if len(np.unique(na[around])) <= len(np.unique(nb[around])) else (nb, na)
        for s in np.unique(src[around]):
            pick = around & (src == s)
            out[pick] = ga[pick] + self.distances_from(int(s))[dst[pick]] + gb[pick]
        return out
