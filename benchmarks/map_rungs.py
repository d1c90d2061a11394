"""The map's diagnostic rungs on a checkout's own collected data (privileged: the simulator's true poses).

    python benchmarks/map_rungs.py                          # every rung, in the checkout's params
    python benchmarks/map_rungs.py --rungs default true_closures

Builds the map as the map stage does (posegraph.build_map on data/traj and data/emb, after
`dvc repro map`), then with one privilege at a time, and prints each map's error after a rigid
alignment with the truth (median, p90 over the mapped frames) beside its closures, the share of
them truly over 1 m apart, by the tracks they join:
- default: as shipped;
- true_closures: only the closures truly within closure_true_m kept (false ones rejected perfectly);
- true_odometry: the true poses' own motion as the odometry (a perfect odometer);
- both.
Nothing is written: these are diagnostics, never a result.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

RUNGS = ("default", "true_closures", "true_odometry", "both")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rungs", nargs="+", choices=RUNGS, default=list(RUNGS))
    ap.add_argument("--params", type=Path, default=Path("params.yaml"))
    ap.add_argument("--closure-true-m", type=float, default=1.0, help="true_closures: keep closures truly this near, m")
    args = ap.parse_args(argv)

    import torch

    from minav_core import posegraph
    from minav_core.config import load_params
    from minav_core.dataset import load_offline_data
    from minav_core.workers import limit_threads

    p = load_params(args.params)
    limit_threads(p)
    data = load_offline_data(p.model_copy(update={"train": p.train.model_copy(update={"mode": "image", "reward": "similarity"})}))
    if data.pose is None or data.odometry is None:
        raise SystemExit(f"{args.params}: the shards need both pose (the truth) and odometry for the map's rungs")
    pose = data.pose.double()
    steps = posegraph.odometry_steps(data.track_end)
    odometry = {"robot": data.odometry[steps].double(), "true": posegraph.relative_pose(pose[steps], pose[steps + 1])}
    track = torch.unique(data.track_end, return_inverse=True)[1]

    def true_distance(closures: torch.Tensor) -> torch.Tensor:
        return (pose[closures[:, 0], :2] - pose[closures[:, 1], :2]).norm(dim=1)

    print(f"{data.n_frames} frames, {data.n_episodes} episodes, {int(track.max()) + 1} odometry tracks")
    for rung in args.rungs:
        t0 = time.perf_counter()
        keep = (lambda c: true_distance(c) <= args.closure_true_m) if rung in ("true_closures", "both") else None
        odo = odometry["true" if rung in ("true_odometry", "both") else "robot"]
        graph = posegraph.build_map(data.feat, data.ep_start, data.ep_end, odo, p.map, data.track_end, keep)
        err = posegraph.aligned_errors(graph.poses[graph.mapped], pose[graph.mapped])
        c = graph.closures
        false = true_distance(c) > 1
        same_track = track[c[:, 0]] == track[c[:, 1]]
        by_kind = ", ".join(f"{name} {int(m.sum())} ({float(false[m].double().mean()) if m.any() else 0:.1%} false)"
                            for name, m in (("within a track", same_track), ("across tracks", ~same_track)))
        print(f"{rung}: map error median {float(err.median()):.2f} m, p90 {float(err.quantile(0.9)):.2f} m; "
              f"closures {c.shape[0]}: {by_kind}; {time.perf_counter() - t0:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
