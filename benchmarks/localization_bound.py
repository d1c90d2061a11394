"""Where the image ladder fails, measured: how well the features localize, and what that allows.

    python benchmarks/localization_bound.py [--steps N] [--out benchmarks/results/localization.md] [--readme docs/studies.md]

Run from a repository root whose data/ holds simulator shards with poses and their
embeddings (after `dvc repro filter-goals`); params.yaml gives the world, train and evaluate
settings. Ground-truth poses are used here to measure, never to train the method.

1. Retrieval localization: each frame of the last sixth of the episodes takes the pose of
   its most similar frame (cosine of the centred embeddings) among the other episodes;
   position and heading error against its true pose.
2. Value ranking: a pose critic (state mode) and an image critic (image mode), both trained
   --steps on the true reward; Spearman of V(s, g) = min_j Q_j(s, pi(s, g), g) against minus
   the true distance over 4,000 random state-goal pairs.
3. What retrieval-quality localization allows: the pose policy of (2) evaluated on the
   evaluation's episodes twice, fed (a) the true poses, (b) the poses retrieved as in (1)
   (the current frames and the goal image alike).
4. Whether a good critic is enough: an image actor trained --steps against the frozen pose
   critic of (2) (privileged: it scores the image actor's actions on the true poses), with
   the trainer's raw actor loss; its SR, and on 4,096 training state-goal pairs the share of
   the pose actor's Q advantage over uniform random actions that its actions get,
   (Q_image - Q_random) / (Q_pose - Q_random), and how often it turns the same way.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import describe_machine, publish  # noqa: E402


def retrieval_error(feat: torch.Tensor, pose: torch.Tensor, ep_start: torch.Tensor) -> dict:
    from minav_core.relabel import yaw_difference

    episodes = torch.unique(ep_start)
    query = torch.isin(ep_start, episodes[-max(1, len(episodes) // 6):])
    best = (feat[query] @ feat[~query].T).argmax(dim=1)
    found, true = pose[~query][best], pose[query]
    err = torch.linalg.vector_norm(found[:, :2] - true[:, :2], dim=1)
    dyaw = torch.rad2deg(yaw_difference(found[:, 2], true[:, 2])).abs()
    return {"queries": int(query.sum()), "median_m": float(err.median()), "p90_m": float(err.quantile(0.9)),
            "within_0.5m": float((err < 0.5).float().mean()), "heading_median_deg": float(dyaw.median())}


def joint_obs(data, t: torch.Tensor, goal: torch.Tensor, history: int) -> torch.Tensor:
    """[stacked frames of t, goal frame] features, as the actor and critic read them."""
    from minav_core.relabel import stack_indices

    return torch.cat([data.feat[stack_indices(t, data.ep_start, history)].float().flatten(1), data.feat[goal].float()], 1)


def train(params, overrides: dict, steps: int, data=None):
    """A TD3BC trainer after `steps` updates on the train config with `overrides`, on `data`
    (default: the dataset that config loads); returns it, the data and the seconds taken."""
    from minav_core.dataset import load_offline_data
    from minav_core.relabel import HindsightSampler
    from minav_core.td3bc import TD3BC, train_loop

    p = params.model_copy(update={"train": params.train.model_copy(update={**overrides, "steps": steps})})
    data = load_offline_data(p) if data is None else data
    trainer = TD3BC(p.train, data.feature_dim, "cpu")
    t0 = time.perf_counter()
    train_loop(trainer, HindsightSampler(data, p.train).sample, steps, save_every=steps, log_every=p.train.log_every)
    return trainer, data, time.perf_counter() - t0


def value_ranking(trainer, data, history: int, pairs: int = 4000) -> float:
    from scipy.stats import spearmanr

    g = torch.Generator().manual_seed(0)
    t = torch.randint(data.n_frames, (pairs,), generator=g)
    goal = torch.randint(data.n_frames, (pairs,), generator=g)
    obs = joint_obs(data, t, goal, history)
    with torch.no_grad():
        v = trainer.critic.q_obs(obs, trainer.actor.act(obs)).min(dim=0).values
    dist = torch.linalg.vector_norm(data.pose[t, :2] - data.pose[goal, :2], dim=1)
    return float(spearmanr(v.numpy(), -dist.numpy()).statistic)


def image_actor_on_pose_critic(params, pose_tr, pose_data, image_data, steps: int):
    """Part 4: an image actor maximizing the frozen pose critic (same frames, same goals)."""
    from minav_core.relabel import HindsightSampler
    from minav_core.td3bc import TD3BC

    cfg = params.train.model_copy(update={"mode": "image", "reward": "ground_truth"})
    actor = TD3BC(cfg, image_data.feature_dim, "cpu").actor
    opt = torch.optim.AdamW(actor.parameters(), lr=cfg.lr_actor)
    critic, sampler, h = pose_tr.critic.requires_grad_(False), HindsightSampler(image_data, cfg), cfg.history

    def obs(data, t, goal):
        return joint_obs(data, t, goal, h)

    for _ in range(steps):
        t, _, goal = sampler.sample_indices(cfg.batch_size)
        a = actor.act(obs(image_data, t, goal))
        bc = (a - image_data.actions[t]).pow(2).sum(1).mean()
        loss = -critic.q_obs(obs(pose_data, t, goal), a, m=1)[0].mean() + cfg.bc_lambda * bc
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(actor.parameters(), cfg.grad_clip)
        opt.step()
    t, _, goal = HindsightSampler(image_data, cfg, seed=123).sample_indices(4096)
    with torch.no_grad():
        pose_obs = obs(pose_data, t, goal)
        a_image, a_pose = actor.act(obs(image_data, t, goal)), pose_tr.actor.act(pose_obs)
        a_random = torch.rand(a_pose.shape, generator=torch.Generator().manual_seed(0)) * 2 - 1
        q_image, q_pose, q_random = (float(critic.q_obs(pose_obs, a, m=1)[0].mean()) for a in (a_image, a_pose, a_random))
        same_turn = float((torch.sign(a_image[:, 2]) == torch.sign(a_pose[:, 2])).float().mean())
    return actor, {"q_image": q_image, "q_pose": q_pose, "q_random": q_random,
                   "advantage_share": (q_image - q_random) / max(q_pose - q_random, 1e-9), "same_turn": same_turn}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--params", type=Path, default=Path("params.yaml"))
    ap.add_argument("--steps", type=int, default=None, help="training steps of both critics (default train.steps)")
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/localization.md"))
    ap.add_argument("--readme", type=Path, default=None, help="also rewrite the localization block of this README")
    args = ap.parse_args()
    torch.set_num_threads(1)

    from minav_core.config import load_params
    from minav_core.deploy import embed_frames
    from minav_core.encoders import load_encoder
    from minav_core.evaluate import Evaluator, EvalPolicy, summarize
    from minav_core.policy import pose_features

    params = load_params(args.params)
    steps = args.steps or params.train.steps
    image_tr, image_data, image_s = train(params, {"mode": "image", "reward": "ground_truth"}, steps)
    loc = retrieval_error(image_data.feat.float(), image_data.pose.float(), image_data.ep_start)
    pose_tr, pose_data, pose_s = train(params, {"mode": "state", "reward": "ground_truth"}, steps)
    rho = {"pose": value_ranking(pose_tr, pose_data, params.train.history),
           "image": value_ranking(image_tr, image_data, params.train.history)}

    encoder, bank, bank_pose = load_encoder(params.encode), image_data.feat.float(), image_data.pose.float()
    norm = pose_data.state_norm
    image_actor, q = image_actor_on_pose_critic(params, pose_tr, pose_data, image_data, steps)

    def image_feats(frames, poses):
        return embed_frames(encoder, frames, image_data.center, "cpu").float()

    def actor_fn(actor):
        return lambda stack, goal: actor(stack.flatten(1).float(), goal.float()).numpy()

    def true_pose(frames, poses):
        return pose_features(torch.from_numpy(np.asarray(poses)), norm)

    def retrieved_pose(frames, poses):  # the pose of the most similar dataset frame
        return pose_features(bank_pose[(image_feats(frames, poses) @ bank.T).argmax(dim=1)], norm)

    runs = {"pose policy fed the true pose": (pose_tr.actor, true_pose),
            "pose policy fed the retrieved pose": (pose_tr.actor, retrieved_pose),
            "image actor trained on the pose critic": (image_actor, image_feats)}
    evaluator, sr = Evaluator(params), {}
    for name, (actor, feats) in runs.items():
        with torch.no_grad():
            policy = EvalPolicy(name, actor_fn(actor), feats, params.train.history)
            s = summarize(evaluator.run(policy, evaluator.goals_proxy()).episodes)
        sr[name] = (s["success_rate"], s["stl"], s["episodes"])

    enc = image_data.encoder
    lines = [
        "# Localization bound (benchmarks/localization_bound.py)", "",
        f"Machine: {describe_machine()}. World `{params.world.name}`, camera {params.camera.width} x "
        f"{params.camera.height} (fovy {params.camera.fovy:g}), encoder `{enc.get('id')}` ({enc.get('feature')}, "
        f"{image_data.feature_dim}-d), {image_data.n_frames} frames, {steps} training steps per critic "
        f"(pose {pose_s:.0f} s, image {image_s:.0f} s).", "",
        "| measure | value |", "|---|---|",
        f"| retrieval localization, median / p90 position error ({loc['queries']} held-out frames) | "
        f"{loc['median_m']:.2f} m / {loc['p90_m']:.2f} m |",
        f"| retrieval localization, share within 0.5 m / median heading error | {loc['within_0.5m']:.0%} / "
        f"{loc['heading_median_deg']:.1f} deg |",
        f"| Spearman V(s, g) vs -distance, pose critic | {rho['pose']:.2f} |",
        f"| Spearman V(s, g) vs -distance, image critic | {rho['image']:.2f} |",
    ] + [f"| {k}: SR / STL ({n} episodes) | {a:.0%} / {b:.0%} |" for k, (a, b, n) in sr.items()] + [
        f"| pose critic's mean Q on training pairs: image actor / pose actor / random actions | {q['q_image']:.3f} / "
        f"{q['q_pose']:.3f} / {q['q_random']:.3f} |",
        f"| image actor: share of the pose actor's Q advantage over random / turns the same way | "
        f"{q['advantage_share']:.0%} / {q['same_turn']:.0%} |", ""]
    publish(lines, args.out, args.readme, "localization")


if __name__ == "__main__":
    main()
