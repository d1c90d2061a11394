"""The benchmark of buildings: generated worlds (sim/layouts.py, world.name generated), the
benchmark's definition and queue (benchmarks/buildings.py), and its table
(scripts/buildings_table.py) on `dvc exp show --json`'s layout."""

from __future__ import annotations

import copy
import json
import math
import re
import shlex
import sys

import numpy as np
import pytest
import yaml
from scipy import ndimage

from minav_core.config import CameraConfig, ParamsError, RobotConfig, WorldConfig, load_params
from minav_core.pretrain.worlds import (BENCHMARK_SEEDS, HELDOUT_SEEDS, PIPELINE_SEEDS, PRETRAIN_SEEDS, SeedRangeError,
                                        check_seed_disjoint, procedural_map)
from minav_core.sim.layouts import floor_area
from minav_core.sim.maps import FREE, OBSTACLE, WALL, load_grid
from tests.pipeline_params import ROOT

sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT / "scripts"))
import buildings  # noqa: E402
import buildings_table  # noqa: E402

GENERATED = [b for b in buildings.BUILDINGS if b.generated]


def _world(b: buildings.Building) -> WorldConfig:
    return buildings.building_params(b).world


# ---------------------------------------------------------------- the generated buildings
def test_benchmark_seeds_are_a_range_of_their_own():
    ranges = [PIPELINE_SEEDS, PRETRAIN_SEEDS, HELDOUT_SEEDS, BENCHMARK_SEEDS]
    for a, b in zip(ranges, ranges[1:]):
        assert a.stop <= b.start
    check_seed_disjoint([_world(b).generated.seed for b in GENERATED], BENCHMARK_SEEDS, "buildings")
    with pytest.raises(SeedRangeError, match=r"buildings: seed 1000000 lies outside \[3000000, 4000000\)"):
        check_seed_disjoint([3_000_001, PRETRAIN_SEEDS.start], BENCHMARK_SEEDS, "buildings")


def test_the_benchmark_has_the_built_in_worlds_and_eight_generated_buildings_of_every_kind():
    assert [b.name for b in buildings.BUILDINGS if not b.generated] == ["simple", "standard", "complex"]
    assert len(GENERATED) >= 8 and len({b.name for b in buildings.BUILDINGS}) == len(buildings.BUILDINGS)
    worlds = [_world(b) for b in GENERATED]
    assert {w.generated.layout for w in worlds} == {"building", "rooms", "maze", "hall"}
    areas = [buildings.area_m2(w) for w in worlds]
    assert min(areas) < 80 and max(areas) > 200  # a spread of sizes
    assert all(w.wall_materials > 0 and w.wall_faces == "shared" for w in worlds)  # look-alike walls, faces as shipped
    assert all(w.texture_seed == w.generated.seed for w in worlds)
    assert len({w.generated.seed for w in worlds}) == len(worlds)


@pytest.mark.parametrize("b", GENERATED, ids=lambda b: b.name)
def test_a_generated_building_is_connected_sized_and_the_same_from_the_same_params(b):
    world = _world(b)
    grid = load_grid(world)
    assert np.array_equal(grid, load_grid(WorldConfig.model_validate(world.model_dump())))  # from params alone
    assert 60 <= buildings.area_m2(world) <= 250
    assert abs(buildings.area_m2(world) - world.generated.area_m2) <= 0.1 * world.generated.area_m2
    assert ndimage.label(grid == FREE)[1] == 1  # one floor (4-connected: a 1 m cell passes the robot)
    assert (grid[0] == WALL).all() and (grid[-1] == WALL).all() and (grid[:, 0] == WALL).all() and (grid[:, -1] == WALL).all()
    assert procedural_map(world.generated.seed)[1] != ["".join(r) for r in grid]  # not a pretraining map (other seeds anyway)


def test_the_office_layout_has_rooms_doors_a_corridor_a_hall_and_furniture():
    halls = 0
    for b in [b for b in GENERATED if _world(b).generated.layout == "building"]:
        grid = load_grid(_world(b))
        rooms = ndimage.label(grid != WALL)[1]
        # cut every doorway (a free cell between two walls, on a line): the floor falls into rooms
        padded = np.pad(grid, 1, constant_values=WALL)
        ns = (padded[:-2, 1:-1] == WALL) & (padded[2:, 1:-1] == WALL)
        ew = (padded[1:-1, :-2] == WALL) & (padded[1:-1, 2:] == WALL)
        narrow = (grid == FREE) & (ns ^ ew)
        apart = ndimage.label((grid != WALL) & ~narrow)[1]
        assert rooms == 1 and apart >= 4, b.name
        assert (grid == OBSTACLE).any(), b.name
        halls += ndimage.binary_erosion(grid != WALL, np.ones((3, 3))).sum() >= 6  # floor 3 cells across, >= 8 cells long
    assert halls >= 3


