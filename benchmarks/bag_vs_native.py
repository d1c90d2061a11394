"""The same simulated robot-hours trained once as collected and once as a robot's ROS 2 bags.

    python benchmarks/bag_vs_native.py --workdir /tmp/bagbench            # seeds 0 1 2, both arms
    python benchmarks/bag_vs_native.py --workdir /tmp/bagbench --seeds 0  # one training seed
    python benchmarks/bag_vs_native.py --workdir /tmp/b1 --set map.closure_sigma_start=1 --out /tmp/b1.json

Two clones of this repository under --workdir share its DVC cache (so stages it already ran are
restored from the run-cache). `native` runs the default pipeline on params.yaml as it ships. `bag`
writes each of native's collected shards as the ROS 2 bag a robot records (JPEG frames at
--quality, /cmd_vel at smooth_hz, /odom from the shard's odometer readings:
minav_core/importers/bagwriter.py), then follows the README's real-robot step 2 on them:
profiles/robot.yaml with the bags under `ingest.shards` and the simulator's `robot`, then
`dvc repro`. The evaluate stage skips a policy trained on imported shards only (it cannot know
they came from the simulator); these did, so the bag arm is evaluated by the same stage with a
params copy that names them as the simulated shards they were written from (evaluate reads
nothing else of the shards). Per arm and `train.seed`, metrics/eval.json is kept under
--workdir; the summary goes to docs/results/bag_vs_native.json.
"""

from __future__ import annotations

import argparse
import copy
import json
import shutil
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from minav_core.collect import Exploration  # noqa: E402
from minav_core.config import Params, read_mapping  # noqa: E402
from minav_core.importers.bagwriter import write_exploration_bag  # noqa: E402
from minav_core.params_profile import merge  # noqa: E402
from minav_core.store import open_trajectory_shard  # noqa: E402
sys.path.insert(0, str(ROOT / "benchmarks"))
from clones import clone, head, keep_eval, parse_sets, profile, run, seed_means  # noqa: E402

FIGURES = ("success_rate", "stl", "false_stop_rate", "missed_stop_rate", "goal_map_error_median_m",
           "localization_error_median_m")
RESULT = ROOT / "docs/results/bag_vs_native.json"


def write_bags(native: Path, bag: Path, overlay: dict, quality: int) -> None:
    """native's collected shards -> the bags overlay's ingest.shards name, its topics and robot."""
    raw = read_mapping(native / "params.yaml", "params")
    merge(raw, overlay)
    params = Params.model_validate(raw)
    for name, entry in overlay["ingest"]["shards"].items():
        out = bag / entry["source"]
        if not out.exists():
            s = open_trajectory_shard(native / "data/traj" / f"{name}.zarr")
            data = Exploration(frames=s.frames[:], actions=s.actions, pose=s.pose, episode_ends=s.episode_ends,
                               odometry=s.odometry)
            tmp = out.with_name(name + ".tmp")
            shutil.rmtree(tmp, ignore_errors=True)
            write_exploration_bag(tmp, data, params, quality=quality)
            tmp.rename(out)
            print(f"wrote {out}: {len(s.actions)} frames", flush=True)


def robot_profile(native: Path) -> dict:
    """profiles/robot.yaml as the README's step 2 has a user edit it: their logs under ingest.shards,
    the robot that drove them (here the simulator's, as params.yaml ships it)."""
    overlay = read_mapping(ROOT / "profiles/robot.yaml", "params profile")
    shipped = Params.model_validate(read_mapping(native / "params.yaml", "params"))
    overlay["ingest"]["shards"] = {s.name: {"source": f"bags/{s.name}"} for s in shipped.collect.shards}
    overlay["robot"] = shipped.robot.model_dump()
    return overlay


def evaluate_bag(bag: Path, native: Path) -> None:
    """The evaluate stage on bag's policy, with params naming native's simulated shards (see above)."""
    raw = read_mapping(bag / "params.yaml", "params")
    raw["collect"]["shards"] = read_mapping(native / "params.yaml", "params")["collect"]["shards"]
    raw["ingest"]["shards"] = {}  # the same data, named as collected (names are unique across both)
    (bag / "params_eval.yaml").write_text(yaml.safe_dump(raw))
    run(["stages/python", "-m", "stages.cli", "evaluate", "--params", "params_eval.yaml"], bag)


def with_seed(sets: dict, seed: int) -> dict:
    overlay = copy.deepcopy(sets)
    merge(overlay, {"train": {"seed": seed}})
    return overlay


def summary(figures: dict[str, dict[int, dict]]) -> dict:
    mean = seed_means(figures, FIGURES)
    return {"per_seed": figures, "mean": mean,
            "bag_over_native_success": mean["bag"]["success_rate"] / mean["native"]["success_rate"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--workdir", type=Path, required=True)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--quality", type=int, default=90, help="JPEG quality of the bags' frames")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                    help="params.yaml keys (dotted) set in both arms, e.g. map.closure_sigma_start=1")
    ap.add_argument("--out", type=Path, default=RESULT, help="the summary's JSON file")
    args = ap.parse_args()
    sets = parse_sets(args.set)

    args.workdir.mkdir(parents=True, exist_ok=True)
    native, bag = clone(args.workdir / "native"), clone(args.workdir / "bag")
    figures: dict[str, dict[int, dict]] = {"native": {}, "bag": {}}
    for seed in args.seeds:
        profile(native, with_seed(sets, seed))
        run(["dvc", "repro"], native)
        if seed == args.seeds[0]:
            overlay = robot_profile(native)
            write_bags(native, bag, overlay, args.quality)
            profile(bag, overlay)
        profile(bag, with_seed(sets, seed))
        run(["dvc", "repro"], bag)
        evaluate_bag(bag, native)
        for arm, repo in (("native", native), ("bag", bag)):
            figures[arm][seed] = keep_eval(repo, args.workdir / f"{arm}-seed{seed}.json", f"{arm} seed {seed}", FIGURES)
    result = summary(figures) | {"seeds": args.seeds, "jpeg_quality": args.quality, "set": args.set,
                                 "commit": head(native)}
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps(result["mean"], indent=1))
    print(f"bag / native success rate: {result['bag_over_native_success']:.3f}")


if __name__ == "__main__":
    main()
