"""What placing the goal image on the map costs a map-mode policy (ground truth measures only).

    python benchmarks/goal_placement.py [--policy data/select/policy] [--params params.yaml] [--episodes N]
                                        [--place KEY=VALUE ...] [--out benchmarks/results/goal_placement.md]
                                        [--readme docs/studies.md]

Run from a repository root after `dvc repro` (a map-mode artifact, data/map and the shards'
poses); params.yaml gives the world and the evaluation's tasks. The artifact runs the tasks
three times through the evaluator, as the evaluate stage runs it:
- as shipped: each goal image takes the map pose the localizer places it at (of its most similar
  recorded frames, the one whose thumbnail matches best too: minav_core/localize.py);
- the most similar frame alone: its embedding's nearest recorded frame (the placement of before
  the thumbnails, and of artifacts without them);
- placed by the truth: each goal takes the map pose of the recorded frame truly nearest the goal
  among those facing within 45 deg of it, turned by their heading difference: the best a
  retrieval among the recorded frames could place it (privileged, never the method).
With `--place KEY=VALUE` (map settings of goal placement, e.g. goal_average_radius=1.0) a fourth
run places the goals as shipped with those settings changed: a placement rule tried on the same
artifact and episodes without retraining.
The gap between the two is what goal placement costs; `goal_map_error_m` (the evaluator's) says
how far each placement lay from the true goal, and the shipped run's success by that error shows
where placement starts to fail.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import describe_machine, publish  # noqa: E402

ERROR_BINS = [0.0, 0.25, 0.5, 1.0, 2.0, math.inf]


def true_placement(tasks, batch: int, frame_true: torch.Tensor, frame_map: torch.Tensor):
    """A TrackedMapPose whose goals take the map pose of the recorded frame truly nearest them."""
    from minav_core.evaluate import TrackedMapPose
    from minav_core.posegraph import wrap

    class TruePlacement(TrackedMapPose):
        chunk = 0

        def reseed(self, chunk: int) -> None:
            self.chunk = chunk  # robot row r of chunk k runs task k * batch + r
            super().reseed(chunk)

        def place_goal(self, row: int, goal_feat: torch.Tensor) -> torch.Tensor:
            goal = torch.from_numpy(tasks.goal_pose[self.chunk * batch + row])
            facing = wrap(frame_true[:, 2] - goal[2]).abs() <= math.pi / 4
            far = (frame_true[:, :2] - goal[:2]).norm(dim=1) + 1e9 * ~facing
            j = int(far.argmin())
            pose = frame_map[j].clone()
            pose[2] = wrap(pose[2] + wrap(goal[2] - frame_true[j, 2]))
            return pose

    return TruePlacement


def most_similar_placement():
    """A TrackedMapPose whose goals take the map pose of their most similar recorded frame."""
    from minav_core.evaluate import TrackedMapPose

    class MostSimilar(TrackedMapPose):
        def place_goal(self, row: int, goal_feat: torch.Tensor) -> torch.Tensor:
            return self.localizer.retrieve(goal_feat[:, :self.localizer.bank.shape[1]])[0]

    return MostSimilar


def placement_with(overrides: dict):
    """A TrackedMapPose whose goals are placed with the artifact's localizer settings, `overrides` changed."""
    from minav_core.evaluate import TrackedMapPose

    class Overridden(TrackedMapPose):
        def place_goal(self, row: int, goal_feat: torch.Tensor) -> torch.Tensor:
            shipped = self.localizer.cfg
            self.localizer.cfg = shipped.model_copy(update=overrides)
            try:
                return super().place_goal(row, goal_feat)
            finally:
                self.localizer.cfg = shipped

    return Overridden


PLACEMENT_KEYS = ("goal_candidates", "goal_thumbnail_weight", "goal_average_radius", "goal_average_temperature")


def placement_overrides(items: list[str]) -> dict:
    """["goal_average_radius=1.0", ...] -> validated MapConfig updates, or a one-line exit. Only the
    settings `MapLocalizer.place` reads: any other would change nothing in the fourth run."""
    from pydantic import ValidationError

    from minav_core.config import MapConfig

    raw = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or key not in PLACEMENT_KEYS:
            raise SystemExit(f"--place {item!r}: expected KEY=VALUE with KEY a map setting of goal placement "
                             f"({', '.join(PLACEMENT_KEYS)})")
        raw[key] = value
    try:
        return MapConfig(**raw).model_dump(include=set(raw))
    except ValidationError as e:
        raise SystemExit(f"--place: {e.errors()[0]['loc'][0]}: {e.errors()[0]['msg']}") from None


