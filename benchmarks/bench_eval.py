"""Evaluation batching and FQE cost, measured side by side in one run.

    python benchmarks/bench_eval.py --part eval   # batched vs one robot at a time, same episodes
    python benchmarks/bench_eval.py --part fqe    # FQE over all checkpoints vs training time
    python benchmarks/bench_eval.py --part stage --goals 4 --rounds 3   # the stage's policies: in turn vs side by side
    python benchmarks/bench_eval.py --part fqe-stage --rounds 3           # fqe-select's FQE: in one process vs shared out
    python benchmarks/bench_eval.py --part choice --threads 1             # the critic's choice: one pass vs passes of rows
    python benchmarks/bench_eval.py               # eval and fqe

Run from a repository root whose data/ holds the offline data (after `dvc repro
filter-goals`); params.yaml gives the world, encoder, train, fqe and evaluate settings.

eval: the evaluation's episodes (evaluate.goals x evaluate.starts, or the first --episodes)
run three ways with the same policy: (a) batched, evaluate.batch simulators stepped together
and their frames encoded in one batch per step (what the evaluate stage does); (b) the same
evaluator one robot at a time (batch 1); (c) the deployment path, `Navigator.act` on a
`SimRobot`, one frame per call. The policy is --policy (default data/select/policy when it
exists, else a freshly initialised actor on params.encode's encoder: untrained, so most
episodes run to max_steps and the three variants do the same work).

stage: the evaluate stage's policies (data/select/policy and, with evaluate.baselines, the BC
baseline's last checkpoint, random and, for a map policy, pure pursuit: `policy_specs`) on --goals x
evaluate.starts episodes, through `minav_core.eval_runner.run_policies` in one process and
with their chunks shared out over the usable cores, rounds interleaved; prints each way's median
wall time, their ratio and whether the episodes are the same.

choice: the critic's choice of --policy (default data/select/policy) for evaluate.batch
observations (random embedded features) among its candidates, timed as one critic pass over all
observations x candidates (`TwinCritic.q_obs` on repeated rows, as before) and as
`CriticChoice.act` does it (`q_candidates` in passes of `choice.CANDIDATE_ROWS` rows), rounds
interleaved; prints the medians, their ratio and whether the chosen actions are the same.

fqe-stage: fqe-select's FQE of data/train/checkpoints (`minav_core.eval_runner.score_all`) in one
process and shared out over the usable cores, rounds interleaved (--fqe-steps / --anchor-steps
shorten it); prints each way's median wall time, their ratio and whether the scores are the same.

fqe: trains train.steps TD3+BC steps on data/ (checkpoint every train.save_every, the
trainer's API, into a temporary directory), then scores every checkpoint with FQE as
fqe-select does; prints both wall times and their ratio (the issue's budget: <= 0.25).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from minav_core.config import load_params

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import cpu_model  # noqa: E402


def _fresh_policy(params, directory: Path) -> Path:
    """An untrained actor on params.encode's encoder, saved as an artifact."""
    import json

    from minav_core.artifact_config import params_meta
    from minav_core.checkpoint import save_policy
    from minav_core.encoders import load_encoder
    from minav_core.td3bc import actor_spec
    from minav_core.policy import Actor

    encoder = load_encoder(params.encode)
    stats = Path("data/goals/stats.json")
    success = json.loads(stats.read_text())["success_threshold"] if stats.exists() else 0.75
    torch.manual_seed(0)
    actor = Actor(actor_spec(params.train, encoder.info["dim"]))
    image = params.model_copy(update={"train": params.train.model_copy(update={"mode": "image", "reward": "similarity"})})
    return save_policy(directory, actor, {**params_meta(image, success, success), "step": 0, "mode": "image",
                                          "encoder": encoder.info, "state_norm": None,
                                          "arrival": {"rule": "similarity", "distance": 0.5, "heading_deg": 45.0}})


