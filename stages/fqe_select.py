"""fqe-select: FQE-score every training checkpoint, ship the best as data/select/policy/.

Reads data/train/checkpoints/step_*/ (in step order), the offline data (trajectory and
embedding shards, data/goals/) and params.fqe; the score is defined in minav_core/fqe.py
(mean FQE value over episode-start states x uniform goals). Writes
- data/select/policy/       the highest-scoring checkpoint, its weights copied byte for byte,
                            with its encoder's files in encoder/ (atomically; `ship`)
- plots/fqe_scores.csv      step, fqe_score, fqe_loss, rank (+ success_rate, stl, spl, ...
                            when fqe.measure_sr)
- plots/fqe_scores.png      FQE score per step, the selected one marked
- metrics/fqe.json          selected_step, selected_fqe, checkpoints, fqe_seconds; with
                            fqe.measure_sr also spearman_fqe_sr (null when undefined: one
                            checkpoint or a constant SR), spearman_sr_ceiling (what a
                            ranker that knew the true rates would score against these:
                            navmetrics.spearman_ceiling), sr_episodes (per checkpoint:
                            fqe.sr_task_sets task sets of evaluate's size), selected_sr,
                            best_sr, best_sr_step
- plots/fqe_vs_sr.png       FQE score vs ground-truth SR per checkpoint (with fqe.measure_sr;
                            otherwise a note that it was not measured)
"""

from __future__ import annotations

import shutil
from pathlib import Path

from minav_core.checkpoint_set import SELECTED, checkpoint_dirs
from minav_core.eval_runner import run_policies, score_all
from stages.common import params_of, require_writable, stage, usable_cores, write_metrics

METRICS = Path("metrics/fqe.json")
TABLE = Path("plots/fqe_scores.csv")
SCORE_PLOT = Path("plots/fqe_scores.png")
SR_PLOT = Path("plots/fqe_vs_sr.png")
TASK_SET_STRIDE = 1000  # measure_sr's task set k draws its tasks with evaluate.seed + this * k


class SelectError(ValueError):
    """No checkpoint with a finite FQE score to select."""


def select_best(steps: list[int], scores: list[float]) -> int:
    """Index of the highest score (the earliest step among ties). NaN scores never win."""
    import numpy as np

    s = np.asarray(scores, dtype=float)
    if not np.isfinite(s).any():
        raise SelectError(f"every FQE score is NaN/Inf (steps {steps}); check fqe.lr and the data")
    return int(np.nanargmax(np.where(np.isfinite(s), s, np.nan)))


def arrival_meta(p, mode: str) -> dict:
    """The arrival rule the artifact ships with: params' arrival; a policy without a map can
    only use the similarity proxy."""
    arrival = p.arrival.model_dump()
    return arrival if mode == "map" else arrival | {"rule": "similarity"}


def ship(src: Path, arrival: dict, dst: Path = SELECTED) -> Path:
    """Copy the selected checkpoint to `dst` with its arrival rule in config.json and its
    encoder's files in `encoder/` (a directory or hub encoder; minav_core/artifact.py),
    atomically (the previous artifact survives a kill)."""
    from minav_core.artifact import bundle_encoder
    from minav_core.atomic import atomic_dir
    from minav_core.checkpoint import read_config, write_config

    with atomic_dir(dst) as tmp:
        shutil.copytree(src, tmp, dirs_exist_ok=True)
        bundle_encoder(src, tmp)  # rewrites config.json from src's: the arrival rule goes in after
        write_config(tmp, read_config(tmp) | {"arrival": arrival})
    return dst


def sr_episodes(params: Path, dirs: list[Path], task_sets: int, arrival: dict):
    """{checkpoint name: its episodes (one DataFrame)} on `task_sets` tuning task sets (set k:
    evaluate.seed + TASK_SET_STRIDE * k), each checkpoint run as it would ship (`arrival`).
    One 200-episode set measures a success rate to about 2.5 points: close checkpoints' order
    (and so the Spearman of FQE against it) needs more."""
    import pandas as pd

    from minav_core.evaluate import PolicySpec

    seed = params_of(params).evaluate.seed
    runs = [PolicySpec(d.name, d, arrival=arrival) for d in dirs]
    sets = [run_policies(params, runs, usable_cores(), seed=seed + TASK_SET_STRIDE * k) for k in range(task_sets)]
    return {d.name: pd.concat([s[d.name].episodes for s in sets], ignore_index=True) for d in dirs}


