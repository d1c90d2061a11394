"""The `minav` command: one subcommand per DVC stage, plus tools around them.

Stage modules keep heavy imports (torch, mujoco) inside their functions, so `--help`
stays fast.
"""

from __future__ import annotations

import typer

from stages import collect, coverage, encode, evaluate, filter_goals, fqe_select, train

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="MINav: image-goal navigation from autonomous exploration, as a DVC pipeline.")

app.command("collect", help="Collect one exploration shard in the simulator -> data/traj/<shard>.zarr.")(collect.main)
app.command("coverage", help="Coverage entropies and trajectory plot over all shards -> metrics/collect.json.")(coverage.main)
app.command("encode", help="Encode one trajectory shard with the frozen encoder -> data/emb/<shard>.zarr.")(encode.main)
app.command("filter-goals", help="Valid goal set by SSD, centring and thresholds -> data/goals/.")(filter_goals.main)
app.command("train", help="Goal-conditioned TD3+BC with hindsight relabeling -> data/train/checkpoints/.")(train.main)
app.command("fqe-select", help="Score every checkpoint by FQE and ship the best -> data/select/policy/.")(fqe_select.main)
app.command("evaluate", help="Evaluate the selected policy and baselines in simulation -> metrics/eval.json.")(evaluate.main)


if __name__ == "__main__":
    app()