def frame_poses(params, runtime) -> tuple[torch.Tensor, torch.Tensor]:
    """(true poses, map poses) [N, 3] of the artifact's map frames, or a one-line exit."""
    from minav_core.dataset import load_offline_data

    data = load_offline_data(params.model_copy(update={"train": params.train.model_copy(
        update={"mode": "image", "reward": "similarity"})}))
    if data.pose is None:
        raise SystemExit("data/traj: the shards carry no true poses (simulator shards do); nothing to place goals by")
    with np.load("data/map/map.npz") as z:
        mapped = torch.from_numpy(z["mapped"])
    frame_map = runtime.map["poses"].double().cpu()
    frame_true = data.pose[mapped].double()
    if frame_true.shape != frame_map.shape:
        raise SystemExit(f"{runtime.policy_dir}: its map holds {len(frame_map)} frames, data/map maps {len(frame_true)} "
                         "(run `dvc repro` so the artifact and data/ agree)")
    return frame_true, frame_map


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--policy", type=Path, default=Path("data/select/policy"))
    ap.add_argument("--params", type=Path, default=Path("params.yaml"),
                    help="the world and tasks (another evaluate.seed: a task set held out from the pipeline's)")
    ap.add_argument("--episodes", type=int, help="the first N tasks (default: all of the evaluation's)")
    ap.add_argument("--place", nargs="*", default=[], metavar="KEY=VALUE",
                    help="a fourth run: goals placed as shipped with these map settings changed")
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/goal_placement.md"))
    ap.add_argument("--readme", type=Path, help="also rewrite README.md's goal-placement block")
    args = ap.parse_args()

    from minav_core.evaluate import Evaluator, checkpoint_policy, run_episodes, summarize
    from minav_core.config import load_params
    from minav_core.workers import limit_threads

    overrides = placement_overrides(args.place)
    p = load_params(args.params)
    limit_threads(p)
    ev = Evaluator(p)
    tasks = ev.tasks.head(args.episodes)
    runtime = ev.runtime(args.policy)
    if runtime.mode != "map":
        raise SystemExit(f"{args.policy}: a {runtime.mode}-mode artifact places no goal on a map (train.mode: map does)")
    frame_true, frame_map = frame_poses(p, runtime)
    odometer = (p.map.odometry_noise, p.map.seed)
    batch = min(p.evaluate.batch, len(tasks))
    proxy = ev.goals_proxy()
    runs = {}
    variants = [("as shipped", None), ("the most similar frame alone", most_similar_placement()),
                ("placed by the truth", true_placement(tasks, batch, frame_true, frame_map))]
    if overrides:
        variants.insert(1, ("as shipped, " + ", ".join(f"{k} {v}" for k, v in overrides.items()), placement_with(overrides)))
    for name, tracker in variants:
        policy = checkpoint_policy(runtime, name, odometer, **({"tracker": tracker} if tracker else {}))
        t0 = time.perf_counter()
        runs[name] = run_episodes(ev.world, p, tasks, policy, proxy, ev.goal_images).episodes
        print(f"{name}: {time.perf_counter() - t0:.0f} s", file=sys.stderr)

    lines = [f"# Goal placement ({p.world.name}, {args.policy})", "",
             f"Machine: {describe_machine()}. {len(tasks)} episodes of the evaluation (evaluate.seed {p.evaluate.seed}), "
             f"success within {p.evaluate.success_distance:g} m and {p.evaluate.success_heading_deg:g} deg in "
             f"{p.evaluate.max_steps} steps.", "",
             "| goals placed | SR | STL | goal placement error median / p90 | goals placed over 0.5 m off "
             "| localization error median |",
             "|---|---|---|---|---|---|"]
    for name, df in runs.items():
        s, e = summarize(df), df["goal_map_error_m"]
        lines.append(f"| {name} | {s['success_rate']:.1%} | {s['stl']:.1%} | {e.median():.2f} / {e.quantile(0.9):.2f} m | "
                     f"{(e > 0.5).mean():.1%} | {s['localization_error_median_m']:.2f} m |")
    shipped = runs["as shipped"]
    bins = pd.cut(shipped["goal_map_error_m"], ERROR_BINS, right=False)
    by = shipped.groupby(bins, observed=False)["success"].agg(["mean", "size"])
    lines += ["", "The shipped run's success by how far its goal was placed from the true goal:", "",
              "| " + " | ".join(f"{b.left:g}-{b.right:g} m" if math.isfinite(b.right) else f"over {b.left:g} m"
                                for b in by.index) + " |",
              "|" + "---|" * len(by),
              "| " + " | ".join("-" if n == 0 else f"{m:.0%} ({n})" for m, n in zip(by["mean"], by["size"])) + " |"]
    publish(lines, args.out, args.readme, "goal-placement")


if __name__ == "__main__":
    main()
