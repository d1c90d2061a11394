"""The generated tables of docs/: scripts/exp_table.py on `dvc exp show --json`'s layout, and the
marker-block rewrite the table scripts use."""

from __future__ import annotations

import json
import sys

import pytest

from tests.pipeline_params import ROOT

sys.path.insert(0, str(ROOT / "scripts"))
sys.path.insert(0, str(ROOT / "benchmarks"))
import exp_table  # noqa: E402
from machine import publish, replace_block  # noqa: E402


def _rev(rev: str, params: dict, eval_metrics: dict | None, name: str | None = None, weights: str | None = None) -> dict:
    metrics = {"metrics/collect.json": {"data": {"frames": 7200}}}
    metrics["metrics/eval.json"] = {"data": eval_metrics} if eval_metrics else {"error": {"type": "FileNotFoundError"}}
    deps = {"minav_core/assets/sim_encoder": {"hash": f"{weights}.dir", "nfiles": 3}} if weights else {}
    return {"rev": rev, "name": name, "error": None,
            "data": {"params": {"params.yaml": {"data": params}}, "metrics": metrics, "deps": deps}}


BASE = {"train": {"mode": "image", "steps": 10}, "collect": {"shards": [{"name": "s0", "seed": 0, "minutes": 30}]}}
EVAL = {"success_rate": 0.5, "stl": 0.25, "similarity_success_rate": 0.4, "random_success_rate": 0.04,
        "bc_success_rate": 0.02, "episodes": 200, "mean_shortest_m": 4.4}


def test_rows_name_what_each_experiment_changed():
    state = {**BASE, "train": {"mode": "state", "steps": 10}}
    budget = {**BASE, "collect": {"shards": [{"name": f"s{i}", "seed": i, "minutes": 30} for i in range(4)]}}
    commit = _rev("abc1234", BASE, None, name="main")
    commit["experiments"] = [{"name": "rung1", "revs": [_rev("e1", state, EVAL, name="rung1")]},
                             {"name": "2h", "revs": [_rev("e2", budget, {**EVAL, "success_rate": 0.6}, name="2h")]},
                             {"name": "failed", "revs": [{**_rev("e3", state, EVAL), "error": {"msg": "boom"}}]}]
    data = [_rev("workspace", BASE, EVAL), commit]
    rows = {r["experiment"]: r for r in exp_table.rows_from_exp_show(data)}
    assert set(rows) == {"workspace", "rung1", "2h"}  # the commit has no eval metrics, the failed run is left out
    assert rows["workspace"]["changed"] == "-"
    assert rows["rung1"]["changed"] == "train.mode=state" and rows["rung1"]["SR"] == "50.0%"
    assert rows["rung1"]["episodes"] == "200"
    assert rows["2h"]["changed"] == "collect.shards=4 shards, 2 h" and rows["2h"]["SR"] == "60.0%"
    table = exp_table.markdown(list(rows.values()))
    assert table.splitlines()[0].startswith("| experiment | changed | encoder | SR | STL")
    assert len(table.splitlines()) == 2 + 3


