"""fqe-audit: how FQE ranked a run's checkpoints against their success rates in the simulator.

Every checkpoint runs as it would ship (ship.runtime_settings: the arrival rule, a map-mode
policy's localizer) on `task_sets` tuning task sets (set k: evaluate.seed + TASK_SET_STRIDE * k,
each of evaluate's size). One 200-episode set measures a success rate to about 2.5 points:
close checkpoints' order (and so the Spearman of FQE against it) needs more.
"""

from __future__ import annotations

from pathlib import Path

TASK_SET_STRIDE = 1000  # task set k draws its tasks with evaluate.seed + this * k
SR_COLUMNS = ("success_rate", "stl", "spl", "passthrough_success_rate", "false_stop_rate")


def sr_episodes(params: Path, dirs: list[Path], task_sets: int, settings: dict, processes: int) -> dict:
    """{checkpoint name: its episodes (one DataFrame)} over the task sets, each checkpoint run
    with the run-time `settings` ("arrival", and "localizer" for a map-mode run)."""
    import pandas as pd

    from minav_core.config import load_params
    from minav_core.eval_runner import run_policies
    from minav_core.evaluate import PolicySpec

    seed = load_params(params).evaluate.seed
    runs = [PolicySpec(d.name, d, arrival=settings["arrival"], localizer=settings.get("localizer"),
                       unblock=settings.get("unblock")) for d in dirs]
    sets = [run_policies(params, runs, processes, seed=seed + TASK_SET_STRIDE * k) for k in range(task_sets)]
    return {d.name: pd.concat([s[d.name].episodes for s in sets], ignore_index=True) for d in dirs}


def audit(choice: dict, episodes: dict):
    """(table, metrics) of fqe-select's `choice` (ship.read_choice) against each checkpoint's
    `episodes`: per checkpoint step, fqe_score and SR_COLUMNS; the Spearman of FQE against the
    success rates (None when undefined: one checkpoint, or a constant SR or score) and its
    ceiling at that many episodes (navmetrics.spearman_ceiling), the selected and the best SR."""
    import numpy as np
    import pandas as pd
    from scipy.stats import spearmanr

    from minav_core.evaluate import summarize
    from minav_core.navmetrics import spearman_ceiling

    rows = sorted(choice["checkpoints"], key=lambda c: c["step"])
    table = pd.DataFrame({"step": [c["step"] for c in rows], "fqe_score": [c["fqe_score"] for c in rows]})
    summaries = [summarize(episodes[c["name"]]) for c in rows]
    for key in SR_COLUMNS:
        table[key] = [s[key] for s in summaries]
    sr = table["success_rate"].to_numpy()
    defined = len(rows) > 1 and np.ptp(sr) > 0 and np.ptp(table["fqe_score"]) > 0
    rho = float(spearmanr(table["fqe_score"], sr).statistic) if defined else None
    n_episodes = len(episodes[rows[0]["name"]])
    selected = [c["name"] for c in rows].index(choice["selected"])
    metrics = {"measured": True, "selected_step": int(table["step"][selected]), "spearman_fqe_sr": rho,
               "spearman_sr_ceiling": spearman_ceiling(sr, n_episodes), "sr_episodes": n_episodes,
               "selected_sr": float(sr[selected]), "best_sr": float(sr.max()),
               "best_sr_step": int(table["step"][int(np.argmax(sr))])}
    return table, metrics
