"""`dvc repro` on a small temporary repository: params are checked before DVC touches outputs.

A typo in any section of params.yaml (a key no stage tracks included) stops `dvc repro` with
one line naming the key, and no stage output changes; a failed re-import keeps the previous
shard; the venv's `dvc` runs without the venv on PATH; a stage dies with the killed `dvc repro`
that started it, and the temporaries it leaves are ignored by DVC and removed by the next run.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.dvc_repo import alive_in_group, env, make_repo, ran_stages, run, write_params
from tests.pipeline_params import tiny_params

VENV_DVC = Path(sys.executable).parent / "dvc"
BARE_PATH = "/usr/bin:/bin"  # no venv on it: stage commands must still find the dvc's interpreter


def _tree_digest(root: Path) -> dict[str, str]:
    """sha256 of every file under root (relative path -> digest)."""
    return {p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def _state(repo: Path) -> dict:
    return {"data": _tree_digest(repo / "data"), "lock": (repo / "dvc.lock").read_text()}


@pytest.fixture(scope="module")
def repo(tmp_path_factory) -> Path:
    """Collected and encoded once, by the venv's dvc with the venv off PATH."""
    repo = make_repo(tmp_path_factory.mktemp("gate"), tiny_params())
    log = run(repo, str(VENV_DVC), "repro", "encode@s0", PATH=BARE_PATH)
    assert {"check-params", "collect@s0", "encode@s0"} <= ran_stages(log.stdout)
    return repo


TYPOS = [  # (section, typo key): every section of params.yaml; some keys no stage tracks one by one
    ("world", "nmae"), ("camera", "widht"), ("robot", "vx_mx"), ("collect", "budjet_minutes"),
    ("encode", "batch_sise"), ("filter_goals", "ssd_quantil"), ("distance", "stpes"), ("map", "iterationz"),
    ("train", "stpes"), ("fqe", "membres"), ("evaluate", "goalz"), ("ingest", "image_topik"), ("ros2", "node"),
]


@pytest.mark.parametrize("section, key", TYPOS)
def test_a_typo_in_any_section_stops_repro_and_changes_nothing(repo, section, key):
    before = _state(repo)
    params = tiny_params()
    params[section][key] = 3
    write_params(repo, params)
    try:
        out = run(repo, "dvc", "repro", check=False)
    finally:
        write_params(repo, tiny_params())
    assert out.returncode != 0, f"dvc repro accepted {section}.{key}:\n{out.stdout[-2000:]}"
    assert ran_stages(out.stdout) == {"check-params"}, out.stdout
    errors = [line for line in out.stderr.splitlines() if line.startswith("error: ")]
    assert errors == [f"error: params.yaml: {section}.{key}: unknown key (typo?)"], out.stderr
    assert _state(repo) == before


def test_an_unknown_section_and_bad_yaml_stop_repro_too(repo):
    before = _state(repo)
    write_params(repo, {**tiny_params(), "evalute": {}})
    out = run(repo, "dvc", "repro", check=False)
    assert out.returncode != 0 and ran_stages(out.stdout) == {"check-params"}, out.stdout
    assert "error: params.yaml: evalute: unknown key (typo?)" in out.stderr
    (repo / "params.yaml").write_text("train: [unclosed\n")  # DVC reads params.yaml itself first: it runs nothing
    out = run(repo, "dvc", "repro", check=False)
    assert out.returncode != 0 and ran_stages(out.stdout) == set() and "line 2, column 1" in out.stderr
    write_params(repo, tiny_params())
    assert _state(repo) == before
    assert ran_stages(run(repo, "dvc", "repro", "encode@s0").stdout) == set()  # valid again: nothing reruns


def test_stale_temporaries_are_ignored_by_dvc(repo):
    """What a killed stage leaves (a shard's .tmp directory, a file's .tmp) is in no stage's deps."""
    (repo / "data/traj/s9.zarr.tmp").mkdir()
    (repo / "data/traj/s9.zarr.tmp/zarr.json").write_text("{}")
    (repo / "data/traj/s0.json.tmp").write_text("{}")
    try:
        out = run(repo, "dvc", "check-ignore", "data/traj/s9.zarr.tmp", "data/traj/s0.json.tmp", check=False)
        assert out.stdout.split() == ["data/traj/s9.zarr.tmp", "data/traj/s0.json.tmp"], out.stdout + out.stderr
        assert run(repo, "dvc", "status", "encode@s0").stdout.strip() == "Data and pipelines are up to date."
    finally:
        shutil.rmtree(repo / "data/traj/s9.zarr.tmp")
        (repo / "data/traj/s0.json.tmp").unlink()