def test_ladder_places_world_rung_and_encoder_runs_and_leaves_ablations_out():
    base = {"world": {"name": "standard"}, "train": {"mode": "image", "reward": "similarity", "steps": 10},
            "encode": {"model": "minav_core/assets/sim_encoder", "feature": "cls"}}
    full = {**EVAL, "random_stl": 0.02, "bc_stl": 0.01, "random_episodes": 200, "bc_episodes": 200}

    def variant(**sections):
        return {k: {**v, **sections.get(k, {})} for k, v in base.items()}

    commit = _rev("abc1234", base, None, name="main")
    exps = [("rung1", variant(train={"mode": "state", "reward": "ground_truth"}), {**full, "success_rate": 0.7}),
            ("simple", variant(world={"name": "simple"}), {**full, "success_rate": 0.3}),
            ("cnn", {**variant(encode={"model": "random-cnn", "feature": "grid"}), "evaluate": {"goals": 10}},
             {**full, "success_rate": 0.01, "episodes": 50}),
            # the same encoder pooled differently: a row of its own
            ("grid4", variant(encode={"feature": "grid", "grid": 4}), {**full, "success_rate": 0.1}),
            ("steps", variant(train={"steps": 20}), {**full, "success_rate": 0.99}),  # an ablation: not a cell
            # baselines off changes only what is measured beside the method: still a cell
            ("rung2", {**variant(train={"reward": "ground_truth"}), "evaluate": {"baselines": False}},
             {**EVAL, "success_rate": 0.2})]
    commit["experiments"] = [{"name": n, "revs": [_rev(n, p, m, name=n)]} for n, p, m in exps]
    lines = exp_table.ladder_markdown([_rev("workspace", base, full), commit]).splitlines()
    assert lines[0] == "| | `simple` SR / STL | `standard` SR / STL |"
    assert [line.split(" | ")[0] for line in lines[2:8]] == [
        "| random policy", "| BC (behaviour cloning on sim_encoder cls)",
        "| 1: pose state + true reward (the learner alone)",
        "| 2: image (sim_encoder cls) + true reward",
        "| 3: image (sim_encoder cls) + similarity reward (the method)",
        "| 3: image (random-cnn grid) + similarity reward (the method)"]
    assert "| 3: image (sim_encoder grid4) + similarity reward (the method) | - | 10.0% / 25.0% (200) |" in lines
    assert lines[6].endswith("| 30.0% / 25.0% (200) | 50.0% / 25.0% (200) |")  # the workspace, not the 99% ablation
    assert lines[2].endswith("| 4.0% / 2.0% (200) | 4.0% / 2.0% (200) |")
    assert lines[7].endswith("| - | 1.0% / 25.0% (50) |")  # fewer episodes: the cell says how many
    assert lines[4].endswith("| 70.0% / 25.0% (200) |")
    assert lines[5].endswith("| - | 20.0% / 25.0% (200) |")
    alone = exp_table.ladder_markdown([_rev("workspace", base, full)]).splitlines()
    assert alone[-1] == "Every cell: 200 evaluation episodes." and alone[-3].endswith("| 50.0% / 25.0% |")


def test_replace_block_rewrites_between_markers_only(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("intro\n<!-- t:begin -->\nold\n<!-- t:end -->\noutro\n")
    replace_block(readme, "t", "| new |\n")
    assert readme.read_text() == "intro\n<!-- t:begin -->\n| new |\n<!-- t:end -->\noutro\n"
    with pytest.raises(SystemExit, match="markers"):
        replace_block(readme, "missing", "x")


def test_publish_writes_the_results_file_and_the_body_into_the_block(tmp_path):
    readme, out = tmp_path / "README.md", tmp_path / "results" / "t.md"
    readme.write_text("intro\n<!-- t:begin -->\nold\n<!-- t:end -->\n")
    publish(["# title", "", "| body |"], out, readme, "t")
    assert out.read_text() == "# title\n\n| body |"
    assert readme.read_text() == "intro\n<!-- t:begin -->\n| body |\n<!-- t:end -->\n"
    publish(["# title", "", "| other |"], out, None, "t")  # no README: only the file
    assert "| body |" in readme.read_text() and out.read_text().endswith("| other |")


def test_runs_on_other_encoder_weights_get_rows_of_their_own():
    base = {"world": {"name": "standard"}, "train": {"mode": "image", "reward": "similarity"},
            "encode": {"model": "minav_core/assets/sim_encoder", "feature": "cls"}}
    old = _rev("abc1234", base, None, name="old")
    old["experiments"] = [{"name": "simple", "revs": [_rev("e1", {**base, "world": {"name": "simple"}}, EVAL,
                                                           name="simple", weights="1111111aaa")]}]
    data = [_rev("workspace", base, {**EVAL, "success_rate": 0.2}, weights="2222222bbb"), old]
    rows = {r["experiment"]: r for r in exp_table.rows_from_exp_show(data)}
    assert rows["workspace"]["encoder"] == "sim_encoder cls 2222222" and rows["simple"]["encoder"] == "sim_encoder cls 1111111"
    lines = exp_table.ladder_markdown(data).splitlines()
    labels = [line.split(" | ")[0] for line in lines[2:]]
    assert "| 3: image (sim_encoder cls 2222222) + similarity reward (the method)" in labels
    assert "| 3: image (sim_encoder cls 1111111) + similarity reward (the method)" in labels
    assert "| BC (behaviour cloning on sim_encoder cls 1111111)" in labels


def test_n_step_trainer_runs_get_rows_of_their_own():
    base = {"world": {"name": "standard"}, "train": {"mode": "state", "reward": "ground_truth"},
            "encode": {"model": "random-cnn", "feature": "cls"}}
    old = _rev("abc1234", base, None, name="old")  # a commit before train.n_step: one-step targets
    old["experiments"] = [{"name": "r1", "revs": [_rev("e1", base, {**EVAL, "success_rate": 0.7}, name="r1")]}]
    new = _rev("def5678", {**base, "train": {**base["train"], "n_step": 4}}, None, name="new")
    new["experiments"] = [{"name": "r1n", "revs": [_rev("e2", {**base, "train": {**base["train"], "n_step": 4}},
                                                        {**EVAL, "success_rate": 0.8}, name="r1n")]}]
    lines = exp_table.ladder_markdown([new, old]).splitlines()
    cells = {line.split(" | ")[0]: line.split(" | ")[1] for line in lines[2:] if line.startswith("| 1")}
    assert cells["| 1: pose state + true reward (the learner alone, 4-step TD)"].startswith("80.0%")
    assert cells["| 1: pose state + true reward (the learner alone)"].startswith("70.0%")


def test_stl_against_the_earlier_reference_path_is_marked_and_explained():
    """Runs evaluated before T* became the robot's geodesic (no mean_shortest_m in eval.json)
    keep their numbers, but their STL is marked in both tables and a note says why."""
    base = {"world": {"name": "standard"}, "train": {"mode": "state", "reward": "ground_truth"},
            "encode": {"model": "random-cnn", "feature": "cls"}}
    old_eval = {k: v for k, v in EVAL.items() if k != "mean_shortest_m"}
    commit = _rev("abc1234", base, None, name="main")
    commit["experiments"] = [{"name": "new", "revs": [_rev("e1", variant_world(base, "simple"), EVAL, name="new")]},
                             {"name": "old", "revs": [_rev("e2", base, old_eval, name="old")]}]
    rows = {r["experiment"]: r for r in exp_table.rows_from_exp_show([commit])}
    assert rows["new"]["STL"] == "25.0%" and rows["old"]["STL"] == "25.0%" + exp_table.OLD_REFERENCE
    assert exp_table.OLD_REFERENCE_NOTE in exp_table.markdown(list(rows.values()))
    ladder = exp_table.ladder_markdown([commit])
    assert "50.0% / 25.0% |" in ladder and "50.0% / 25.0%" + exp_table.OLD_REFERENCE in ladder
    assert exp_table.OLD_REFERENCE_NOTE in ladder
    assert exp_table.OLD_REFERENCE_NOTE not in exp_table.markdown([rows["new"]])


def variant_world(params: dict, world: str) -> dict:
    return {**params, "world": {"name": world}}


def test_a_named_block_takes_the_table_and_leaves_the_ladder(tmp_path, monkeypatch):
    commit = _rev("abc1234", BASE, None, name="main")
    commit["experiments"] = [{"name": "wide", "revs": [_rev("e1", {**BASE, "train": {"mode": "image", "steps": 20}},
                                                            EVAL, name="wide")]},
                             {"name": "maze", "revs": [_rev("e2", variant_world(BASE, "medium"), EVAL, name="maze")]}]
    (tmp_path / "exps.json").write_text(json.dumps([commit]))
    blocks = "\n".join(f"<!-- {m}:begin -->\nold {m}\n<!-- {m}:end -->" for m in ("exp-table", "ladder", "day")) + "\n"
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "experiments.md").write_text(blocks)
    (tmp_path / "README.md").write_text(blocks)  # the README is no longer written
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", ["exp_table.py", "--json", "exps.json", "--docs", "--block", "day"])
    exp_table.main()
    doc = (tmp_path / "docs" / "experiments.md").read_text()
    assert "old exp-table" in doc and "old ladder" in doc and "old day" not in doc
    assert "| wide | train.steps=20 |" in doc
    assert (tmp_path / "README.md").read_text() == blocks
    monkeypatch.setattr(sys, "argv", ["exp_table.py", "--json", "exps.json", "--docs", "--block", "day",
                                      "--ladder-block", "day-ladder"])
    with pytest.raises(SystemExit, match="day-ladder"):  # a ladder block the file lacks is named
        exp_table.main()
    (tmp_path / "docs" / "experiments.md").write_text(doc + "<!-- day-ladder:begin -->\nold\n<!-- day-ladder:end -->\n")
    exp_table.main()
    doc = (tmp_path / "docs" / "experiments.md").read_text()
    assert "old ladder" in doc and "| 50.0% / 25.0% |" in doc.split("day-ladder:begin")[1]  # the maze run's cell
    # --out names another file; the default blocks (exp-table and ladder) are rewritten together
    (tmp_path / "other.md").write_text(blocks)
    monkeypatch.setattr(sys, "argv", ["exp_table.py", "--json", "exps.json", "--docs", "--out", "other.md"])
    exp_table.main()
    other = (tmp_path / "other.md").read_text()
    assert "old exp-table" not in other and "old ladder" not in other and "old day" in other


