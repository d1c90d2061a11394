"""Procedural building layouts as map rows (maps.py reads them), from a seeded numpy generator.

Families, each on a rectangle with an outer wall and one connected floor:

- `rooms`: recursive division into rooms joined by 1-2 cell doorways.
- `maze`: a braided depth-first maze, corridors one cell wide, a few open halls.
- `hall`: an open room with furniture ('o') and wall pillars.
- `building`: an office floor: a corridor 1-2 cells wide along the long side, rooms on both
  sides (recursive division) each with its own door onto it, at one end an open hall with
  furniture and pillars, and furniture in the rooms.

The first three are the encoder's pretraining worlds (pretrain/worlds.py draws them in a
fixed order, so their code must keep its random draws). `generated_map` sizes any family to a
floor area, for the simulator's `world.name: generated`. Free cells cut off from the largest
connected floor become walls.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from .cells import FREE, OBSTACLE, WALL

LAYOUTS = ("rooms", "maze", "hall")  # the pretraining families, in the order their seeds draw them
GENERATED_LAYOUTS = ("building", *LAYOUTS)
AREA_TOLERANCE = 0.1  # a generated map's floor area lies within this fraction of the asked one
SIZE_TRIES = 200  # rectangles tried before a generated map gives up


def _walled(h: int, w: int) -> np.ndarray:
    g = np.full((h, w), FREE, dtype="<U1")
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = WALL
    return g


def _divide(g: np.ndarray, rng: np.random.Generator, boxes: list[tuple[int, int, int, int]], min_room: int) -> None:
    """Recursive division of free boxes [r0, c0, r1, c1) in place: split a box by a wall with a
    1-2 cell doorway until its rooms are small (rooms then form a tree through the doorways)."""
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


def _rooms(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    """Recursive division of the whole floor into rooms joined by doorways."""
    g = _walled(h, w)
    min_room = int(rng.integers(2, 4))
    _divide(g, rng, [(1, 1, h - 1, w - 1)], min_room)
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
    g = _walled(h, w)
    inner = np.argwhere(g == FREE)
    u = rng.uniform(size=len(inner))
    furniture, pillars = rng.uniform(0.03, 0.12), rng.uniform(0.0, 0.05)
    g[tuple(inner[u < furniture].T)] = OBSTACLE
    g[tuple(inner[(u >= furniture) & (u < furniture + pillars)].T)] = WALL
    return g


def _components(g: np.ndarray) -> int:
    return ndimage.label(g == FREE)[1]


def _door_onto(g: np.ndarray, rng: np.random.Generator, room: np.ndarray, wall_row: int, side: int) -> None:
    """Open a 1-2 cell door from `room` (bool mask) through the corridor wall row `wall_row`;
    `side` is the room's row offset from that wall (-1 above it, +1 below)."""
    cols = np.flatnonzero(room[wall_row + side] & (g[wall_row - side] == FREE))
    if cols.size:
        c = int(cols[rng.integers(cols.size)])
        g[wall_row, c] = FREE
        if rng.uniform() < 0.3 and c + 1 in cols:
            g[wall_row, c + 1] = FREE


