"""The robot profile (profiles/robot.yaml) as README "Real robot" step 2 runs it: `minav profile`
writes it into params.yaml, DVC names the stages after their shards, coverage scores the imported
shards on their own odometry, and evaluate says in one line why it does not run the simulator."""

import json
import shutil

import numpy as np
import pytest
import yaml

from minav_core.config import ParamsError, load_params
from minav_core.params_profile import apply_profile
from tests.dvc_repo import make_repo, ran_stages, run
from tests.pipeline_params import ROOT, tiny_params

PROFILE = ROOT / "profiles/robot.yaml"


def test_the_profile_empties_the_simulated_shards_and_keeps_params_comments(tmp_path):
    params = tmp_path / "params.yaml"
    shutil.copy(ROOT / "params.yaml", params)
    p = apply_profile(PROFILE, params)
    assert p.collect.shards == [] and [s.name for s in p.ingest.shards] == ["lab0"]
    assert p.robot.vy_max == 0.0 and p.fqe.measure_sr is False and p.train.mode == "map"
    text = params.read_text()
    assert "# m/s at a_x = 1 (a_x = -1 is standstill)" in text and "revision: null" in text  # the rest as it was
    assert load_params(params) == p


def test_a_profile_that_does_not_validate_writes_nothing(tmp_path):
    params = tmp_path / "params.yaml"
    shutil.copy(ROOT / "params.yaml", params)
    bad = tmp_path / "bad.yaml"
    bad.write_text("robot:\n  vx_max: -1\n")
    with pytest.raises(ParamsError) as info:
        apply_profile(bad, params)
    assert str(info.value).startswith(f"{bad}: robot.vx_max: Input should be greater than 0 (after writing")
    assert params.read_text() == (ROOT / "params.yaml").read_text()
    bad.write_text("- collect\n")
    with pytest.raises(ParamsError, match="expected a mapping of params.yaml sections, got list"):
        apply_profile(bad, params)


def _lab_log(root):
    """A frames folder with commands and odometry: 20 s of a curving drive."""
    from tests.test_import_odometry import _write_odometry_csv
    from tests.test_importers import _write_folder

    frame_s, cmd_s = np.arange(0, 20.0, 0.25), np.arange(0, 20.0, 0.5)
    rng = np.random.default_rng(0)
    vel = np.column_stack([rng.uniform(0.05, 0.3, len(cmd_s)), np.zeros(len(cmd_s)), rng.uniform(-1, 1, len(cmd_s))])
    _write_folder(root, frame_s, cmd_s, vel)
    _write_odometry_csv(root, np.arange(0, 20.2, 0.05), origin=0.0)


def _robot_params(**ingest):
    raw = tiny_params()
    profile = yaml.safe_load(PROFILE.read_text())
    raw["collect"]["shards"] = profile["collect"]["shards"]
    raw["robot"].update(profile["robot"])
    raw["ingest"].update(shards={"lab0": {"source": "logs/lab0"}}, min_episode_steps=4, **ingest)
    raw["fqe"].update(profile["fqe"])
    return raw


def test_dvc_names_the_stages_after_their_shards_and_coverage_scores_the_imported_one(tmp_path):
    pytest.importorskip("rosbags")
    (tmp_path / "repo").mkdir()
    repo = make_repo(tmp_path / "repo", _robot_params())
    _lab_log(repo / "logs/lab0")
    stages = run(repo, "dvc", "stage", "list", "--name-only").stdout.split()
    assert {"ingest@lab0", "encode-real@lab0", "coverage"} <= set(stages)
    assert not [s for s in stages if s.startswith(("collect@", "encode@"))]
    log = run(repo, "dvc", "repro", "coverage").stdout
    assert ran_stages(log) == {"check-params", "ingest@lab0", "coverage"}
    metrics = json.loads((repo / "metrics/collect.json").read_text())
    lab = metrics["imported"]["lab0"]
    assert metrics["frames"] == lab["frames"] == 40 and lab["state"] == "odometry"
    for key in ("state_entropy", "action_entropy", "state_action_entropy"):
        assert 0.0 < lab[key] <= 1.0
    assert "state_entropy" not in metrics  # no simulated shard: nothing of ground truth to pool
    assert (repo / "plots/collect_trajectories.png").read_bytes()[:4] == b"\x89PNG"


def test_evaluate_without_simulated_shards_says_why_in_one_line(tmp_path, monkeypatch, capsys):
    from stages import evaluate

    (tmp_path / "params.yaml").write_text(yaml.safe_dump(_robot_params()))
    monkeypatch.chdir(tmp_path)
    evaluate.main(tmp_path / "params.yaml")
    out = capsys.readouterr().out
    assert out.count("\n") == 1 and out.startswith("evaluate: no simulator evaluation: collect.shards is empty")
    assert "lab0" in out and "minav navigate --robot ros2" in out
    assert json.loads((tmp_path / "metrics/eval.json").read_text())["skipped"] == out.removeprefix("evaluate: ").strip()
    assert (tmp_path / "plots/eval_episodes.csv").read_text().startswith("skipped\n")
    assert (tmp_path / "plots/eval_trajectories.png").read_bytes()[:4] == b"\x89PNG"
