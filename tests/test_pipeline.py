"""The DVC pipeline end to end on a tiny params set, in a temporary git repository.

Covers: a full `dvc repro`, a no-op rerun, adding a shard reruns only that shard's collect
and encode (a kill in the middle of collect: test_params_gate.py), changing a train parameter
reruns train onward and nothing upstream, and a kill -9 during encode or train is followed by a
rerun whose outputs equal those of an uninterrupted run.
"""

from __future__ import annotations

import json
import shutil
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
import yaml

from tests.dvc_repo import env as _env, make_repo, ran_stages as _ran_stages, run
from tests.pipeline_params import tiny_params

KILL_WAIT_S = 300  # the most a kill test waits for its stage to start writing (a loaded 2-core CPU is slow)


def _run(repo: Path, *args: str) -> str:
    out = run(repo, *args)
    return out.stdout + out.stderr


@pytest.fixture(scope="module")
def repo(tmp_path_factory) -> Path:
    return make_repo(tmp_path_factory.mktemp("pipeline"), tiny_params())


def test_full_repro_then_noop(repo):
    log = _run(repo, "dvc", "repro")
    assert {"collect@s0", "encode@s0", "train", "evaluate"} <= _ran_stages(log)
    for metrics in ["collect", "goals", "train", "fqe", "eval"]:
        assert (repo / "metrics" / f"{metrics}.json").exists()
    assert (repo / "data/select/policy/model.safetensors").exists()
    assert _ran_stages(_run(repo, "dvc", "repro")) == set()


MAP_NAVIGATOR = """
import json, numpy as np
from minav_core.deploy import Navigator
nav = Navigator("robot_policy")
frames = np.random.default_rng(0).integers(0, 256, (3, 32, 32, 3), dtype=np.uint8)
steps = [nav.act(f, frames[0], odometry=None if i == 0 else (0.1, 0.0, 0.0)) for i, f in enumerate(frames)]
print(json.dumps({"mode": nav.runtime.mode, "encoder": nav.runtime.encoder.info["id"],
                  "commands": [c.tolist() for c, _ in steps]}))
"""


def test_the_shipped_artifact_runs_outside_the_repository(repo, tmp_path):
    """The pipeline's own artifact (map mode, the built-in random-cnn: rebuilt from its recorded
    seed and checked by its sha256) fetched into an empty folder runs there on a robot-side
    install with the map-mode extra (scipy), without params.yaml."""
    from tests._robot_side import robot_side

    config = json.loads((repo / "data/select/policy/config.json").read_text())
    assert {"robot", "camera", "fit"} <= set(config) and config["encoder"]["sha256"]
    assert not (repo / "data/select/policy/encoder").exists()  # a built-in has no files to carry
    shutil.copytree(repo / "data/select/policy", tmp_path / "robot_policy")
    out = robot_side(["-c", MAP_NAVIGATOR], cwd=tmp_path, allow=("scipy",))
    assert out.returncode == 0, out.stderr[-3000:]
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["mode"] == "map" and result["encoder"] == "random-cnn" and len(result["commands"]) == 3


