"""The benchmark of buildings (docs/buildings.md): its buildings, their time limits, and one
`dvc exp run --queue` per building x training seed.

    python benchmarks/buildings.py --dry-run             # print the queue commands, run nothing
    python benchmarks/buildings.py --run --jobs 2        # queue them all, then start the queue's workers
    python benchmarks/buildings.py --dry-run --only office65 complex --seeds 0
    python benchmarks/buildings.py --dry-run --rungs      # ... and each one's diagnostic rung runs
    python benchmarks/buildings.py --docs                # rewrite the buildings block of docs/buildings.md

Buildings: the built-in `simple`, `standard` and `complex`, and generated ones (`world.name:
generated`, sim/layouts.py) from seeds in BENCHMARK_SEEDS, which no pretraining, held-out or
pipeline world uses and on which no default is chosen. Their look-alike walls come from
`world.wall_materials`; `world.wall_faces` stays as it ships. Every other parameter is the
shipped default, so each experiment is the default pipeline in that building with one
`train.seed`. Time limit (`evaluate.max_steps`): the paper's 40 / 60 / 80 steps (20 / 30 / 40 s at
2 Hz) in the built-in worlds; in a generated one twice its longest held-out task's shortest path
at robot.vx_max (`minav_core.evaluate.episode_limit`, on the tasks `evaluate` draws from
evaluate.heldout_seed). Experiments are named `bldg-<building>-seed<k>` (scripts/buildings_table.py
reads them back); with --rungs each also gets its diagnostic rung runs, `bldg-<building>-seed<k>-<rung>`
(`truepose`: the learner on true poses with the true reward, train.mode state).
"""

from __future__ import annotations

import argparse
import copy
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from machine import replace_block  # noqa: E402

from minav_core.config import Params, WorldConfig  # noqa: E402
from minav_core.pretrain.worlds import BENCHMARK_SEEDS, check_seed_disjoint  # noqa: E402
from minav_core.sim.layouts import floor_area  # noqa: E402
from minav_core.sim.maps import load_grid  # noqa: E402

TRAINING_SEEDS = (0, 1, 2)
# diagnostic rungs (--rungs), beside the default: where a building's failures lie
RUNGS = {"truepose": {"train.mode": "state", "train.reward": "ground_truth"}}  # rung 1: the learner on true poses
EXP_NAME = re.compile(rf"^bldg-(?P<building>[a-z0-9]+)-seed(?P<seed>\d+)(?:-(?P<rung>{'|'.join(RUNGS)}))?$")
DOC, MARKER = ROOT / "docs/buildings.md", "buildings-definition"


@dataclass(frozen=True)
class Building:
    name: str  # [a-z0-9]+: part of the experiment's name
    world: dict = field(default_factory=dict)  # world.* keys set with -S (dotted below world)

    @property
    def generated(self) -> bool:
        return self.world.get("name") == "generated"


def _generated(name: str, seed: int, layout: str, area_m2: int, materials: int) -> Building:
    """A generated building: its seed also seeds its textures; `materials` look-alike wall materials."""
    return Building(name, {"name": "generated", "generated.seed": seed, "generated.layout": layout,
                           "generated.area_m2": area_m2, "texture_seed": seed, "wall_materials": materials})


BUILDINGS = [
    Building("simple", {"name": "simple"}),
    Building("standard", {"name": "standard"}),
    Building("complex", {"name": "complex"}),
    _generated("office65", 3_000_016, "building", 65, 4),
    _generated("office100", 3_000_001, "building", 100, 6),
    _generated("office140", 3_000_003, "building", 140, 5),
    _generated("office190", 3_000_004, "building", 190, 8),
    _generated("office245", 3_000_005, "building", 245, 6),
    _generated("rooms110", 3_000_006, "rooms", 110, 4),
    _generated("maze80", 3_000_007, "maze", 80, 3),
    _generated("hall160", 3_000_008, "hall", 160, 4),
]
check_seed_disjoint([b.world["generated.seed"] for b in BUILDINGS if b.generated], BENCHMARK_SEEDS,
                    "benchmarks/buildings.py")


def building(name: str) -> Building:
    found = [b for b in BUILDINGS if b.name == name]
    if not found:
        names = ", ".join(b.name for b in BUILDINGS)
        raise SystemExit(f"benchmarks/buildings.py: no building {name!r} (expected one of {names})")
    return found[0]


def overrides(b: Building) -> dict[str, object]:
    """The building's params as `-S` keys (its time limit not included)."""
    return {f"world.{k}": v for k, v in b.world.items()}


def _set(tree: dict, dotted: str, value) -> None:
    *parents, leaf = dotted.split(".")
    for key in parents:
        tree = tree.setdefault(key, {})
    tree[leaf] = value