@stage
def main(params: Path = Path("params.yaml")) -> None:
    import numpy as np
    import pandas as pd
    from rich.progress import Progress

    p = params_of(params)
    require_writable(SELECTED, METRICS, TABLE, SCORE_PLOT, SR_PLOT)
    found = checkpoint_dirs()
    steps, dirs = [s for s, _ in found], [d for _, d in found]
    with Progress(transient=True) as bar:
        task = bar.add_task("FQE", total=len(dirs))
        result = score_all(params, dirs, usable_cores(), advance=lambda n: bar.advance(task, n))
    table = pd.DataFrame({"step": steps, "fqe_score": result.scores, "fqe_loss": result.losses})
    table["rank"] = table["fqe_score"].rank(ascending=False, method="min").astype(int)
    best = select_best(steps, result.scores)
    from minav_core.checkpoint import read_config

    arrival = arrival_meta(p, read_config(dirs[best]).get("mode", "image"))
    metrics = {"selected_step": steps[best], "selected_fqe": float(result.scores[best]), "checkpoints": len(dirs),
               "fqe_seconds": round(result.seconds, 3), "fqe_start_states": result.n_start_states,
               "fqe_eval_goals": result.n_eval_goals}

    if p.fqe.measure_sr:
        from scipy.stats import spearmanr

        from minav_core.evaluate import summarize
        from minav_core.navmetrics import spearman_ceiling

        episodes = sr_episodes(params, dirs, p.fqe.sr_task_sets, arrival)
        rows = [summarize(episodes[d.name]) for d in dirs]
        for key in ("success_rate", "stl", "spl", "passthrough_success_rate", "false_stop_rate"):
            table[key] = [r[key] for r in rows]
        sr = table["success_rate"].to_numpy()
        # Undefined (null) with one checkpoint or when every checkpoint has the same SR.
        defined = len(dirs) > 1 and np.ptp(sr) > 0 and np.ptp(table["fqe_score"]) > 0
        rho = float(spearmanr(table["fqe_score"], sr).statistic) if defined else None
        n_episodes = len(episodes[dirs[0].name])
        metrics |= {"spearman_fqe_sr": rho, "spearman_sr_ceiling": spearman_ceiling(sr, n_episodes), "sr_episodes": n_episodes,
                    "selected_sr": float(sr[best]), "best_sr": float(sr.max()), "best_sr_step": int(steps[int(np.argmax(sr))])}
        _plot_fqe_vs_sr(table, best, rho)
    else:
        _plot_sr_not_measured()

    ship(dirs[best], arrival)
    TABLE.parent.mkdir(parents=True, exist_ok=True)
    tmp = TABLE.with_name(TABLE.name + ".tmp")
    table.to_csv(tmp, index=False)
    tmp.replace(TABLE)
    _plot_scores(table, best)
    write_metrics(METRICS, metrics)
    extra = ""
    if p.fqe.measure_sr:
        rho = metrics["spearman_fqe_sr"]
        extra = (f"; SR {metrics['selected_sr']:.0%} (best {metrics['best_sr']:.0%} at step {metrics['best_sr_step']}), "
                 f"Spearman FQE-SR {'undefined' if rho is None else f'{rho:.2f}'}"
                 + ("" if metrics["spearman_sr_ceiling"] is None else f" (ceiling {metrics['spearman_sr_ceiling']:.2f})"))
    print(f"fqe-select: {len(dirs)} checkpoints scored in {result.seconds:.1f} s; selected step {steps[best]} "
          f"(FQE {result.scores[best]:.4f}) -> {SELECTED}{extra}")


def _plot_scores(table, best: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from minav_core.sim.draw import save_figure

    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(table["step"], table["fqe_score"], "o-", color="#4c72b0", label="FQE score")
    ax.plot(table["step"][best], table["fqe_score"][best], "*", ms=16, color="#c44e52", label="selected")
    ax.set_xlabel("training step")
    ax.set_ylabel("FQE score (mean Q over starts x goals)")
    ax.legend()
    save_figure(fig, SCORE_PLOT)


def _plot_fqe_vs_sr(table, best: int, rho: float | None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from minav_core.sim.draw import save_figure

    fig, ax = plt.subplots(figsize=(5, 4))
    sc = ax.scatter(table["fqe_score"], 100 * table["success_rate"], c=table["step"], cmap="viridis")
    ax.scatter(table["fqe_score"][best], 100 * table["success_rate"][best], marker="*", s=250,
               facecolors="none", edgecolors="#c44e52", label="FQE-selected")
    fig.colorbar(sc, ax=ax, label="training step")
    ax.set_xlabel("FQE score")
    ax.set_ylabel("ground-truth success rate (%)")
    ax.set_title("Spearman rank correlation " + ("undefined (constant SR)" if rho is None else f"{rho:.2f}"))
    ax.legend()
    save_figure(fig, SR_PLOT)


def _plot_sr_not_measured() -> None:
    """The declared plot when SR is not measured: says so (and how to measure it)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from minav_core.sim.draw import save_figure

    fig, ax = plt.subplots(figsize=(5, 4))
    ax.text(0.5, 0.5, "success rate per checkpoint not measured\n(set fqe.measure_sr: true)", ha="center",
            va="center", transform=ax.transAxes)
    ax.set_axis_off()
    save_figure(fig, SR_PLOT)


if __name__ == "__main__":
    import typer

    typer.run(main)
