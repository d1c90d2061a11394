"""train: goal-conditioned TD3+BC with hindsight relabelling on the offline shards.

Reads data/emb, data/traj, data/goals and data/distance (image features are embedded by the
distance embedding, and every checkpoint carries it in front of the actor); writes
data/train/checkpoints/step_XXXXXX/ (minav-policy directories, every train.save_every steps
and at the end; last, complete.json lists them: the set is the finished run's), training
curves under dvclive/train and metrics/train.json. The behaviour-cloning baseline (--bc, or
beside the policy with --with-bc, the pipeline's stage) writes the same under data/train_bc/,
dvclive/train_bc and metrics/train_bc.json; side by side it runs in
a spawned single-threaded process on the second core, and both runs give the weights they give
alone (everything in them is seeded).

Profiles. Paper (GPU laptop): batch_size 1024, 50,000 steps, save_every 1000 (sizes unstated).
CPU default (params.yaml / TrainConfig): batch_size 256, 10,000 steps, save_every 1000,
3 x 256 MLPs, tau 0.02, the paper's raw actor loss, one thread, bf16 autocast where the CPU has it.
"""

from __future__ import annotations

import shutil
import sys
import time
from pathlib import Path
from typing import Annotated

import typer

from stages.common import DISTANCE_DIR, params_of, require_writable, stage, usable_cores, worker_pool, write_metrics

RUNS = {  # run name -> (checkpoints, curves, metrics)
    "td3bc": (Path("data/train/checkpoints"), Path("dvclive/train"), Path("metrics/train.json")),
    "bc": (Path("data/train_bc/checkpoints"), Path("dvclive/train_bc"), Path("metrics/train_bc.json")),
}
CHECKPOINTS, CURVES, METRICS = RUNS["td3bc"]


def checkpoint_dir(step: int, checkpoints: Path = CHECKPOINTS) -> Path:
    return checkpoints / f"step_{step:06d}"


def policy_meta(params, data) -> dict:
    """What deployment needs beside the weights that training fixes (see docs/interfaces.md): the
    robot's ranges, rates, smoothing and guard, the camera image the frames were fitted to and how,
    as on a robot without params.yaml (minav_core/drivers/settings.py), a map-mode policy's map.
    The run-time settings (arrival, localizer, waypoints) are attached by ship (minav_core/ship.py)."""
    cfg = params.train
    return {
        "mode": data.mode,
        "reward": cfg.reward,
        "encoder": data.encoder,
        "thresholds": {"reward": data.reward_threshold, "success": data.success_threshold,
                       "similarity_frames": cfg.similarity_frames,
                       "gt_distance": cfg.gt_distance, "gt_heading_deg": cfg.gt_heading_deg},
        "robot": params.robot.model_dump(),
        "camera": params.camera.model_dump(),
        "fit": params.ingest.fit,
        "world": params.world.name,
        "state_norm": data.state_norm,
        "center": None if data.center is None else data.center.cpu(),
        "shards": data.shards,
        **({} if data.mode != "map" else {
            "map": {"bank": data.bank.cpu(), "poses": data.pose.cpu(),
                    "thumbs": None if data.thumbs is None else data.thumbs.cpu()}}),
    }


@stage
def main(params: Path = Path("params.yaml"),
         bc: Annotated[bool, typer.Option(help="behaviour-cloning baseline only: the same actor and data, RL term off "
                                               "(-> data/train_bc/, metrics/train_bc.json)")] = False,
         with_bc: Annotated[bool, typer.Option(help="the policy and the behaviour-cloning baseline, side by side "
                                                    "in a process of its own when a second core is free")] = False) -> None:
    """Train the policy (and/or its BC baseline); save checkpoints, curves and metrics/train.json."""
    if bc and with_bc:
        raise ValueError("--bc trains the baseline alone, --with-bc beside the policy: give one")
    if not with_bc:
        return train_run(params, bc)
    if usable_cores() < 2:
        train_run(params, bc=False)
        return train_run(params, bc=True)
    with worker_pool(1) as pool:  # both single-threaded and seeded: the runs of one process in turn
        baseline = pool.submit(train_run, params, True, False)
        train_run(params, bc=False)
        baseline.result()