def test_other_seeds_make_other_buildings():
    worlds = [WorldConfig(name="generated", generated={"seed": s, "area_m2": 100}) for s in (3_000_100, 3_000_101)]
    assert not np.array_equal(load_grid(worlds[0]), load_grid(worlds[1]))


def test_look_alike_walls_draw_from_a_few_materials():
    world = _world(buildings.building("office65"))
    from minav_core.sim.world import World

    xml = World.from_config(world).mjcf(RobotConfig(), CameraConfig())
    used = re.findall(r'<geom name="wall_\d+_\d+" [^>]*material="([^"]+)"', xml)
    assert len(used) > 20 and set(used) <= {f"wallmat_{k}" for k in range(world.wall_materials)}
    own = World.from_config(world.model_copy(update={"wall_materials": 0})).mjcf(RobotConfig(), CameraConfig())
    assert len(set(re.findall(r'<geom name="wall_\d+_\d+" [^>]*material="([^"]+)"', own))) == len(used)  # one each


def test_a_generated_building_renders():
    from minav_core.sim.robot import SimBatch
    from minav_core.sim.world import World

    world = World.from_config(_world(buildings.building("office65")))
    camera = CameraConfig(width=32, height=32)
    pose = world.sample_free_poses(np.random.default_rng(0), 1, clearance=0.3)
    with SimBatch(world, RobotConfig(), camera, n=1) as sim:
        frame = sim.render_at(pose)[0]
    assert frame.shape == (32, 32, 3) and frame.std() > 5  # walls and floor, not one flat colour


@pytest.mark.parametrize("mutate, key", [
    (lambda w: w.update(name="generated", generated={"layout": "castle"}), "world.generated.layout"),
    (lambda w: w.update(name="generated", generated={"area_m2": 5}), "world.generated.area_m2"),
    (lambda w: w.update(name="generated", generated={"sed": 1}), "world.generated.sed"),
    (lambda w: w.update(wall_materials=-1), "world.wall_materials"),
])
def test_bad_generated_params_name_the_key(tmp_path, mutate, key):
    raw = yaml.safe_load((ROOT / "params.yaml").read_text())
    mutate(raw["world"])
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(ParamsError) as info:
        load_params(path)
    assert key in str(info.value) and "\n" not in str(info.value)


# ---------------------------------------------------------------- the benchmark's definition and queue
def test_time_limits_are_the_papers_and_twice_the_longest_held_out_task_at_full_speed():
    from minav_core.evaluate import make_tasks
    from minav_core.sim.world import World

    assert [buildings.max_steps(buildings.building(n)) for n in ("simple", "standard", "complex")] == [40, 60, 80]
    b = buildings.building("office65")
    p = buildings.building_params(b)
    longest = make_tasks(World.from_config(p.world), p, p.evaluate.heldout_seed).shortest.max()
    seconds = buildings.max_steps(b) / p.robot.control_hz
    assert 2 * longest / p.robot.vx_max <= seconds < 2 * longest / p.robot.vx_max + 1 / p.robot.control_hz


