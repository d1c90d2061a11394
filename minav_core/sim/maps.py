"""Building maps as rows of characters: '#' wall, '.' free floor, 'o' obstacle.

An obstacle is a furniture-like box, lower than the walls, that blocks motion and sight
like a wall. Row 0 is the north edge (largest y), so a map reads like its top-down plot.
At the default cell size of 1 m:

- `simple`: an empty 8 x 8 room (64 m2), the paper's ~60 m2 room.
- `standard`: the same room with furniture-like obstacles, still one connected floor.
- `complex`: ~200 m2 of rooms joined by a corridor and doorways.
- `medium`, `large`: OGBench's PointMaze maps (8 x 8 and 9 x 12), cell for cell
  (OGBench puts its row 0 at the smallest y; here row 0 is north, a mirror image).

`world.name: generated` builds a map from `world.generated` (seed, layout family, floor area)
with sim/layouts.py instead; `world.name: custom` reads `world.custom_map`.
"""

from __future__ import annotations

import numpy as np

from .cells import FREE, MAP_CHARS, OBSTACLE, WALL
from .layouts import generated_map

__all__ = ["BUILTIN_MAPS", "FREE", "MAP_CHARS", "OBSTACLE", "WALL", "load_grid", "parse_map"]


def _from_ogbench(rows: list[list[int]]) -> list[str]:
    return ["".join(WALL if v else FREE for v in row) for row in rows]


BUILTIN_MAPS: dict[str, list[str]] = {
    "simple": [
        "##########",
        "#........#",
        "#........#",
        "#........#",
        "#........#",
        "#........#",
        "#........#",
        "#........#",
        "#........#",
        "##########",
    ],
    "standard": [
        "##########",
        "#........#",
        "#.oo.....#",
        "#......o.#",
        "#........#",
        "#...o....#",
        "#......o.#",
        "#.o......#",
        "#........#",
        "##########",
    ],
    "complex": [
        "#####################",
        "#......#.....#......#",
        "#......#.....#......#",
        "#............#......#",
        "#......#.....#......#",
        "#......#..o..#......#",
        "###.#######.####..###",
        "#...................#",
        "#...................#",
        "####..#####.#####.###",
        "#.......#.....#.....#",
        "#.......#.....#.....#",
        "#..o..........#.....#",
        "#.......#...........#",
        "#####################",
    ],
    "medium": _from_ogbench([
        [1, 1, 1, 1, 1, 1, 1, 1],
        [1, 0, 0, 1, 1, 0, 0, 1],
        [1, 0, 0, 1, 0, 0, 0, 1],
        [1, 1, 0, 0, 0, 1, 1, 1],
        [1, 0, 0, 1, 0, 0, 0, 1],
        [1, 0, 1, 0, 0, 1, 0, 1],
        [1, 0, 0, 0, 1, 0, 0, 1],
        [1, 1, 1, 1, 1, 1, 1, 1],
    ]),
    "large": _from_ogbench([
        [1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1],
        [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 1],
        [1, 0, 1, 1, 0, 1, 0, 1, 0, 1, 0, 1],
        [1, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1],
        [1, 0, 1, 1, 1, 1, 0, 1, 1, 1, 0, 1],
        [1, 0, 0, 1, 0, 1, 0, 0, 0, 0, 0, 1],
        [1, 1, 0, 1, 0, 1, 0, 1, 0, 1, 1, 1],
        [1, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1],
        [1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1],
    ]),
}


def parse_map(rows: list[str], key: str = "world.custom_map") -> np.ndarray:
    """Validate map rows and return them as a [rows, cols] array of single characters.

    Raises ValueError with one line naming `key` when the map is empty, ragged, uses an
    unknown character, has no free cell or is not closed by walls ('#' all around its border:
    the robot would drive out of it).
    """
    if not rows:
        raise ValueError(f"{key}: expected a list of map rows, got none")
    width = len(rows[0])
    for i, row in enumerate(rows):
        if not isinstance(row, str) or len(row) != width or width == 0:
            raise ValueError(f"{key}: row {i} has length {len(row) if isinstance(row, str) else '?'}, "
                             f"expected every row to have length {width} (a rectangular map)")
        bad = set(row) - MAP_CHARS
        if bad:
            raise ValueError(f"{key}: row {i} has character(s) {''.join(sorted(bad))!r}, "
                             f"expected only '#' (wall), '.' (free) or 'o' (obstacle)")
    grid = np.array([list(r) for r in rows], dtype="<U1")
    if not np.any(grid == FREE):
        raise ValueError(f"{key}: the map has no free '.' cell")
    border = np.ones(grid.shape, bool)
    border[1:-1, 1:-1] = False
    open_rows, open_cols = np.nonzero(border & (grid != WALL))
    if open_rows.size:
        r, c = int(open_rows[0]), int(open_cols[0])
        raise ValueError(f"{key}: row {r}, column {c} is '{grid[r, c]}' on the map's border; surround the map "
                         f"with walls '#' (the robot would drive out of it)")
    return grid


def load_grid(cfg) -> np.ndarray:
    """The map of a WorldConfig: a built-in by name, `world.custom_map` when name is custom, or
    the building of `world.generated` (sim/layouts.py) when name is generated."""
    if cfg.name == "custom":
        return parse_map(list(cfg.custom_map))
    if cfg.name == "generated":
        gen = cfg.generated
        return parse_map(generated_map(gen.seed, gen.layout, gen.area_m2, cfg.cell_size), key="world.generated")
    return parse_map(BUILTIN_MAPS[cfg.name], key=f"world.name={cfg.name}")