def train_run(params: Path, bc: bool, progress: bool = True) -> None:
    """One training run: the policy (TD3+BC) or, with bc, its behaviour-cloning baseline."""
    import torch
    from dvclive import Live
    from tqdm import tqdm

    from minav_core.checkpoint import save_policy
    from minav_core.checkpoint_set import mark_complete, mark_incomplete
    from minav_core.choice import CriticChoice
    from minav_core.dataset import load_offline_data
    from minav_core.device import resolve_device
    from minav_core.distance import embed_features, load_embedding
    from minav_core.policy import with_embedding
    from minav_core.relabel import HindsightSampler
    from minav_core.td3bc import TD3BC, TrainingDiverged, train_loop

    p = params_of(params)
    # behaviour cloning imitates each recorded a_t: one-step transitions whatever train.n_step
    cfg = p.train.model_copy(update={"actor_loss": "normalized", "alpha": 0.0, "n_step": 1}) if bc else p.train
    checkpoints, curves, metrics_path = RUNS["bc" if bc else "td3bc"]
    require_writable(checkpoints, curves, metrics_path)
    name = "train-bc" if bc else "train"
    device = resolve_device(cfg.device, "train.device")
    if device.type == "cpu" and cfg.threads:
        torch.set_num_threads(cfg.threads)
    data = load_offline_data(p).to(device)
    embedding = load_embedding(DISTANCE_DIR, device) if data.mode == "image" else None
    obs_feat = None if embedding is None else embed_features(embedding, data.feat)
    sampler = HindsightSampler(data, cfg, obs_feat=obs_feat)
    trainer = TD3BC(cfg, sampler.obs_feat.shape[1], device)
    meta = policy_meta(p, data)

    mark_incomplete(checkpoints)  # before clearing: a kill mid-way leaves an unfinished set, not a damaged finished one
    shutil.rmtree(checkpoints, ignore_errors=True)  # checkpoints of an earlier run are stale
    checkpoints.mkdir(parents=True)
    saved: list[Path] = []

    def save(step: int) -> None:
        policy = trainer.actor if embedding is None else with_embedding(trainer.actor, embedding)
        if cfg.candidates and not trainer.bc_only:  # the critic chooses among candidates at run time
            speeds = (p.robot.vx_max, p.robot.vy_max) if cfg.choice_toward_goal else None
            policy = CriticChoice(policy, trainer.critic, cfg.candidates, cfg.seed,
                                  tie=1 - cfg.gamma ** cfg.choice_tie_steps, goal_speeds=speeds)
        saved.append(save_policy(checkpoint_dir(step, checkpoints), policy, {**meta, "step": step}))

    live = Live(str(curves), save_dvc_exp=False, dvcyaml=None)

    def log(step: int, stats: dict) -> None:
        live.step = step
        for key in ("critic_loss", "actor_loss", "bc_mse", "q_mean", "saturated", "lr"):
            live.log_metric(key, stats[key])
        live.make_summary()
        bar.set_postfix(critic=f"{stats['critic_loss']:.4f}", q=f"{stats['q_mean']:.3f}", sat=f"{stats['saturated']:.2f}")

    precision = "bf16" if trainer.bf16 else "fp32"
    features = "raw features" if embedding is None else f"distance embedding {data.feature_dim} -> {obs_feat.shape[1]}"
    print(f"{name}: {data.n_frames} frames in {data.n_episodes} episodes, {data.goal_index.numel()} goals, "
          f"mode={data.mode}, reward={cfg.reward}, {features}, {device.type}/{precision}", file=sys.stderr)
    t0 = time.perf_counter()
    with tqdm(total=cfg.steps, desc=name, unit="step", file=sys.stderr, mininterval=1.0,
              disable=not progress) as bar:
        try:
            stats = train_loop(trainer, sampler.sample, cfg.steps, save_every=cfg.save_every, log_every=cfg.log_every,
                               on_log=log, on_save=save, progress=bar.update)
        except TrainingDiverged as exc:
            live.end()
            last = saved[-1] if saved else "none"
            print(f"error: {exc}; last good checkpoint: {last}", file=sys.stderr)
            raise SystemExit(1) from None
    seconds = time.perf_counter() - t0
    mark_complete(checkpoints, saved)  # last in the checkpoints directory: the set is the finished run's
    live.end()

    metrics = {
        "steps": trainer.step,
        "steps_per_s": trainer.step / seconds,
        "train_seconds": seconds,
        "critic_loss": stats["critic_loss"],
        "actor_loss": stats["actor_loss"],
        "bc_mse": stats["bc_mse"],
        "q_mean": stats["q_mean"],
        "q_std": stats["q_std"],
        "q_min": stats["q_min"],
        "q_max": stats["q_max"],
        "saturated_fraction": stats["saturated"],
        "checkpoints": len(saved),
    }
    write_metrics(metrics_path, metrics)
    print(f"{name}: {trainer.step} steps in {seconds:.1f} s ({metrics['steps_per_s']:.1f} steps/s, {device.type}/{precision}); "
          f"critic {stats['critic_loss']:.4f}, actor {stats['actor_loss']:.3f}, Q {stats['q_mean']:.3f}, "
          f"saturated {100 * stats['saturated']:.1f}%; {len(saved)} checkpoints in {checkpoints}", file=sys.stderr)
