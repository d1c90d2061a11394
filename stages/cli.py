"""The `minav` command: one subcommand per DVC stage, plus tools around them.

Stage modules keep heavy imports (torch, mujoco) inside their functions, so `--help`
stays fast.
"""

from __future__ import annotations

import typer

from stages import (check_params, collect, collect_robot, coverage, distance, encode, evaluate, filter_goals, fqe_audit,
                    fqe_select, ingest, navigate, profile, ship, starts, train)
from stages import map as map_stage

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="MINav: image-goal navigation from autonomous exploration, as a DVC pipeline.")

app.command("check-params",
            help="Validate the whole params.yaml (every section and key) -> data/params_valid.json.")(check_params.main)
app.command("starts", help="Where each shard's drive begins (collect.shard_start) -> data/starts/<shard>.json.")(starts.main)
app.command("collect", help="Collect one exploration shard in the simulator -> data/traj/<shard>.zarr.")(collect.main)
app.command("coverage", help="Coverage entropies and trajectory plot over all shards -> metrics/collect.json.")(coverage.main)
app.command("encode", help="Encode one trajectory shard with the frozen encoder -> data/emb/<shard>.zarr.")(encode.main)
app.command("filter-goals", help="Valid goal set by SSD, centring and thresholds -> data/goals/.")(filter_goals.main)
app.command("distance", help="Learn the distance embedding of frames (label-free) -> data/distance/.")(distance.main)
app.command("map", help="The pose-graph map of the recorded frames from odometry and loop closures -> data/map/.")(map_stage.main)
app.command("train", help="Goal-conditioned TD3+BC with hindsight relabeling -> data/train/checkpoints/.")(train.main)
app.command("fqe-select", help="Score every checkpoint by FQE and choose the best -> data/select/choice.json.")(fqe_select.main)
app.command("ship", help="The chosen checkpoint with its run-time settings and encoder -> data/select/policy/.")(ship.main)
app.command("fqe-audit", help="fqe.measure_sr: the checkpoints' success rates vs FQE -> metrics/fqe_audit.json.")(fqe_audit.main)
app.command("evaluate", help="Evaluate the selected policy and baselines in simulation -> metrics/eval.json.")(evaluate.main)
app.command("ingest", help="Import a recorded real-robot log (ROS bag or frames folder) -> data/traj/<name>.zarr.")(ingest.main)
app.command("collect-robot",
            help="Collect an exploration shard through a robot driver (ROS 2 or the simulator).")(collect_robot.main)
app.command("profile", help="Write a params profile (profiles/robot.yaml) into params.yaml, validated.")(profile.main)
app.command("navigate", help="Drive a robot to a goal image with a shipped policy, at the policy rate.")(navigate.main)


if __name__ == "__main__":
    app()