def _navigator_loop(evaluator, policy_dir: Path, n: int) -> tuple[float, np.ndarray, np.ndarray]:
    """Episodes through Navigator + SimRobot, one frame per call (`minav navigate --robot sim`'s
    loop, each episode's own odometer and stream) -> (seconds, steps, declared arrival)."""
    from minav_core.deploy import Navigator
    from minav_core.drivers.navigate import navigate
    from minav_core.evaluate import run_steps
    from minav_core.sim.odometer import WheelOdometer
    from minav_core.sim.robot import SimRobot

    p, tasks = evaluator.params, evaluator.tasks
    nav = Navigator(policy_dir)
    nav.runtime.encoder = evaluator.encoder(nav.runtime.meta["encoder"])  # the same encoder object
    steps, declared = np.zeros(n, int), np.zeros(n, bool)
    t0 = time.perf_counter()
    with SimRobot(evaluator.world, p.robot, p.camera) as bot:
        for i in range(n):
            bot.batch.odometer = WheelOdometer(p.odometer, [[p.odometer.seed, tasks.seed, i]], 1.0 / p.robot.control_hz)
            bot.reset(tasks.start_pose[i])
            run = navigate(bot, nav, evaluator.goal_images[tasks.goal_id[i]], run_steps(p, tasks),
                           stream=int(tasks.streams([i])[0]))
            steps[i], declared[i] = run.steps, run.reached
    return time.perf_counter() - t0, steps, declared


def bench_eval(params, policy: Path | None, episodes: int | None) -> None:
    from minav_core.evaluate import Evaluator, PolicySpec, outcomes, run_steps

    evaluator = Evaluator(params)
    if episodes:
        t = evaluator.tasks
        k = min(episodes, len(t))
        evaluator.tasks = t.head(k)
    n = len(evaluator.tasks)
    with tempfile.TemporaryDirectory() as tmp:
        if policy is None:
            default = Path("data/select/policy")
            policy = default if default.exists() else _fresh_policy(params, Path(tmp) / "policy")
        spec = PolicySpec("policy", policy)
        evaluator.run(spec, batch=1)  # warm-up: encoder and renderer initialised once
        rows = []
        for label, batch in ((f"batched ({params.evaluate.batch} robots)", params.evaluate.batch), ("one at a time", 1)):
            res = evaluator.run(spec, batch=batch)
            df = res.episodes
            rows.append((label, res.seconds, int(df["steps"].sum()), outcomes(df)["declared"].to_numpy(),
                         df["steps"].to_numpy()))
        sec, steps, declared = _navigator_loop(evaluator, policy, n)
        rows.append(("Navigator, one frame per call", sec, int(steps.sum()), declared, steps))
    print(f"\nevaluation: {n} episodes, max {run_steps(params, evaluator.tasks)} steps, world {params.world.name}, camera "
          f"{params.camera.width}x{params.camera.height}, encoder {params.encode.model} at "
          f"{params.encode.input_height}x{params.encode.input_width}; policy {policy}")
    print(f"machine: {cpu_model()}, torch threads {torch.get_num_threads()}")
    print(f"{'variant':34s} {'seconds':>8s} {'robot-steps':>11s} {'steps/s':>8s} {'vs batched':>10s} {'declared':>8s}")
    base = rows[0][1]
    for label, sec, total, succ, _ in rows:
        print(f"{label:34s} {sec:8.2f} {total:11d} {total / sec:8.1f} {sec / base:9.2f}x {succ.mean():8.0%}")
    same = [np.array_equal(rows[0][4], r[4]) and np.array_equal(rows[0][3], r[3]) for r in rows[1:]]
    print(f"same outcomes (steps and success per episode) as batched: {same}")