def _building(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    """An office floor: rooms on both sides of a corridor, each with a door onto it, an open hall
    at one end, furniture in rooms and hall. Laid out with the long side horizontal, then turned."""
    turn = h > w
    if turn:
        h, w = w, h
    g = np.full((h, w), WALL, dtype="<U1")
    cw = int(rng.integers(1, 3))  # corridor width
    avail = h - 2 - cw  # rows for the rooms on both sides and the walls between them and the corridor
    if avail >= 6:
        top = int(rng.integers(2, avail - 3))
        bottom = avail - top - 2
    else:
        top, bottom = (avail - 1 if avail >= 3 else 0), 0  # rooms on one side only, or none
    corridor = 1 + top + (1 if top else 0)  # its first row
    hall = int(rng.integers(3, max(4, w // 3))) if w >= 15 and rng.uniform() < 0.8 else 0  # its columns
    left = bool(rng.uniform() < 0.5)
    c0, c1 = (hall + 2, w - 1) if hall and left else (1, w - 1 - (hall + 1 if hall else 0))
    g[corridor:corridor + cw, 1:w - 1] = FREE
    rooms = np.zeros(g.shape, bool)
    bands = [(1, 1 + top, corridor - 1, -1)] if top else []
    if bottom:
        bands.append((corridor + cw + 1, h - 1, corridor + cw, +1))
    for r0, r1, wall_row, side in bands:
        g[r0:r1, c0:c1] = FREE
        _divide(g, rng, [(r0, c0, r1, c1)], int(rng.integers(2, 4)))
        labels, n = ndimage.label(g[r0:r1] == FREE)
        for k in range(1, n + 1):
            room = np.zeros(g.shape, bool)
            room[r0:r1] = labels == k
            _door_onto(g, rng, room, wall_row, side)
        rooms[r0:r1, c0:c1] = True
    if hall:
        hall_cells = np.zeros(g.shape, bool)
        hall_cells[1:h - 1, (1 if left else w - 1 - hall):(1 + hall if left else w - 1)] = True
        g[hall_cells] = FREE
        _furnish(g, rng, hall_cells, rng.uniform(0.0, 0.04), WALL)  # pillars
        _furnish(g, rng, hall_cells, rng.uniform(0.04, 0.1), OBSTACLE)
    _furnish(g, rng, rooms, rng.uniform(0.03, 0.08), OBSTACLE)
    return g.T.copy() if turn else g


def _furnish(g: np.ndarray, rng: np.random.Generator, where: np.ndarray, fraction: float, kind: str) -> None:
    """Turn about `fraction` of the free cells of `where` that have walls on at most one side
    (never a doorway) into `kind` (furniture or pillars), each kept only where it splits no floor apart."""
    parts = _components(g)
    padded = np.pad(g, 1, constant_values=WALL)
    walls = sum((padded[1 + dr:1 + dr + g.shape[0], 1 + dc:1 + dc + g.shape[1]] == WALL).astype(int)
                for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)))
    cells = np.argwhere(where & (g == FREE) & (walls <= 1))
    for r, c in cells[rng.uniform(size=len(cells)) < fraction]:
        g[r, c] = kind
        if _components(g) > parts:
            g[r, c] = FREE


def keep_largest_floor(g: np.ndarray) -> np.ndarray:
    """Free cells outside the largest 4-connected floor component become walls."""
    labels, n = ndimage.label(g == FREE)
    if n > 1:
        sizes = ndimage.sum(np.ones_like(labels), labels, index=np.arange(1, n + 1))
        g = g.copy()
        g[(labels > 0) & (labels != 1 + int(np.argmax(sizes)))] = WALL
    return g


FAMILIES = {"rooms": _rooms, "maze": _maze, "hall": _hall, "building": _building}


def layout(name: str, rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    """A map of family `name` on an h x w rectangle, its floor one connected component."""
    return keep_largest_floor(FAMILIES[name](rng, h, w))


def floor_area(rows, cell_size: float) -> float:
    """Square metres of floor (free cells and furniture: everything but walls)."""
    return float(sum(len(r) - r.count(WALL) for r in rows) * cell_size ** 2)


def generated_map(seed: int, family: str, area_m2: float, cell_size: float) -> list[str]:
    """Map rows of a `family` building whose floor lies within AREA_TOLERANCE of `area_m2`:
    rectangles of a seeded aspect ratio, rescaled after each try by how far its floor fell from
    the target. The same arguments give the same rows."""
    rng = np.random.default_rng([seed, 2])
    aspect = rng.uniform(1.0, 2.0)
    cells = area_m2 / cell_size ** 2
    fill = 0.8  # the floor's share of the rectangle, learnt from the tries
    for _ in range(SIZE_TRIES):
        side = math.sqrt(cells / fill / aspect)
        h, w = max(5, round(side) + 2), max(5, round(side * aspect) + 2)
        g = layout(family, rng, h, w)
        rows = ["".join(r) for r in g]
        got = floor_area(rows, 1.0)
        if abs(got - cells) <= AREA_TOLERANCE * cells and (g == FREE).sum() >= 16:
            return rows
        fill = min(1.0, max(0.2, fill * math.sqrt(got / cells)))
    raise ValueError(f"world.generated: no {family} map of seed {seed} came within {AREA_TOLERANCE:.0%} of "
                     f"{area_m2:g} m2 in {SIZE_TRIES} tries (try another area_m2 or layout)")