def test_a_path_outside_the_repository_shows_as_its_last_part():
    base = {"world": {"name": "standard"}, "encode": {"model": "minav_core/assets/sim_encoder"}}
    copy = {**base, "encode": {"model": "/some/machine/sim_encoder_v2"}}
    commit = _rev("abc1234", base, None, name="main")
    commit["experiments"] = [{"name": "copy", "revs": [_rev("e1", copy, EVAL, name="copy")]}]
    rows = {r["experiment"]: r for r in exp_table.rows_from_exp_show([commit])}
    assert rows["copy"]["changed"] == "encode.model=…/sim_encoder_v2"


def test_seed_pairs_pairs_arms_seed_by_seed_and_refuses_a_seed_run_twice():
    import seed_pairs

    def run(name, history, seed, sr):
        params = {**BASE, "train": {"mode": "image", "steps": 10, "history": history, "seed": seed}}
        return {"name": name, "revs": [_rev(name, params, {**EVAL, "success_rate": sr, "stl": sr / 2}, name=name)]}

    commit = _rev("abc1234", BASE, None, name="main")
    commit["experiments"] = [run("h4-s1", 4, 1, 0.20), run("h4-s2", 4, 2, 0.30),
                             run("h8-s1", 8, 1, 0.25), run("h8-s2", 8, 2, 0.45), run("h8-s3", 8, 3, 0.9)]
    table = seed_pairs.arms([commit], ["train.history"])
    assert list(table) == [(4,), (8,)] and sorted(table[(8,)]) == [1, 2, 3]
    text = seed_pairs.markdown(table, ["train.history"])
    h4, h8 = text.splitlines()[2:]
    assert "| 4 | 2 | 25.0% (7.1%) | 12.5% (3.5%) |" in h4 and h4.endswith("| - |")
    # paired over seeds 1 and 2 only: differences +5 and +15 points, mean +10, SE 5
    assert h8.endswith("| +10.0% (5.0%, +2.0, 2) |") and "3: 90.0%" in h8
    commit["experiments"].append(run("h8-s2-again", 8, 2, 0.1))
    with pytest.raises(SystemExit, match="'h8-s2' and 'h8-s2-again'.*--only"):
        seed_pairs.arms([commit], ["train.history"])
    assert sorted(seed_pairs.arms([commit], ["train.history"], only="^h8-s2-again$")[(8,)]) == [2]


def test_map_mode_runs_make_rung_4_with_their_own_baselines():
    params = {"world": {"name": "standard"}, "train": {"mode": "map", "reward": "map", "n_step": 4},
              "encode": {"model": "minav_core/assets/sim_encoder", "feature": "cls"}}
    lines = exp_table.ladder_markdown([_rev("workspace", params, {**EVAL, "bc_stl": 0.01, "random_stl": 0.02})]).splitlines()
    cells = {line.split(" | ")[0]: line.split(" | ")[1] for line in lines[2:] if line.startswith("| ")}
    assert cells["| 4: map poses (odometry + loop closures on sim_encoder cls) + map reward, localized at run time, "
                 "4-step TD"].startswith("50.0%")
    assert cells["| BC (behaviour cloning on the map poses)"].startswith("2.0%")
    assert cells["| random policy"].startswith("4.0%")
    params["map"] = {"lookahead": 1.5}
    assert exp_table.rung_of(exp_table.flatten(params)).endswith("4-step TD, waypoints 1.5 m along the map's paths")
    params["train"] |= {"choice_tie_steps": 1.0, "choice_tie_break": "auto"}
    assert exp_table.rung_of(exp_table.flatten(params)).endswith(
        "1.5 m along the map's paths, the choice's ties within 1 step toward the goal")
    params["train"] |= {"choice_tie_steps": 0.5, "choice_tie_break": "forward"}
    assert exp_table.rung_of(exp_table.flatten(params)).endswith("the choice's ties within 0.5 steps forward")


def test_shards_in_either_form_read_as_count_and_hours():
    mapping = {f"s{i}": {"seed": i, "minutes": 30} for i in range(4)}  # params.yaml's form: collect@s0 ...
    listed = [{"name": k, **v} for k, v in mapping.items()]
    assert exp_table._short(mapping) == exp_table._short(listed) == "4 shards, 2 h"
    assert exp_table._short({}) == "{}"
