"""Stage `ingest`: a recorded real-robot log -> data/traj/<name>.zarr (the collect stage's real-data variant).

The shard has the simulator's layout without `pose`, so encode, filter-goals, train and
fqe-select run on it unchanged; with the robot's odometry, the map stage maps it too. A log
without odometry imports with a one-line warning on stderr.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path
from typing import Annotated

import typer

from stages.common import params_of, stage, traj_path


@stage
def main(source: Annotated[str, typer.Argument(help="ROS 2 bag directory, ROS 1 .bag file, or folder of frames + commands CSV")],
         name: Annotated[str, typer.Option(help="shard name (default: the source's file name)")] = "",
         params: Path = Path("params.yaml")) -> None:
    from minav_core.importers import IngestError, import_source, write_imported_shard

    p = params_of(params)
    name = name or Path(source).stem
    if not re.fullmatch(r"[A-Za-z0-9_-]+", name):
        raise IngestError(f"shard name '{name}': use letters, digits, '_' and '-' only (pass --name)")
    log = import_source(source, p)
    for warning in log.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    out = traj_path(name)
    summary = write_imported_shard(out, log, p)
    odometry = (f"odometry from {summary['odometry']}" + (", one drive" if summary["continuous"] else "")
                if summary["odometry"] else "no odometry")
    print(f"ingest {name}: {summary['frames']} frames in {summary['episodes']} episodes "
          f"({summary['minutes']:.1f} robot-minutes at {p.robot.control_hz:g} Hz, "
          f"{summary['clipped_fraction']:.1%} commands clipped to the robot ranges, {odometry}) -> {out}")


if __name__ == "__main__":
    typer.run(main)
