"""check-params: the whole params.yaml validated before any other stage runs.

The pipeline's first stage. It depends on params.yaml as a file, so any edit reruns it (a typo
in a key no stage tracks included), and every other stage depends on its output, so a params
problem stops `dvc repro` with one line before DVC deletes any stage's outputs. The output's
content is the same whenever the params validate, so a valid edit reruns only the stages whose
own params changed.
"""

from __future__ import annotations

from pathlib import Path

from stages.common import params_of, stage, write_metrics

CHECKED = Path("data/params_valid.json")


@stage
def main(params: Path = Path("params.yaml")) -> None:
    """Validate every section and key of PARAMS; write data/params_valid.json."""
    params_of(params)
    write_metrics(CHECKED, {"valid": True})


if __name__ == "__main__":
    import typer

    typer.run(main)