def building_params(b: Building, params_file: Path = ROOT / "params.yaml", **extra) -> Params:
    """params.yaml with the building's keys (and `extra` dotted keys) set, validated."""
    raw = copy.deepcopy(yaml.safe_load(params_file.read_text()))
    for key, value in {**overrides(b), **extra}.items():
        _set(raw, key, value)
    return Params.model_validate(raw)


def area_m2(world: WorldConfig) -> float:
    return floor_area(["".join(r) for r in load_grid(world)], world.cell_size)


_LIMITS: dict[tuple[str, Path], int] = {}  # (building, params file) -> steps: the tasks take seconds to draw


def max_steps(b: Building, params_file: Path = ROOT / "params.yaml") -> int:
    """The building's evaluation step limit, as `evaluate.max_steps: auto` computes it on the
    held-out tasks (drawn only for a world without a paper limit)."""
    from minav_core.evaluate import PAPER_LIMITS, episode_limit, make_tasks
    from minav_core.sim.world import World

    key = (b.name, params_file)
    if key not in _LIMITS:
        p = building_params(b, params_file, **{"evaluate.max_steps": "auto"})
        tasks = None if p.world.name in PAPER_LIMITS else make_tasks(World.from_config(p.world), p, p.evaluate.heldout_seed)
        _LIMITS[key] = episode_limit(p, tasks)
    return _LIMITS[key]


def exp_name(b: Building, seed: int, rung: str | None = None) -> str:
    return f"bldg-{b.name}-seed{seed}" + (f"-{rung}" if rung else "")


def queue_command(b: Building, seed: int, params_file: Path = ROOT / "params.yaml", rung: str | None = None) -> list[str]:
    """`dvc exp run --queue` of building b with train.seed `seed`: the default, or a diagnostic rung."""
    sets = {**overrides(b), "evaluate.max_steps": max_steps(b, params_file), "train.seed": seed, **RUNGS.get(rung, {})}
    return ["dvc", "exp", "run", "--queue", "-n", exp_name(b, seed, rung),
            *[a for k, v in sets.items() for a in ("-S", f"{k}={v}")]]


def definition_markdown(buildings: list[Building]) -> str:
    """The buildings as a table (kind, floor area, map size, look-alike materials, time limit),
    then the generated ones' maps."""
    lines = ["| building | kind | floor area | map (cells) | wall materials | time limit (steps / s) | seed |",
             "|---|---|---|---|---|---|---|"]
    for b in buildings:
        p = building_params(b)
        rows, cols = load_grid(p.world).shape
        kind = f"generated `{p.world.generated.layout}`" if b.generated else "built-in"
        steps = max_steps(b)
        materials = p.world.wall_materials or "one per wall cell"
        seed = p.world.generated.seed if b.generated else "-"
        lines.append(f"| `{b.name}` | {kind} | {area_m2(p.world):.0f} m² | {rows} x {cols} | {materials} | "
                     f"{steps} / {steps / p.robot.control_hz:g} s | {seed} |")
    for b in buildings:  # the generated maps ('#' wall, '.' floor, 'o' furniture; north up, 1 cell = world.cell_size)
        if b.generated:
            lines += ["", f"`{b.name}`:", "", "```", *("".join(r) for r in load_grid(building_params(b).world)), "```"]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--dry-run", action="store_true", help="print the queue commands, run nothing")
    mode.add_argument("--run", action="store_true", help="queue the experiments, then start the queue's workers")
    mode.add_argument("--docs", action="store_true", help=f"rewrite the {MARKER} block of {DOC.relative_to(ROOT)}")
    ap.add_argument("--only", nargs="+", metavar="BUILDING", help="these buildings only (default: all)")
    ap.add_argument("--seeds", nargs="+", type=int, default=list(TRAINING_SEEDS), help="training seeds (train.seed)")
    ap.add_argument("--rungs", action="store_true", help=f"also the diagnostic rungs ({', '.join(RUNGS)}) of each")
    ap.add_argument("--jobs", type=int, default=2, help="queue workers started by --run")
    args = ap.parse_args(argv)
    chosen = [building(n) for n in args.only] if args.only else BUILDINGS
    if args.docs:
        replace_block(DOC, MARKER, definition_markdown(chosen))
        print(f"wrote the {MARKER} block of {DOC}")
        return 0
    rungs = [None, *RUNGS] if args.rungs else [None]
    commands = [queue_command(b, s, rung=r) for b in chosen for s in args.seeds for r in rungs]
    for cmd in commands:
        print(shlex.join(cmd))
        if args.run:
            subprocess.run(cmd, check=True, cwd=ROOT)
    if args.run:
        subprocess.run(["dvc", "queue", "start", "-j", str(args.jobs)], check=True, cwd=ROOT)
        print(f"queued {len(commands)} experiments; `dvc queue status` follows them, then "
              "`python scripts/buildings_table.py --docs` writes the table")
    return 0


if __name__ == "__main__":
    sys.exit(main())