def test_adding_a_shard_runs_only_that_shard(repo):
    params = yaml.safe_load((repo / "params.yaml").read_text())
    params["collect"]["shards"]["s1"] = {"seed": 1, "minutes": 0.5}
    (repo / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    ran = _ran_stages(_run(repo, "dvc", "repro"))
    assert "collect@s1" in ran and "encode@s1" in ran
    assert "collect@s0" not in ran and "encode@s0" not in ran


def _start(repo: Path, *args: str) -> subprocess.Popen:
    return subprocess.Popen(args, cwd=repo, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)


def _kill(proc: subprocess.Popen) -> None:
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()


def _lock_outs(repo: Path, stage: str) -> dict:
    """The md5 of each output of a stage, as dvc.lock records them."""
    lock = yaml.safe_load((repo / "dvc.lock").read_text())["stages"][stage]
    return {out["path"]: out["md5"] for out in lock["outs"]}


def _deterministic(metrics_file: Path) -> dict:
    """A metrics file without its wall-clock figures."""
    metrics = json.loads(metrics_file.read_text())
    return {k: v for k, v in metrics.items() if "seconds" not in k and "per_s" not in k}


def test_kill_during_encode_then_rerun_matches(repo):
    _run(repo, "dvc", "repro")
    reference = _lock_outs(repo, "encode@s0")
    proc = _start(repo, "dvc", "repro", "-f", "-s", "encode@s0")
    assert proc.stdout is not None
    for line in proc.stdout:  # kill once DVC has removed the old output and started the stage
        if line.startswith("Running stage 'encode@s0'"):
            time.sleep(0.5)
            break
    _kill(proc)
    assert not (repo / "data/emb/s0.zarr").exists(), "a killed encode left an embedding store in place"
    _run(repo, "dvc", "repro")
    assert _lock_outs(repo, "encode@s0") == reference


def test_kill_during_train_then_rerun_matches(repo):
    _run(repo, "dvc", "repro")  # whatever earlier tests left first, so the next run changes train params only
    params = yaml.safe_load((repo / "params.yaml").read_text())
    params["train"].update(steps=600, save_every=20, seed=1)  # long enough to be killed mid-run
    (repo / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    ran = _ran_stages(_run(repo, "dvc", "repro"))
    assert {"train", "fqe-select", "ship", "evaluate"} <= ran
    assert not any(name.split("@")[0] in {"collect", "encode", "filter-goals", "coverage"} for name in ran), ran
    reference = {"train": _deterministic(repo / "metrics/train.json"), "eval": _deterministic(repo / "metrics/eval.json"),
                 "outs": _lock_outs(repo, "train")}
    started = time.time()
    proc = _start(repo, "dvc", "repro", "-f", "-s", "train")
    first = repo / "data/train/checkpoints/step_000020"

    def written_by_this_run() -> bool:
        try:
            return first.stat().st_mtime >= started
        except FileNotFoundError:
            return False

    deadline = started + KILL_WAIT_S
    marker = repo / "data/train/checkpoints/complete.json"  # train removes the last run's before clearing its set
    while not (written_by_this_run() and not marker.exists()) and time.time() < deadline and proc.poll() is None:
        time.sleep(0.02)
    exited = proc.poll()
    _kill(proc)
    assert first.exists() and not (repo / "data/train/checkpoints/step_000600").exists(), (
        f"train was not killed mid-run ({time.time() - started:.0f} s, exit code before the kill {exited}):\n"
        + proc.stdout.read()[-3000:])
    select = run(repo, sys.executable, "-m", "stages.cli", "fqe-select", check=False)  # by hand, on the killed run's set
    assert select.returncode == 1 and "unfinished checkpoint set" in select.stderr, select.stderr
    _run(repo, "dvc", "repro")
    assert _deterministic(repo / "metrics/train.json") == reference["train"]
    assert _deterministic(repo / "metrics/eval.json") == reference["eval"]
    assert _lock_outs(repo, "train") == reference["outs"]


def test_image_mode_reruns_train_onward_and_ships_the_papers_policy(repo):
    """The default (train.mode map) ships its map; train.mode image, the paper's state, reruns the
    distance embedding and train onward and ships an artifact without one."""
    from safetensors.torch import load_file

    config = json.loads((repo / "data/select/policy/config.json").read_text())
    frames = json.loads((repo / "metrics/map.json").read_text())["mapped_frames"]  # the map's frames: its bank
    settings = {"top_k", "gate", "gain", "correction_temperature", "max_misses", "lookahead", "link",  # localizer, waypoints
                "goal_candidates", "goal_thumbnail_weight", "goal_average_radius", "goal_average_temperature",
                "thumbnail_size"}
    assert config["mode"] == "map" and config["has_map"] and set(config["localizer"]) == settings
    tensors = load_file(str(repo / "data/select/policy/model.safetensors"))
    assert tensors["map.poses"].shape == (frames, 3) and tensors["map.bank"].shape[0] == frames
    assert tensors["map.thumbs"].shape == (frames, 3 * config["localizer"]["thumbnail_size"] ** 2)
    errors = ["goal_map_error_m", "localization_error_median_m", "localization_error_max_m"]  # where a map policy fails
    episodes = pd.read_csv(repo / "plots/eval_episodes.csv")
    assert episodes.loc[episodes["policy"] == "policy", errors].notna().all().all()
    assert json.loads((repo / "metrics/eval.json").read_text())["goal_map_error_median_m"] >= 0
    params = yaml.safe_load((repo / "params.yaml").read_text())
    params["train"].update(mode="image", reward="similarity", steps=40)
    (repo / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    ran = _ran_stages(_run(repo, "dvc", "repro"))
    assert {"distance", "train", "fqe-select", "ship", "evaluate"} <= ran and "map" not in ran, ran
    assert not any(name.split("@")[0] in {"collect", "encode", "filter-goals"} for name in ran), ran
    config = json.loads((repo / "data/select/policy/config.json").read_text())
    assert config["mode"] == "image" and not config["has_map"]
    assert json.loads((repo / "metrics/eval.json").read_text())["episodes"] == params["evaluate"]["goals"]
