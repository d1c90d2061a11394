"""The pipeline's stage commands run the code of the directory DVC runs them in.

`dvc exp run` (and `dvc queue start`) runs an experiment's stages in a temporary copy of the
repository. The editable install's `minav` script imports the checkout it was installed from,
so a stage called as `minav <stage>` ran the workspace's code, whatever the experiment's own
commit held; `python -m stages.cli <stage>` imports the copy's (the working directory comes
first on sys.path)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]


def _commands() -> dict[str, str]:
    stages = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]
    return {name: (stage["do"] if "foreach" in stage else stage)["cmd"] for name, stage in stages.items()}


def test_every_stage_command_imports_the_copy_it_runs_in(tmp_path):
    (tmp_path / "stages").mkdir()
    (tmp_path / "stages/__init__.py").write_text("")
    (tmp_path / "stages/cli.py").write_text("import sys\nprint('the copy', *sys.argv[1:])\n")
    shutil.copy2(ROOT / "stages/python", tmp_path / "stages/python")  # the commands' interpreter finder
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    commands = _commands()
    assert {"collect", "encode", "train", "fqe-select", "evaluate"} <= set(commands)
    for name, cmd in commands.items():
        cmd = re.sub(r"\$\{[^}]+\}", "x", cmd)  # foreach templates: any value will do
        out = subprocess.run(cmd, shell=True, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
        assert out.stdout.startswith("the copy"), f"{name}: `{cmd}` did not run the copy's code:\n{out.stdout}{out.stderr}"


def test_the_command_loads_no_heavy_package_before_a_stage_needs_it():
    """Every stage command imports stages.cli, which imports every stage module: torch, mujoco and
    transformers stay inside the functions that use them, so a stage that needs none of them
    (check-params) does not pay their start-up."""
    probe = "import sys, stages.cli; print(sorted({'torch', 'mujoco', 'transformers'} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout
