"""ship: fqe-select's chosen checkpoint -> the minav-policy artifact data/select/policy/.

Reads data/select/choice.json, that checkpoint in data/train/checkpoints/ and params' run-time
settings (arrival; a map-mode policy's localizer and waypoints: minav_core/ship.py). Writes
data/select/policy/: the checkpoint's weights byte for byte, its encoder's files in encoder/,
config.json with the settings, atomically. Changing a run-time setting re-runs this stage and
evaluate, not train or fqe-select.
"""

from __future__ import annotations

from pathlib import Path

from minav_core.checkpoint_set import SELECTED
from stages.common import params_of, require_writable, stage


@stage
def main(params: Path = Path("params.yaml")) -> None:
    from minav_core.checkpoint import read_config
    from minav_core.ship import read_choice, runtime_settings, ship

    p = params_of(params)
    require_writable(SELECTED)
    checkpoint, choice = read_choice()
    settings = runtime_settings(p, read_config(checkpoint)["mode"])
    ship(checkpoint, settings, SELECTED)
    print(f"ship: step {choice['step']} ({checkpoint}) -> {SELECTED}, arrival rule {settings['arrival']['rule']}"
          + ("" if "localizer" not in settings else f", localizer gate {settings['localizer']['gate']} m"))


if __name__ == "__main__":
    import typer

    typer.run(main)
