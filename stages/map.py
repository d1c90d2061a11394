"""map: the pose-graph map of the recorded frames (minav_core/posegraph.py) -> data/map/.

Reads data/traj, data/emb and data/goals: the loop closures compare the frames' centred
embeddings, and the odometry is the shards' `odometry` array (the robot's own wheel odometry,
across episodes too where the robot drove on); the true poses are never read but to measure.
Writes data/map/map.npz (poses [N, 3], the frames' map poses; closures [C, 2]; thumbs [N, T],
the frames' thumbnails from data/traj, which place goal images beside their embeddings:
minav_core/thumbnails.py) and metrics/map.json: the closures and, as the simulator knows the true
poses, the map's error after a rigid alignment (measured only: nothing downstream reads the
true poses in map mode). Episodes that no chain of closures joins to the largest group are
left out of the map (map.npz's `mapped`), and map mode trains and localizes on the others.
Shards without odometry cannot be mapped: the stage then writes data/map/off.json with the
reason, and only map mode stops.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from stages.common import limit_threads, params_of, stage, write_metrics

MAP_DIR, METRICS = Path("data/map"), Path("metrics/map.json")
OFF = "off.json"  # written instead of map.npz when the shards cannot be mapped: why


def frame_thumbnails(shards: list[str], size: int, chunk: int = 1024):
    """Thumbnails [N, 3 * size * size] of the shards' frames, in the dataset's frame order."""
    import torch

    from minav_core import store
    from minav_core.thumbnails import thumbnails

    parts = []
    for name in shards:
        traj = store.open_trajectory_shard(Path("data/traj") / f"{name}.zarr")
        parts += [thumbnails(store.read_frames(traj, a, min(a + chunk, len(traj))), size) for a in range(0, len(traj), chunk)]
    return torch.cat(parts)


@stage
def main(params: Path = Path("params.yaml")) -> None:
    """Build the map; save data/map/map.npz and metrics/map.json."""
    import numpy as np

    from minav_core import posegraph
    from minav_core.dataset import load_offline_data
    from minav_core.store import atomic_dir

    p = params_of(params)
    cfg = p.map
    limit_threads(p)
    data = load_offline_data(p.model_copy(update={"train": p.train.model_copy(update={"mode": "image", "reward": "similarity"})}))
    if data.odometry is None:  # only map mode needs the map: the other modes train on without one
        reason = "a shard records no odometry array (re-collect it, or import it with its odometry)"
        with atomic_dir(MAP_DIR) as tmp:
            (tmp / OFF).write_text(json.dumps({"reason": reason}) + "\n")
        write_metrics(METRICS, {"frames": data.n_frames, "off": reason})
        print(f"map: off ({reason})", file=sys.stderr)
        return
    t0 = time.perf_counter()
    odometry = data.odometry[posegraph.odometry_steps(data.track_end)].double()
    graph = posegraph.build_map(data.feat, data.ep_start, data.ep_end, odometry, cfg, data.track_end)
    seconds = time.perf_counter() - t0
    thumbs = frame_thumbnails(p.shard_names(), cfg.thumbnail_size)
    with atomic_dir(MAP_DIR) as tmp:
        tmp.mkdir(parents=True, exist_ok=True)
        np.savez(tmp / "map.npz", poses=graph.poses.float().numpy(), closures=graph.closures.numpy(),
                 mapped=graph.mapped.numpy(), thumbs=thumbs.half().numpy())
    pair = graph.closures
    metrics = {"frames": data.n_frames, "episodes": data.n_episodes, "closures": int(pair.shape[0]),
               "unplaced_episodes": graph.unplaced_episodes, "mapped_frames": int(graph.mapped.sum()),
               "map_seconds": round(seconds, 2)}
    if data.pose is not None:  # the simulator's truth measures the map (nothing downstream reads it)
        err = posegraph.aligned_errors(graph.poses[graph.mapped], data.pose[graph.mapped])
        closure_m = (data.pose[pair[:, 0], :2] - data.pose[pair[:, 1], :2]).double().norm(dim=1)
        metrics |= {"closure_true_distance_median_m": float(closure_m.median()) if len(closure_m) else None,
                    "closures_over_1m": float((closure_m > 1).double().mean()) if len(closure_m) else None,
                    "map_error_median_m": float(err.median()), "map_error_p90_m": float(err.quantile(0.9))}
    write_metrics(METRICS, metrics)
    error = (f"; map error median {metrics['map_error_median_m']:.2f} m, p90 {metrics['map_error_p90_m']:.2f} m "
             "(true poses measure only)") if "map_error_median_m" in metrics else ""
    print(f"map: {data.n_frames} frames, {pair.shape[0]} loop closures; {graph.unplaced_episodes} episodes no closure joins "
          f"to the map (left out: train and the localizer use {metrics['mapped_frames']} frames); {seconds:.0f} s{error}",
          file=sys.stderr)
