"""fqe-select: FQE-score every training checkpoint and choose the one to ship.

Reads data/train/checkpoints/step_*/ (in step order), the offline data (trajectory and
embedding shards, data/goals/, data/map/) and params.fqe; the score is defined in
minav_core/fqe.py (mean FQE value over episode-start states x uniform goals). Writes
- data/select/choice.json   the selected checkpoint and every checkpoint's score
                            (minav_core/ship.py; the ship stage builds the artifact from it)
- plots/fqe_scores.csv      step, fqe_score, fqe_loss, rank
- plots/fqe_scores.png      FQE score per step, the selected one marked
- metrics/fqe.json          selected_step, selected_fqe, checkpoints, fqe_seconds, fqe_start_states, fqe_eval_goals
Nothing here runs the simulator: the success rates per checkpoint are fqe-audit's.
"""

from __future__ import annotations

from pathlib import Path

from minav_core.checkpoint_set import checkpoint_dirs
from minav_core.eval_runner import score_all
from stages.common import params_of, require_writable, stage, usable_cores, write_metrics

METRICS = Path("metrics/fqe.json")
TABLE = Path("plots/fqe_scores.csv")
SCORE_PLOT = Path("plots/fqe_scores.png")


class SelectError(ValueError):
    """No checkpoint with a finite FQE score to select."""


def select_best(steps: list[int], scores: list[float]) -> int:
    """Index of the highest score (the earliest step among ties). NaN scores never win."""
    import numpy as np

    s = np.asarray(scores, dtype=float)
    if not np.isfinite(s).any():
        raise SelectError(f"every FQE score is NaN/Inf (steps {steps}); check fqe.lr and the data")
    return int(np.nanargmax(np.where(np.isfinite(s), s, np.nan)))


@stage
def main(params: Path = Path("params.yaml")) -> None:
    import pandas as pd
    from rich.progress import Progress

    from minav_core.ship import CHOICE, write_choice

    params_of(params)  # validated before any fit
    require_writable(CHOICE, METRICS, TABLE, SCORE_PLOT)
    found = checkpoint_dirs()
    steps, dirs = [s for s, _ in found], [d for _, d in found]
    with Progress(transient=True) as bar:
        task = bar.add_task("FQE", total=len(dirs))
        result = score_all(params, dirs, usable_cores(), advance=lambda n: bar.advance(task, n))
    table = pd.DataFrame({"step": steps, "fqe_score": result.scores, "fqe_loss": result.losses})
    table["rank"] = table["fqe_score"].rank(ascending=False, method="min").astype(int)
    best = select_best(steps, result.scores)
    metrics = {"selected_step": steps[best], "selected_fqe": float(result.scores[best]), "checkpoints": len(dirs),
               "fqe_seconds": round(result.seconds, 3), "fqe_start_states": result.n_start_states,
               "fqe_eval_goals": result.n_eval_goals}

    write_choice(steps, dirs, result.scores, best)
    TABLE.parent.mkdir(parents=True, exist_ok=True)
    tmp = TABLE.with_name(TABLE.name + ".tmp")
    table.to_csv(tmp, index=False)
    tmp.replace(TABLE)
    _plot_scores(table, best)
    write_metrics(METRICS, metrics)
    print(f"fqe-select: {len(dirs)} checkpoints scored in {result.seconds:.1f} s; selected step {steps[best]} "
          f"(FQE {result.scores[best]:.4f}) -> {CHOICE}")


def _plot_scores(table, best: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from minav_core.figures import save_figure

    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(table["step"], table["fqe_score"], "o-", color="#4c72b0", label="FQE score")
    ax.plot(table["step"][best], table["fqe_score"][best], "*", ms=16, color="#c44e52", label="selected")
    ax.set_xlabel("training step")
    ax.set_ylabel("FQE score (mean Q over starts x goals)")
    ax.legend()
    save_figure(fig, SCORE_PLOT)


if __name__ == "__main__":
    import typer

    typer.run(main)
