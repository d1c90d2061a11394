"""The generated README tables: scripts/exp_table.py on `dvc exp show --json`'s layout, and the
marker-block rewrite both table scripts use."""

from __future__ import annotations

import sys

import pytest

from tests.pipeline_params import ROOT

sys.path.insert(0, str(ROOT / "scripts"))
sys.path.insert(0, str(ROOT / "benchmarks"))
import exp_table  # noqa: E402
from machine import replace_block  # noqa: E402


def _rev(rev: str, params: dict, eval_metrics: dict | None, name: str | None = None) -> dict:
    metrics = {"metrics/collect.json": {"data": {"frames": 7200}}}
    metrics["metrics/eval.json"] = {"data": eval_metrics} if eval_metrics else {"error": {"type": "FileNotFoundError"}}
    return {"rev": rev, "name": name, "error": None,
            "data": {"params": {"params.yaml": {"data": params}}, "metrics": metrics}}


BASE = {"train": {"mode": "image", "steps": 10}, "collect": {"shards": [{"name": "s0", "seed": 0, "minutes": 30}]}}
EVAL = {"success_rate": 0.5, "stl": 0.25, "similarity_success_rate": 0.4, "random_success_rate": 0.04,
        "bc_success_rate": 0.02, "episodes": 200}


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
    assert rows["rung1"]["changed"] == "train.mode=state" and rows["rung1"]["SR"] == "50%"
    assert rows["rung1"]["episodes"] == "200"
    assert rows["2h"]["changed"] == "collect.shards=4 shards, 2 h" and rows["2h"]["SR"] == "60%"
    table = exp_table.markdown(list(rows.values()))
    assert table.splitlines()[0].startswith("| experiment | changed | SR | STL")
    assert len(table.splitlines()) == 2 + 3


def test_replace_block_rewrites_between_markers_only(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("intro\n<!-- t:begin -->\nold\n<!-- t:end -->\noutro\n")
    replace_block(readme, "t", "| new |\n")
    assert readme.read_text() == "intro\n<!-- t:begin -->\n| new |\n<!-- t:end -->\noutro\n"
    with pytest.raises(SystemExit, match="markers"):
        replace_block(readme, "missing", "x")
