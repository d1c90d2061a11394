"""`minav profile FILE`: write a params profile (e.g. profiles/robot.yaml) into params.yaml.

    minav profile profiles/robot.yaml     # then: dvc repro

The profile's keys replace params.yaml's (a `shards` mapping whole, other mappings key by key);
the rest of params.yaml and its comments stay. Nothing is written unless the result validates.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from stages.common import stage


@stage
def main(profile: Annotated[Path, typer.Argument(help="YAML file of params.yaml keys (profiles/robot.yaml)")],
         params: Annotated[Path, typer.Option(help="the params.yaml to write it into")] = Path("params.yaml")) -> None:
    from minav_core.params_profile import apply_profile

    p = apply_profile(profile, params)
    print(f"profile: {profile} -> {params}: {len(p.collect.shards)} simulated and {len(p.ingest.shards)} imported "
          f"shards ({', '.join(p.shard_names())}), train.mode {p.train.mode}")


if __name__ == "__main__":
    typer.run(main)
