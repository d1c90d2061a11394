"""stages.common.stage: bad input and unusable paths are one line and exit 1; under DVC a
stage's process dies with the `dvc` process that started it."""

from __future__ import annotations

import os
import sys
import textwrap
from pathlib import Path

import pytest
import yaml

from stages.common import stage
from tests.test_workers import survives_its_parent


@pytest.mark.parametrize("exc, line", [
    (PermissionError(13, "Permission denied", "data/emb/s0.zarr.tmp"), "error: data/emb/s0.zarr.tmp: Permission denied"),
    (IsADirectoryError(21, "Is a directory", "metrics/eval.json"), "error: metrics/eval.json: Is a directory"),
    (ValueError("train.device: 'cuda' was asked for\n  but none"), "error: train.device: 'cuda' was asked for but none"),
])
def test_errors_are_one_line_naming_the_path(capsys, exc, line):
    @stage
    def body():
        raise exc

    with pytest.raises(SystemExit) as info:
        body()
    assert info.value.code == 1
    assert capsys.readouterr().err == line + "\n"


STAGE = textwrap.dedent("""
    import os, sys, time
    from pathlib import Path
    from stages.common import stage

    @stage
    def main():
        Path(sys.argv[1]).write_text(str(os.getpid()))
        time.sleep(120)

    main()
""")
# a parent standing in for `dvc`: it starts the stage (with DVC's DVC_STAGE set) and sleeps
DVC = textwrap.dedent(f"""
    import os, subprocess, sys, time
    subprocess.Popen([sys.executable, "-c", {STAGE!r}, sys.argv[1]], env={{**os.environ, "DVC_STAGE": "x"}})
    time.sleep(120)
""")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_a_stage_dies_with_the_dvc_that_started_it(tmp_path):
    assert not survives_its_parent(DVC, tmp_path / "stage.pid"), "a stage outlived the dvc process that started it"


def _filter_goals_inputs(root: Path) -> Path:
    """Two shards' trajectory and embedding stores and params for filter-goals."""
    from tests.test_goals import _write_shard

    import numpy as np

    for k, name in enumerate(["a", "b"]):
        _write_shard(root, name, 40, np.full(40, 0.05, np.float32), k)
    params = root / "params.yaml"
    params.write_text(yaml.safe_dump({"collect": {"shards": [
        {"name": "a", "seed": 0, "minutes": 1}, {"name": "b", "seed": 1, "minutes": 1}]}}))
    return params


def test_an_unwritable_output_folder_fails_before_the_computing(tmp_path, monkeypatch, capsys):
    from stages import filter_goals

    params = _filter_goals_inputs(tmp_path)
    monkeypatch.chdir(tmp_path)
    Path("metrics").write_text("a file where the metrics folder goes")
    with pytest.raises(SystemExit) as info:
        filter_goals.main(params)
    assert info.value.code == 1
    assert capsys.readouterr().err == "error: metrics: not writable (Not a directory)\n"
    assert not Path("data/goals").exists()  # nothing computed and written before the failure


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_data_folder_is_named(tmp_path, monkeypatch, capsys):
    from stages import filter_goals

    params = _filter_goals_inputs(tmp_path)
    monkeypatch.chdir(tmp_path)
    os.chmod("data", 0o555)
    try:
        with pytest.raises(SystemExit):
            filter_goals.main(params)
    finally:
        os.chmod("data", 0o755)
    assert capsys.readouterr().err == "error: data: not writable (Permission denied)\n"