def test_a_failed_reimport_keeps_the_previous_shard(repo):
    pytest.importorskip("rosbags")
    from tests.test_importers import _commands, _write_folder

    import numpy as np

    frame_s = 1000.0 + np.arange(0, 10.0, 0.25)
    cmd_s = 1000.0 + np.arange(0, 10.0, 0.5)
    folder = _write_folder(repo / "logs/lab0", frame_s, cmd_s, _commands(cmd_s, np.random.default_rng(0)))
    params = tiny_params(ingest={"shards": {"lab0": {"source": "logs/lab0"}}, "min_episode_steps": 4})
    write_params(repo, params)
    try:
        run(repo, "dvc", "repro", "ingest@lab0")
        shard = _tree_digest(repo / "data/traj/lab0.zarr")
        (folder / "commands.csv").write_text("t,vx,vy,wz\n0,0,0,0\n0.5,fast,0,0\n")  # a re-import that fails
        out = run(repo, "dvc", "repro", "ingest@lab0", check=False)
        assert out.returncode != 0 and "commands.csv" in out.stderr, out.stderr
        assert _tree_digest(repo / "data/traj/lab0.zarr") == shard
    finally:
        write_params(repo, tiny_params())


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG and /proc are Linux's")
def test_killing_dvc_repro_kills_its_stage_and_the_rerun_cleans_up(repo):
    params = tiny_params()
    params["collect"]["shards"]["s2"] = {"seed": 2, "minutes": 2.0}
    write_params(repo, params)
    tmp, out = repo / "data/traj/s2.zarr.tmp", repo / "data/traj/s2.zarr"
    try:
        # dvc runs a stage in $SHELL -c; dash leaves the stage its child instead of exec'ing it
        proc = subprocess.Popen(["dvc", "repro", "collect@s2"], cwd=repo, env=env(SHELL="/bin/sh"),
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        deadline = time.time() + 300
        # zarr's mode "w" clears the fresh <name>.tmp before its first write: wait for that write
        while not (tmp / "zarr.json").exists() and time.time() < deadline and proc.poll() is None:
            time.sleep(0.05)
        assert proc.poll() is None, "dvc repro ended before the stage began writing its shard"
        os.kill(proc.pid, signal.SIGKILL)  # dvc alone: its stage is left to die by itself
        proc.wait()
        deadline = time.time() + 30
        while alive_in_group(proc.pid) and time.time() < deadline:
            time.sleep(0.2)
        left = alive_in_group(proc.pid)
        if left:
            os.killpg(proc.pid, signal.SIGKILL)
        assert not left, "the stage outlived the dvc repro that started it"
        assert tmp.exists() and not out.exists()
        assert ran_stages(run(repo, "dvc", "repro", "collect@s2").stdout) == {"collect@s2"}
        assert out.exists() and not tmp.exists()
    finally:
        write_params(repo, tiny_params())


def test_a_run_time_setting_reships_without_retraining_or_rescoring(repo):
    """map.gate (a localizer setting) in a finished run: train and fqe-select stay up to date in
    `dvc status`, ship (then evaluate, which reads its artifact) reruns, and the artifact
    carries the new gate beside the same weights."""
    import json

    import yaml

    run(repo, "dvc", "repro", "ship")
    policy = repo / "data/select/policy"
    weights = (policy / "model.safetensors").read_bytes()
    assert json.loads(run(repo, "dvc", "status", "--json", "ship").stdout) == {}
    write_params(repo, tiny_params(map={"gate": 0.5}))
    try:
        status = json.loads(run(repo, "dvc", "status", "--json").stdout)
        assert "ship" in status and "fqe-audit" in status, status
        assert not {"train", "fqe-select", "map", "distance"} & set(status), status
        assert ran_stages(run(repo, "dvc", "repro", "ship").stdout) == {"check-params", "ship"}
        config = json.loads((policy / "config.json").read_text())
        assert config["localizer"]["gate"] == 0.5 and (policy / "model.safetensors").read_bytes() == weights
        evaluate = yaml.safe_load((repo / "dvc.yaml").read_text())["stages"]["evaluate"]
        assert "data/select/policy" in evaluate["deps"]
    finally:
        write_params(repo, tiny_params())