def bench_fqe(params) -> None:
    from minav_core import fqe
    from minav_core.artifact_config import params_meta
    from minav_core.checkpoint import save_policy
    from minav_core.dataset import load_offline_data
    from minav_core.relabel import HindsightSampler
    from minav_core.device import resolve_device
    from minav_core.td3bc import TD3BC, train_loop

    device = resolve_device(params.train.device, "train.device")
    data = load_offline_data(params).to(device)
    cfg = params.train
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        trainer = TD3BC(cfg, data.feature_dim, device)
        sampler = HindsightSampler(data, cfg)
        meta = {**params_meta(params, data.reward_threshold, data.success_threshold), "mode": data.mode,
                "encoder": data.encoder, "state_norm": data.state_norm,
                "center": None if data.center is None else data.center.cpu()}
        if data.mode == "map":  # its map, as train saves it
            meta["map"] = {"bank": data.bank.cpu(), "poses": data.pose.cpu(),
                           "thumbs": None if data.thumbs is None else data.thumbs.cpu()}

        def save(step: int) -> None:
            save_policy(root / f"step_{step:06d}", trainer.actor, {**meta, "step": step})

        t0 = time.perf_counter()
        train_loop(trainer, sampler.sample, cfg.steps, save_every=cfg.save_every, log_every=cfg.log_every, on_save=save)
        train_s = time.perf_counter() - t0
        dirs = sorted(root.glob("step_*"))
        t0 = time.perf_counter()
        result = fqe.score_checkpoints(dirs, data, params)
        fqe_s = time.perf_counter() - t0
    k = len(dirs)
    fqe_steps = k * params.fqe.steps + params.fqe.anchor_steps
    print(f"\nFQE vs training on {data.n_frames} frames ({data.mode} mode, D={data.feature_dim}), device {device}, "
          f"bf16 {trainer.bf16}, torch threads {torch.get_num_threads()}, {cpu_model()}")
    print(f"training: {cfg.steps} steps (batch {cfg.batch_size}), {k} checkpoints: {train_s:.1f} s "
          f"({cfg.steps / train_s:.0f} steps/s)")
    print(f"FQE: {params.fqe.anchor_steps} anchor steps + {k} checkpoints x {params.fqe.steps} steps, batch "
          f"{params.fqe.batch_size}, {params.fqe.members} members, scored on {result.n_start_states} starts x "
          f"{result.n_eval_goals} goals: {fqe_s:.1f} s ({fqe_steps / result.seconds:.0f} FQE steps/s)")
    print(f"FQE / training time: {fqe_s / train_s:.3f} (budget 0.25)")
    print("scores: " + ", ".join(f"{d.name}={s:.4f}" for d, s in zip(dirs, result.scores)))


def _in_turn_vs_side_by_side(run, rounds: int) -> tuple[dict[int, list[float]], dict[int, object], int]:
    """Wall times of run(processes) with 1 and with the usable cores, rounds interleaved; the
    last result of each; the core count."""
    from minav_core.workers import usable_cores

    cores = usable_cores()
    times: dict[int, list[float]] = {1: [], cores: []}
    results: dict[int, object] = {}
    for _ in range(rounds):
        for processes in times:
            t0 = time.perf_counter()
            results[processes] = run(processes)
            times[processes].append(time.perf_counter() - t0)
    return times, results, cores


def _print_times(title: str, times: dict[int, list[float]], same: bool) -> None:
    import statistics

    print(f"\n{title}, {cpu_model()}")
    med = {k: statistics.median(v) for k, v in times.items()}
    for k, v in times.items():
        print(f"{'one process, in turn' if k == 1 else f'{k} processes side by side':28s} median {med[k]:7.1f} s "
              f"(rounds: {', '.join(f'{x:.1f}' for x in v)})")
    side = max(times)
    print(f"side by side / in turn: {med[side] / med[1]:.2f}x; same results: {same}")


def _params_copy(params_path: Path, tmp: str, **sections) -> Path:
    """params.yaml with some sections' keys overridden, written under tmp."""
    import yaml

    raw = yaml.safe_load(params_path.read_text())
    for section, values in sections.items():
        raw[section].update({k: v for k, v in values.items() if v})
    path = Path(tmp) / "params.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def bench_stage(params_path: Path, goals: int | None, rounds: int) -> None:
    from minav_core.checkpoint_set import BC_CHECKPOINTS, SELECTED, resolve_policy
    from minav_core.eval_runner import policy_specs, run_policies

    with tempfile.TemporaryDirectory() as tmp:
        path = _params_copy(params_path, tmp, evaluate={"goals": goals})
        cfg = load_params(path).evaluate
        runs = policy_specs(load_params(path), SELECTED, resolve_policy(BC_CHECKPOINTS))
        times, results, cores = _in_turn_vs_side_by_side(lambda k: run_policies(path, runs, k), rounds)
    same = all(results[1][n].episodes.equals(results[cores][n].episodes) for n in results[1])
    _print_times(f"evaluate stage, {len(runs)} policies x {cfg.goals * cfg.starts} episodes, {cores} usable cores, "
                 f"{rounds} rounds", times, same)


