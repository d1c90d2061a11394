"""Navigation on a pose-graph map: the learner on map poses, localized by retrieval at run time.

    python benchmarks/map_policy.py [--steps N] [--odometry-noise 0.05]
                                    [--out benchmarks/results/map_policy.md] [--readme docs/studies.md]

Run from a repository root whose data/ holds simulator shards and their embeddings (after
`dvc repro filter-goals`); params.yaml gives the world, train and evaluate settings.

1. The map (minav_core/posegraph.py): the simulator's wheel odometry (each step's true motion,
   scaled by 1 + N(0, --odometry-noise) per component, plus a small additive noise) and the
   visual loop closures of the encoder's embeddings, optimized into one pose per frame. Its
   error is measured against the true poses after a rigid alignment (measurement only).
2. The map policy: the trainer in state mode on the map poses, rewarded where the map pose
   reaches the goal's (train.gt_distance, train.gt_heading_deg): no ground truth is used,
   only odometry and images.
3. At run time the goal image takes the map pose of its most similar recorded frame (cosine
   of the centred embeddings), and each frame either the same (retrieval) or the localizer's
   estimate (minav_core/localize.py, params.yaml's map settings: the odometer, simulated as in
   1, moves it and the most similar frames correct it); actions are the critic's choice among
   the actor's and train.candidates random ones, as the shipped policy's. Last, the shipped
   policy's goal: a waypoint map.lookahead metres along the map's path to the goal
   (minav_core/waypoints.py).
For reference, the pose policy trained on the true poses and reward (rung 1), fed the true
poses and, as the map policy, the retrieved true poses of the recorded frames (privileged).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from localization_bound import train  # noqa: E402
from machine import describe_machine, publish  # noqa: E402


def retrieval_policy(name: str, trainer, candidates: int, history: int, locate):
    """The trainer's critic's choice (or its actor alone at candidates 0) fed `locate(frames, poses)`
    (a TrackedMapPose is told the rows, restarted per chunk and asked for the goals)."""
    from minav_core.choice import CriticChoice
    from minav_core.evaluate import EvalPolicy, TrackedMapPose

    policy = CriticChoice(trainer.actor, trainer.critic, candidates) if candidates else trainer.actor
    reset = getattr(policy, "reset_generator", None)

    def act(stack, goal):
        with torch.no_grad():
            return policy(stack.flatten(1).float(), goal.float()).numpy()

    def reseed(k: int) -> None:
        if reset is not None:
            reset(stream=k)
        if isinstance(locate, TrackedMapPose):
            locate.reseed(k)

    tracked = isinstance(locate, TrackedMapPose)
    return EvalPolicy(name, act, locate, history, reseed=reseed,
                      rows=locate.rows if tracked else None, goal=locate.goal if tracked else None)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--params", type=Path, default=Path("params.yaml"))
    ap.add_argument("--steps", type=int, default=None, help="training steps of each policy (default train.steps)")
    ap.add_argument("--odometry-noise", type=float, default=0.05, help="relative noise of each odometry component")
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/map_policy.md"))
    ap.add_argument("--readme", type=Path, default=None, help="also rewrite the map-policy block of this README")
    args = ap.parse_args()
    torch.set_num_threads(1)

    from minav_core import posegraph
    from minav_core.config import load_params
    from minav_core.dataset import fit_state_norm, load_offline_data
    from minav_core.deploy import embed_frames
    from minav_core.encoders import load_encoder
    from minav_core.evaluate import Evaluator, TrackedMapPose, summarize
    from minav_core.localize import MapLocalizer
    from minav_core.policy import pose_features
    from minav_core.waypoints import Waypoints

    params = load_params(args.params)
    steps, cfg = args.steps or params.train.steps, params.train
    image = load_offline_data(params.model_copy(update={"train": cfg.model_copy(update={"mode": "image",
                                                                                        "reward": "ground_truth"})}))
    t0 = time.perf_counter()
    odometry = posegraph.simulated_odometry(image.pose, image.track_end, args.odometry_noise, seed=cfg.seed)
    graph = posegraph.build_map(image.feat, image.ep_start, image.ep_end, odometry, params.map, image.track_end)
    map_s = time.perf_counter() - t0
    err = posegraph.aligned_errors(graph.poses, image.pose)
    pair = graph.closures
    closure_m = (image.pose[pair[:, 0], :2] - image.pose[pair[:, 1], :2]).double().norm(dim=1)

    state = {"mode": "state", "reward": "ground_truth"}
    true_tr, true_data, true_s = train(params, state, steps)
    map_pose = graph.poses.float()
    map_norm = fit_state_norm(map_pose.numpy())
    map_data = replace(true_data, pose=map_pose, feat=pose_features(map_pose, map_norm), state_norm=map_norm)
    map_tr, _, map_s_train = train(params, state, steps, data=map_data)

    encoder, bank = load_encoder(params.encode), image.feat.float()

    def embed(frames):
        return embed_frames(encoder, frames, image.center).float()

    def nearest(frames):  # index of the most similar recorded frame
        return (embed(frames) @ bank.T).argmax(dim=1)

    def on(poses, norm):
        return lambda frames, _: pose_features(poses[nearest(frames)], norm)

    def tracked(poses, norm, waypoints=None):  # the localizer on `poses`, with the simulated odometer
        return TrackedMapPose(embed, lambda n: MapLocalizer(bank, poses, n, params.map),
                              lambda est: pose_features(est.float(), norm), args.odometry_noise, params.map.seed,
                              waypoints=waypoints)

    runs = {
        "pose policy fed the true pose (rung 1)":
            (true_tr, lambda f, p: pose_features(torch.from_numpy(np.asarray(p)), true_data.state_norm)),
        "pose policy fed the retrieved true pose (privileged)": (true_tr, on(image.pose.float(), true_data.state_norm)),
        "pose policy on the true poses, localized (privileged)": (true_tr, tracked(image.pose.float(), true_data.state_norm)),
        "map policy fed the retrieved map pose (odometry + images)": (map_tr, on(map_pose, map_norm)),
        "map policy, localized: odometry + retrieval (odometry + images)": (map_tr, tracked(map_pose, map_norm)),
        f"map policy, localized, waypoints {params.map.lookahead:g} m along the map's paths (odometry + images)":
            (map_tr, tracked(map_pose, map_norm, Waypoints(map_pose, params.map))),
    }
    evaluator, rows = Evaluator(params), []
    for name, (trainer, locate) in runs.items():
        policy = retrieval_policy(name, trainer, cfg.candidates, cfg.history, locate)
        s = summarize(evaluator.run(policy, evaluator.goals_proxy()).episodes)
        rows.append(f"| {name} | {s['success_rate']:.1%} / {s['stl']:.1%} | {s['episodes']} |")
        print(rows[-1], flush=True)

    lines = [
        "# Navigation on a pose-graph map (benchmarks/map_policy.py)", "",
        f"Machine: {describe_machine()}. World `{params.world.name}`, {image.n_frames} frames in {image.n_episodes} "
        f"episodes, encoder `{image.encoder.get('id')}`; odometry noise {args.odometry_noise:.0%} per component; "
        f"{steps} training steps per policy (true poses {true_s:.0f} s, map {map_s_train:.0f} s), "
        f"{cfg.candidates} candidates in the critic's choice.", "",
        f"Map: {pair.shape[0]} loop closures (true distance median {float(closure_m.median()):.2f} m, "
        f"{float((closure_m > 1).double().mean()):.1%} over 1 m), {graph.unplaced_episodes} episodes without one; "
        f"frames a median {float(err.median()):.2f} m (p90 {float(err.quantile(0.9)):.2f} m) from the truth "
        f"after a rigid alignment; built in {map_s:.0f} s.", "",
        "| policy | SR / STL | episodes |", "|---|---|---|", *rows, ""]
    publish(lines, args.out, args.readme, "map-policy")


if __name__ == "__main__":
    main()