def test_dry_run_prints_one_queue_command_per_building_and_seed_that_sets_the_building(capsys):
    assert buildings.main(["--dry-run", "--only", "complex", "office65", "--seeds", "0", "2"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 4
    for line, (name, seed) in zip(lines, [("complex", 0), ("complex", 2), ("office65", 0), ("office65", 2)]):
        cmd = shlex.split(line)
        assert cmd[:6] == ["dvc", "exp", "run", "--queue", "-n", f"bldg-{name}-seed{seed}"]
        assert buildings.EXP_NAME.match(cmd[5])
        sets = dict(a.split("=", 1) for a in cmd[7::2])
        assert cmd[6::2] == ["-S"] * len(sets)
        assert sets["train.seed"] == str(seed)
        assert sets["evaluate.max_steps"] == str(buildings.max_steps(buildings.building(name)))
        applied = buildings.building_params(buildings.Building("x"), **{k: yaml.safe_load(v) for k, v in sets.items()})
        assert applied.world == _world(buildings.building(name))  # the -S keys make exactly that building


def test_rungs_add_a_diagnostic_run_beside_each_default_run(capsys):
    assert buildings.main(["--dry-run", "--only", "standard", "--seeds", "1", "--rungs"]) == 0
    default, rung = (shlex.split(line) for line in capsys.readouterr().out.splitlines())
    assert default[5] == "bldg-standard-seed1" and rung[5] == "bldg-standard-seed1-truepose"
    assert rung[:len(default)] == [*default[:5], rung[5], *default[6:]]  # the same run, then the rung's keys
    assert rung[len(default):] == ["-S", "train.mode=state", "-S", "train.reward=ground_truth"]
    assert buildings.EXP_NAME.match(rung[5])["rung"] == "truepose"


def test_an_unknown_building_stops_with_one_line():
    with pytest.raises(SystemExit, match=r"no building 'office' \(expected one of simple, standard, complex"):
        buildings.main(["--dry-run", "--only", "office"])


# ---------------------------------------------------------------- the table
# The layout is DVC 3.67.1's own: a real `dvc exp show --json` of this project
# (benchmarks/results/exp_show_2026-12-22-s38.json) gives the commit and experiment entries,
# copied whole; only their names, world / train.seed params and metric values are set here.
REAL = ROOT / "benchmarks/results/exp_show_2026-12-22-s38.json"


def _exp_show(runs: dict[str, dict | None]) -> list[dict]:
    """[workspace, commit with one experiment per run]: run name -> eval.json values (None: failed)."""
    real = json.loads(REAL.read_text())
    commit = copy.deepcopy(next(c for c in real if c.get("experiments")))
    template = commit["experiments"][0]
    commit["experiments"] = []
    for name, values in runs.items():
        exp = copy.deepcopy(template)
        exp["name"] = exp["revs"][0]["name"] = name
        rev = exp["revs"][0]
        match = buildings.EXP_NAME.match(name)
        if match:
            params = rev["data"]["params"]["params.yaml"]["data"]
            params["world"] = _world(buildings.building(match["building"])).model_dump()
            params["train"]["seed"] = int(match["seed"])
            for key, value in buildings.RUNGS.get(match["rung"], {}).items():
                params["train"][key.removeprefix("train.")] = value
        metrics = rev["data"]["metrics"]
        if values is None:
            rev["error"] = {"msg": "Experiment run failed", "type": ""}
            metrics["metrics/eval.json"] = {"error": {"type": "FileNotFoundError", "msg": "no metrics/eval.json"}}
        else:
            metrics["metrics/eval.json"]["data"].update({k: v for k, v in values.items() if k != "map"})
            metrics["metrics/map.json"]["data"]["map_error_median_m"] = values.get("map", 0.2)
        commit["experiments"].append(exp)
    return [copy.deepcopy(real[0]), commit]


def _run(sr: float, stl: float, **more) -> dict:
    return {"success_rate": sr, "stl": stl, "false_stop_rate": 0.1, "random_success_rate": 0.0, "bc_success_rate": 0.01,
            "episodes": 200, "limit_steps": 60, **more}


def test_records_carry_every_field_per_building_and_seed():
    runs = {f"bldg-office65-seed{k}": _run(0.5 + 0.1 * k, 0.4, map=0.3 + k, limit_steps=132) for k in range(3)}
    runs |= {"bldg-complex-seed0": _run(0.2, 0.1), "bldg-maze80-seed1": None, "s38-other-run": _run(0.9, 0.9),
             "bldg-office65-seed1-truepose": _run(0.75, 0.5)}
    recs, missing = buildings_table.records(_exp_show(runs))
    assert missing == ["bldg-maze80-seed1"]
    assert [(r["building"], r["training_seed"]) for r in recs] == [("complex", 0), ("office65", 0), ("office65", 1),
                                                                    ("office65", 2)]  # the benchmark's order
    required = {"building", "area_m2", "generated", "success_rate", "stl", "false_stop_rate", "map_error_median_m",
                "random_success_rate", "bc_success_rate", "max_steps", "episodes", "training_seed", "commit"}
    assert all(required <= set(r) for r in recs)
    office = recs[2]
    assert office["generated"] is True and recs[0]["generated"] is False
    assert office["area_m2"] == pytest.approx(buildings.area_m2(_world(buildings.building("office65"))))
    assert office["success_rate"] == 0.6 and office["map_error_median_m"] == 1.3 and office["max_steps"] == 132
    assert recs[0]["area_m2"] == 202 and re.fullmatch(r"[0-9a-f]{40}", office["commit"])
    assert office["truepose_success_rate"] == 0.75 and recs[1]["truepose_success_rate"] is None  # its rung-1 run


def test_the_table_gives_means_over_seeds_and_says_by_how_much_targets_are_missed():
    runs = {f"bldg-office65-seed{k}": _run(sr, 0.4) for k, sr in enumerate((0.5, 0.6, 0.7))}
    runs |= {f"bldg-complex-seed{k}": _run(0.65, stl) for k, stl in enumerate((0.4, 0.45, 0.5))}
    runs |= {f"bldg-standard-seed{k}": _run(0.9, 0.6) for k in range(3)}
    runs |= {f"bldg-simple-seed{k}": _run(0.8, 0.6) for k in range(3)}
    runs |= {"bldg-office100-seed0": _run(0.9, 0.8)}
    table = buildings_table.markdown(buildings_table.records(_exp_show(runs))[0])
    rows = {line.split(" | ")[0].strip("| `"): line.split(" | ") for line in table.splitlines() if line.startswith("| `")}
    assert set(rows) == {b.name for b in buildings.BUILDINGS}
    assert rows["office65"][5] == "60.0%" and rows["office65"][-1].startswith("met")  # mean 60% meets SR >= 60%
    assert rows["complex"][-1].startswith("missed: STL by 3.0 points")  # SR 65% met, STL 45% < 48%
    assert rows["simple"][-1].startswith("missed: SR 10.0 points below standard")
    assert rows["office100"][-1].startswith("not judged") and rows["hall160"][4] == "not run"
    assert "60.0% over 1 generated buildings" in table


def test_main_writes_the_records_and_the_block(tmp_path):
    exps = tmp_path / "exps.json"
    exps.write_text(json.dumps(_exp_show({"bldg-standard-seed1": _run(0.3, 0.2)})))
    doc = tmp_path / "buildings.md"
    doc.write_text("# b\n<!-- buildings-table:begin -->\nold\n<!-- buildings-table:end -->\ntail\n")
    out = tmp_path / "results/buildings.json"
    assert buildings_table.main(["--json", str(exps), "--docs", "--results", str(out), "--doc", str(doc)]) == 0
    recs = json.loads(out.read_text())
    assert len(recs) == 1 and recs[0]["building"] == "standard" and recs[0]["stl"] == 0.2
    assert "\nold\n" not in doc.read_text() and "| `standard` | 64 m² | no | 60 steps | 1 | 30.0%" in doc.read_text()


def test_a_run_whose_params_disagree_with_its_name_stops_with_one_line(tmp_path):
    data = _exp_show({"bldg-standard-seed1": _run(0.3, 0.2), "bldg-standard-seed0-truepose": _run(0.3, 0.2)})
    train = [e["revs"][0]["data"]["params"]["params.yaml"]["data"]["train"] for e in data[1]["experiments"]]
    exps = tmp_path / "exps.json"
    train[0]["seed"] = 5
    exps.write_text(json.dumps(data))
    with pytest.raises(SystemExit, match=r"^error: experiment bldg-standard-seed1: train.seed is 5, expected 1 from its name$"):
        buildings_table.main(["--json", str(exps)])
    train[0]["seed"], train[1]["mode"] = 1, "map"
    exps.write_text(json.dumps(data))
    with pytest.raises(SystemExit, match=r"bldg-standard-seed0-truepose: train.mode is map, expected state for rung truepose$"):
        buildings_table.main(["--json", str(exps)])
    exps.write_text("{not json")
    with pytest.raises(SystemExit, match="exps.json: not JSON"):
        buildings_table.main(["--json", str(exps)])


def test_floor_area_counts_floor_and_furniture_not_walls():
    assert floor_area(["####", "#.o#", "####"], 1.5) == pytest.approx(2 * 2.25)
    assert math.isclose(buildings.area_m2(WorldConfig(name="complex")), 202)