def bench_fqe_stage(params_path: Path, steps: int | None, anchor_steps: int | None, rounds: int) -> None:
    from minav_core.checkpoint_set import checkpoint_dirs
    from minav_core.eval_runner import score_all

    dirs = [d for _, d in checkpoint_dirs()]
    with tempfile.TemporaryDirectory() as tmp:
        path = _params_copy(params_path, tmp, fqe={"steps": steps, "anchor_steps": anchor_steps})
        cfg = load_params(path).fqe
        times, results, cores = _in_turn_vs_side_by_side(lambda k: score_all(path, dirs, k), rounds)
    same = (results[1].scores, results[1].losses) == (results[cores].scores, results[cores].losses)
    _print_times(f"fqe-select's FQE, {len(dirs)} checkpoints x {cfg.steps} steps after a {cfg.anchor_steps}-step anchor, "
                 f"{cores} usable cores, {rounds} rounds", times, same)


def bench_choice(params, policy: Path | None, rounds: int) -> None:
    import statistics

    from minav_core.checkpoint import load_policy
    from minav_core.choice import CANDIDATE_ROWS, CriticChoice
    from minav_core.policy import ACTION_DIM

    choice, _ = load_policy(policy or Path("data/select/policy"))
    if not isinstance(choice, CriticChoice):
        raise SystemExit(f"{policy}: the artifact carries no critic (train.candidates 0): nothing to time")
    b, n = params.evaluate.batch, choice.candidates + 1
    spec = choice.actor.spec
    obs = torch.randn(b, (spec.history + 1) * spec.feature_dim, generator=torch.Generator().manual_seed(0))

    @torch.no_grad()
    def one_pass() -> torch.Tensor:  # the choice as it was: every candidate row through q_obs at once
        z = choice.embed(obs)
        u = torch.rand(b, n, ACTION_DIM, generator=choice.gen) * 2 - 1
        u[:, 0] = choice.actor.act_embedded(z).float()
        rows = z[:, None].expand(b, n, z.shape[1]).reshape(b * n, -1)
        q = choice.critic.q_obs(rows, u.reshape(b * n, ACTION_DIM)).min(dim=0).values.view(b, n)
        return u[torch.arange(b), q.argmax(dim=1)]

    ways = {"one pass (q_obs)": one_pass, f"passes of {CANDIDATE_ROWS} rows": lambda: choice.act(obs)}
    times: dict[str, list[float]] = {k: [] for k in ways}
    chosen: dict[str, torch.Tensor] = {}
    for _ in range(rounds):
        for name, fn in ways.items():
            choice.reset_generator()
            t0 = time.perf_counter()
            for _ in range(10):
                chosen[name] = fn()
            times[name].append((time.perf_counter() - t0) / 10 * 1e3)
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"\ncritic's choice, {b} observations x {n} candidates, {cpu_model()}, {torch.get_num_threads()} thread(s), "
          f"{rounds} rounds of 10 calls")
    for k, v in times.items():
        print(f"{k:28s} median {med[k]:7.1f} ms (rounds: {', '.join(f'{x:.1f}' for x in v)})")
    first, second = ways
    print(f"passes / one pass: {med[second] / med[first]:.2f}x; same actions: {torch.equal(chosen[first], chosen[second])}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--params", type=Path, default=Path("params.yaml"))
    ap.add_argument("--part", choices=["eval", "fqe", "stage", "fqe-stage", "choice", "all"], default="all")
    ap.add_argument("--policy", type=Path, default=None, help="artifact for the eval and choice parts")
    ap.add_argument("--episodes", type=int, default=None, help="evaluate only the first N tasks")
    ap.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    ap.add_argument("--goals", type=int, default=None, help="stage part: evaluate.goals (default: params')")
    ap.add_argument("--rounds", type=int, default=3, help="stage, fqe-stage, choice parts: interleaved rounds")
    ap.add_argument("--fqe-steps", type=int, default=None, help="fqe-stage part: fqe.steps (default: params')")
    ap.add_argument("--anchor-steps", type=int, default=None, help="fqe-stage part: fqe.anchor_steps (default: params')")
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    params = load_params(args.params)
    if args.part == "stage":
        return bench_stage(args.params, args.goals, args.rounds)
    if args.part == "fqe-stage":
        return bench_fqe_stage(args.params, args.fqe_steps, args.anchor_steps, args.rounds)
    if args.part == "choice":
        return bench_choice(params, args.policy, args.rounds)
    if args.part in ("eval", "all"):
        bench_eval(params, args.policy, args.episodes)
    if args.part in ("fqe", "all"):
        bench_fqe(params)


if __name__ == "__main__":
    main()
