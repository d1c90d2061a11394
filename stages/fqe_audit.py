"""fqe-audit: with fqe.measure_sr, every checkpoint's ground-truth success rate in the simulator
against its FQE score (minav_core/audit.py); a diagnostic beside the pipeline, nothing reads it.

Reads data/select/choice.json (fqe-select's scores and choice), data/train/checkpoints/ and the
simulator's params. Writes
- metrics/fqe_audit.json    measured; with fqe.measure_sr also selected_step, spearman_fqe_sr
                            (null when undefined), spearman_sr_ceiling (what a ranker that knew
                            the true rates would score against these), sr_episodes (per
                            checkpoint), selected_sr, best_sr, best_sr_step
- plots/fqe_audit.csv       step, fqe_score, success_rate, stl, spl, passthrough_success_rate,
                            false_stop_rate (the header alone when not measured)
- plots/fqe_vs_sr.png       FQE score vs success rate per checkpoint (or a note that it was not measured)
Without fqe.measure_sr it runs nothing and says so in all three.
"""

from __future__ import annotations

from pathlib import Path

from minav_core.audit import SR_COLUMNS, audit, sr_episodes
from stages.common import params_of, require_writable, stage, usable_cores, write_metrics

METRICS = Path("metrics/fqe_audit.json")
TABLE = Path("plots/fqe_audit.csv")
SR_PLOT = Path("plots/fqe_vs_sr.png")


@stage
def main(params: Path = Path("params.yaml")) -> None:
    import pandas as pd

    from minav_core.checkpoint import read_config
    from minav_core.ship import read_choice, runtime_settings

    p = params_of(params)
    require_writable(METRICS, TABLE, SR_PLOT)
    if not p.fqe.measure_sr:
        _write_table(pd.DataFrame(columns=["step", "fqe_score", *SR_COLUMNS]))
        _plot_sr_not_measured()
        write_metrics(METRICS, {"measured": False})
        print("fqe-audit: fqe.measure_sr is false; nothing measured")
        return
    selected, choice = read_choice()
    dirs = [selected.parent / c["name"] for c in sorted(choice["checkpoints"], key=lambda c: c["step"])]
    settings = runtime_settings(p, read_config(selected)["mode"])
    episodes = sr_episodes(params, dirs, p.fqe.sr_task_sets, settings, usable_cores())
    table, metrics = audit(choice, episodes)
    _write_table(table)
    _plot_fqe_vs_sr(table, table["step"].tolist().index(metrics["selected_step"]), metrics["spearman_fqe_sr"])
    write_metrics(METRICS, metrics)
    rho, ceiling = metrics["spearman_fqe_sr"], metrics["spearman_sr_ceiling"]
    print(f"fqe-audit: {len(dirs)} checkpoints x {metrics['sr_episodes']} episodes; selected step "
          f"{metrics['selected_step']} SR {metrics['selected_sr']:.0%} (best {metrics['best_sr']:.0%} at step "
          f"{metrics['best_sr_step']}), Spearman FQE-SR {'undefined' if rho is None else f'{rho:.2f}'}"
          + ("" if ceiling is None else f" (ceiling {ceiling:.2f})"))


def _write_table(table) -> None:
    TABLE.parent.mkdir(parents=True, exist_ok=True)
    tmp = TABLE.with_name(TABLE.name + ".tmp")
    table.to_csv(tmp, index=False)
    tmp.replace(TABLE)


def _plot_fqe_vs_sr(table, best: int, rho: float | None) -> None:
    from minav_core.figures import save_figure  # first: it selects the headless backend

    import matplotlib.pyplot as plt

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
    from minav_core.figures import save_figure  # first: it selects the headless backend

    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 4))
    ax.text(0.5, 0.5, "success rate per checkpoint not measured\n(set fqe.measure_sr: true)", ha="center",
            va="center", transform=ax.transAxes)
    ax.set_axis_off()
    save_figure(fig, SR_PLOT)


if __name__ == "__main__":
    import typer

    typer.run(main)
