"""Procedural pretraining worlds, from seeds that never name a pipeline world.

A world seed fixes everything about one procedural building: its layout family and map,
cell size, wall height and `texture_seed` (the wall, furniture and floor materials of
`World.mjcf`). Lighting is not a world parameter of the simulator, so it is varied by the
photometric augmentation of training instead (`augment.py`).

Seed ranges (documented in pretrain/README.md, checked by `check_seed_disjoint`):

- `PIPELINE_SEEDS` [0, 1e6): reserved for the pipeline's own worlds and runs: the built-in
  maps' `world.texture_seed`, collect shard seeds and evaluation seeds in params.yaml.
- `PRETRAIN_SEEDS` [1e6, 2e6): the worlds the encoder is trained on.
- `HELDOUT_SEEDS` [2e6, 3e6): procedural worlds kept for measuring it (never trained on).

Layout families, each on a rectangle with an outer wall and one connected floor:
`rooms` (recursive division into rooms joined by doorways), `maze` (a braided depth-first
maze, corridors one cell wide, a few open halls), `hall` (an open room with furniture and
pillars). Free cells cut off from the largest connected floor become walls.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from minav_core.config import WorldConfig
from minav_core.sim.maps import BUILTIN_MAPS, FREE, OBSTACLE, WALL

PIPELINE_SEEDS = range(0, 1_000_000)
PRETRAIN_SEEDS = range(1_000_000, 2_000_000)
HELDOUT_SEEDS = range(2_000_000, 3_000_000)
LAYOUTS = ("rooms", "maze", "hall")
MIN_FREE_CELLS = 16


class SeedRangeError(ValueError):
    """A world seed outside the range its use is reserved for."""


def check_seed_disjoint(seeds, allowed: range, what: str) -> None:
    """Every seed lies in `allowed`, and so outside the other reserved ranges."""
    seeds = np.asarray(list(seeds), dtype=np.int64)
    bad = seeds[(seeds < allowed.start) | (seeds >= allowed.stop)]
    if bad.size:
        raise SeedRangeError(f"{what}: seed {int(bad[0])} lies outside [{allowed.start}, {allowed.stop}), "
                             f"the range reserved for it")


def _rooms(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    """Recursive division: split a free box by a wall with a 1-2 cell doorway until rooms are small."""
    g = np.full((h, w), FREE, dtype="<U1")
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = WALL
    boxes = [(1, 1, h - 1, w - 1)]  # [r0, c0, r1, c1) interior boxes
    min_room = int(rng.integers(2, 4))
    while boxes:
        r0, c0, r1, c1 = boxes.pop()
        bh, bw = r1 - r0, c1 - c0
        can_row, can_col = bh >= 2 * min_room + 1, bw >= 2 * min_room + 1
        if not (can_row or can_col) or (bh * bw <= 30 and rng.uniform() < 0.5):
            continue
        horizontal = can_row and (not can_col or (bh > bw if bh != bw else rng.uniform() < 0.5))
        lo, hi = (r0, r1) if horizontal else (c0, c1)
        cut = int(rng.integers(lo + min_room, hi - min_room))
        span = (c0, c1) if horizontal else (r0, r1)
        door = int(rng.integers(span[0], span[1] - 1))
        width = int(rng.integers(1, 3))
        if horizontal:
            g[cut, c0:c1] = WALL
            g[cut, door:door + width] = FREE
            boxes += [(r0, c0, cut, c1), (cut + 1, c0, r1, c1)]
        else:
            g[r0:r1, cut] = WALL
            g[door:door + width, cut] = FREE
            boxes += [(r0, c0, r1, cut), (r0, cut + 1, r1, c1)]
    return g


def _maze(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    """Depth-first maze on the odd cells, braided (extra walls knocked out) with a few open halls."""
    h, w = h | 1, w | 1  # odd sides so that walls and corridors alternate
    g = np.full((h, w), WALL, dtype="<U1")
    start = (1, 1)
    g[start] = FREE
    stack = [start]
    while stack:
        r, c = stack[-1]
        options = [(r + dr, c + dc, dr, dc) for dr, dc in ((2, 0), (-2, 0), (0, 2), (0, -2))
                   if 0 < r + dr < h - 1 and 0 < c + dc < w - 1 and g[r + dr, c + dc] == WALL]
        if not options:
            stack.pop()
            continue
        r2, c2, dr, dc = options[rng.integers(len(options))]
        g[r + dr // 2, c + dc // 2] = FREE
        g[r2, c2] = FREE
        stack.append((r2, c2))
    inner = np.argwhere(g[1:-1, 1:-1] == WALL) + 1
    knock = inner[rng.uniform(size=len(inner)) < rng.uniform(0.05, 0.2)]
    g[knock[:, 0], knock[:, 1]] = FREE
    for _ in range(int(rng.integers(0, 3))):
        r, c = int(rng.integers(1, h - 3)), int(rng.integers(1, w - 3))
        g[r:r + 2, c:c + 2] = FREE
    return g


def _hall(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    """An open room with furniture ('o') and a few wall pillars."""
    g = np.full((h, w), FREE, dtype="<U1")
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = WALL
    inner = np.argwhere(g == FREE)
    u = rng.uniform(size=len(inner))
    furniture, pillars = rng.uniform(0.03, 0.12), rng.uniform(0.0, 0.05)
    g[tuple(inner[u < furniture].T)] = OBSTACLE
    g[tuple(inner[(u >= furniture) & (u < furniture + pillars)].T)] = WALL
    return g


def _keep_largest_floor(g: np.ndarray) -> np.ndarray:
    """Free cells outside the largest 4-connected floor component become walls."""
    labels, n = ndimage.label(g == FREE)
    if n > 1:
        sizes = ndimage.sum(np.ones_like(labels), labels, index=np.arange(1, n + 1))
        g = g.copy()
        g[(labels > 0) & (labels != 1 + int(np.argmax(sizes)))] = WALL
    return g


def procedural_map(seed: int) -> tuple[str, list[str]]:
    """(layout family, map rows) of world `seed`: deterministic, one connected floor."""
    rng = np.random.default_rng([seed, 0])
    layout = LAYOUTS[int(rng.integers(len(LAYOUTS)))]
    for _ in range(100):
        h, w = (int(v) for v in rng.integers(7, 17, size=2))
        g = _keep_largest_floor({"rooms": _rooms, "maze": _maze, "hall": _hall}[layout](rng, h, w))
        if (g == FREE).sum() >= MIN_FREE_CELLS:
            return layout, ["".join(row) for row in g]
    raise RuntimeError(f"procedural_map: seed {seed} found no map with {MIN_FREE_CELLS} free cells")


def is_builtin_layout(rows: list[str]) -> bool:
    return any(rows == list(builtin) for builtin in BUILTIN_MAPS.values())


def world_config(seed: int) -> WorldConfig:
    """The WorldConfig of procedural world `seed` (a pretraining or a held-out seed)."""
    if seed not in PRETRAIN_SEEDS and seed not in HELDOUT_SEEDS:
        raise SeedRangeError(f"world seed {seed}: procedural worlds use seeds in [{PRETRAIN_SEEDS.start}, "
                             f"{HELDOUT_SEEDS.stop}); [0, {PIPELINE_SEEDS.stop}) is reserved for pipeline worlds")
    _, rows = procedural_map(seed)
    if is_builtin_layout(rows):  # never observed; guards the "built-in worlds are never seen" promise
        raise SeedRangeError(f"world seed {seed}: its layout equals a built-in map")
    rng = np.random.default_rng([seed, 1])
    return WorldConfig(name="custom", custom_map=rows, cell_size=round(float(rng.uniform(0.8, 1.5)), 3),
                       wall_height=round(float(rng.uniform(0.7, 1.6)), 3), texture_seed=seed)
