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
- `BENCHMARK_SEEDS` [3e6, 4e6): the generated buildings of the benchmark of buildings
  (benchmarks/buildings.py, docs/buildings.md: `world.name: generated`), never used to choose a default.

Layout families (sim/layouts.py), each on a rectangle with an outer wall and one connected
floor: `rooms` (recursive division into rooms joined by doorways), `maze` (a braided
depth-first maze, corridors one cell wide, a few open halls), `hall` (an open room with
furniture and pillars). Free cells cut off from the largest connected floor become walls.
"""

from __future__ import annotations

import numpy as np

from minav_core.config import WorldConfig
from minav_core.sim import layouts
from minav_core.sim.layouts import LAYOUTS
from minav_core.sim.maps import BUILTIN_MAPS, FREE

PIPELINE_SEEDS = range(0, 1_000_000)
PRETRAIN_SEEDS = range(1_000_000, 2_000_000)
HELDOUT_SEEDS = range(2_000_000, 3_000_000)
BENCHMARK_SEEDS = range(3_000_000, 4_000_000)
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


def procedural_map(seed: int) -> tuple[str, list[str]]:
    """(layout family, map rows) of world `seed`: deterministic, one connected floor."""
    rng = np.random.default_rng([seed, 0])
    layout = LAYOUTS[int(rng.integers(len(LAYOUTS)))]
    for _ in range(100):
        h, w = (int(v) for v in rng.integers(7, 17, size=2))
        g = layouts.layout(layout, rng, h, w)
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
