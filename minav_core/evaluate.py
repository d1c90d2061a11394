"""Batched image-goal navigation episodes in simulation, run the way a robot runs the policy.

Tasks (`make_tasks`, one task set per seed: evaluate.seed tunes, evaluate.heldout_seed
reports): `evaluate.goals` goal poses at least `evaluate.goal_clearance` metres from walls and
obstacles, each with `evaluate.starts` start poses at least `evaluate.min_start_distance` of
shortest path away. Goal images are rendered at the goal poses.

Episodes run in chunks of `evaluate.batch` robots on one `SimBatch`. Each robot has its own
wheel odometer (sim/odometer.py, seeded by the task set and episode) and its own random
stream (the critic's candidates, a random baseline's commands), so an episode is the same
whichever chunk, process or batch size runs it, and the same as `minav navigate --robot sim`
on that task. Per policy step t = 0, 1, ...: every active robot's frame is rendered and, with
its odometry of the last step, given to its policy (`NavigatorPolicy`: the artifact's own run
time, `deploy.BatchNavigator`); a robot whose policy declares arrival stops there and then
the ground truth is asked: success = within evaluate.success_distance and
evaluate.success_heading_deg of the goal at that step. The others execute their command.
An episode ends at its declaration or after the step limit (`episode_limit`).

Measured beside it, never fed to the policy: the first step at which the truth puts the robot
at the goal (`passthrough_success_rate`: the goal was passed through, a privileged diagnostic)
and, for map policies, where their errors lie (`map_errors`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd
import torch

from minav_core import navmetrics
from minav_core.arrival import ArrivalRule
from minav_core.checkpoint import read_config
from minav_core.config import Params
from minav_core.controllers import LearnedController, PursuitController, RandomController
from minav_core.deploy import BatchNavigator, PolicyRuntime, encoder_config
from minav_core.encoders import FrameEncoder, load_encoder
from minav_core.policy import pose_features
from minav_core.posegraph import compose, fit_rigid
from minav_core.relabel import pose_reached
from minav_core.sim.odometer import WheelOdometer
from minav_core.sim.robot import SimBatch
from minav_core.sim.world import World

STOP = np.array([-1.0, 0.0, 0.0], dtype=np.float32)  # a_x = -1 is standstill
PER_STEP = ("traj", "est")  # chunk arrays [steps + 1, n, 3]; the others are [n, ...]
PAPER_LIMITS = {"simple": 40, "standard": 60, "complex": 80}  # policy steps: the paper's 20 / 30 / 40 s at 2 Hz


@dataclass
class EvalTasks:
    goal_id: np.ndarray  # int [E]
    goal_pose: np.ndarray  # [E, 3]
    start_pose: np.ndarray  # [E, 3]
    shortest: np.ndarray  # [E] metres, the shortest path from start to goal for the robot's disk
    goal_poses: np.ndarray  # [G, 3] the distinct goals (goal_pose = goal_poses[goal_id])
    seed: int = 0  # the task set's seed: with the episode index it seeds each episode's draws

    def __len__(self) -> int:
        return len(self.goal_id)

    def head(self, n: int | None) -> EvalTasks:
        """The first n tasks (None: all); goal_poses stays whole, so goal_id still indexes it."""
        if n is None or n >= len(self):
            return self
        return EvalTasks(self.goal_id[:n], self.goal_pose[:n], self.start_pose[:n], self.shortest[:n], self.goal_poses,
                         self.seed)

    def streams(self, episodes: np.ndarray) -> np.ndarray:
        """Each episode's own random stream (uint32) from the task set's seed and its index."""
        return np.array([np.random.SeedSequence([self.seed, int(e)]).generate_state(1)[0] for e in episodes], np.int64)


@dataclass
class ChunkResult:
    index: int  # chunk k holds tasks [k * batch, (k + 1) * batch)
    part: dict  # per-episode arrays of its tasks (traj: [steps + 1, n, 3])
    seconds: float


@dataclass
class EvalResult:
    episodes: pd.DataFrame  # one row per episode
    trajectories: list[np.ndarray] = field(default_factory=list)  # poses [steps+1, 3] per episode
    seconds: float = 0.0  # wall time of the episodes (tasks and loading excluded)


# ---------------------------------------------------------------- tasks
def make_tasks(world: World, params: Params, seed: int | None = None) -> EvalTasks:
    """The task set of `seed` (default: evaluate.seed, the tuning set)."""
    cfg = params.evaluate
    seed = cfg.seed if seed is None else seed
    rng = np.random.default_rng(seed)
    goals = world.sample_free_poses(rng, cfg.goals, clearance=max(cfg.goal_clearance, params.robot.radius))
    starts, shortest = [], []
    for g in goals:
        found = np.zeros((0, 3)), np.zeros(0)
        for _ in range(20):
            cand = world.sample_free_poses(rng, 32 * cfg.starts, clearance=params.robot.radius)
            d = np.asarray(world.shortest_path_length(cand[:, :2], np.broadcast_to(g[:2], (len(cand), 2)),
                                                      clearance=params.robot.radius))
            ok = np.isfinite(d) & (d >= cfg.min_start_distance)
            found = np.concatenate([found[0], cand[ok]]), np.concatenate([found[1], d[ok]])
            if len(found[1]) >= cfg.starts:
                break
        if len(found[1]) < cfg.starts:
            raise ValueError(f"evaluate.min_start_distance: fewer than {cfg.starts} starts found {cfg.min_start_distance:g} m "
                             f"or more from the goal at ({g[0]:.2f}, {g[1]:.2f}) in world {world.name}")
        starts.append(found[0][:cfg.starts])
        shortest.append(found[1][:cfg.starts])
    goal_id = np.repeat(np.arange(cfg.goals), cfg.starts)
    return EvalTasks(goal_id, goals[goal_id], np.concatenate(starts), np.concatenate(shortest), goals, seed)


def episode_limit(params: Params, tasks: EvalTasks) -> int:
    """evaluate.max_steps, or with auto the paper's limit of a built-in world, elsewhere twice the
    longest task's shortest path at full speed."""
    limit = params.evaluate.max_steps
    if limit != "auto":
        return int(limit)
    if params.world.name in PAPER_LIMITS:
        return PAPER_LIMITS[params.world.name]
    return int(math.ceil(2 * tasks.shortest.max() / params.robot.vx_max * params.robot.control_hz))


def run_steps(params: Params, tasks: EvalTasks) -> int:
    """Steps an episode may run: the limit, or the longer comparison limit scored beside it."""
    return max(episode_limit(params, tasks), params.evaluate.compare_steps)


# ---------------------------------------------------------------- the policies
@dataclass(frozen=True)
class PolicySpec:
    """What to run: an artifact (None: the random baseline on `arrival_from`'s run time) with a
    controller (learned | random | pursuit), and the arrival rule config.json `arrival` of
    another artifact or of params (`arrival`: a dict) when its own has none or must not count;
    likewise `localizer` and `unblock` (config.json's, minav_core/ship.py) for an unshipped checkpoint."""

    name: str
    artifact: Path
    controller: str = "learned"
    arrival: dict | None = None
    localizer: dict | None = None
    unblock: dict | None = None

    def key(self) -> tuple:
        """A hashable identity (the arrival rule and localizer settings are dicts)."""
        return (self.name, str(self.artifact), self.controller, tuple(sorted((self.arrival or {}).items())),
                tuple(sorted((self.localizer or {}).items())), tuple(sorted((self.unblock or {}).items())))


class NavigatorPolicy:
    """An artifact run exactly as on a robot (deploy.BatchNavigator), batched over a chunk."""

    privileged = False

    def __init__(self, runtime: PolicyRuntime, controller: Callable[[int], object], arrival: ArrivalRule | None):
        self.runtime, self.controller, self.arrival = runtime, controller, arrival
        self.nav: BatchNavigator | None = None

    def goal_features(self, images: np.ndarray, poses: np.ndarray) -> torch.Tensor:
        return self.runtime.goal_features(images)

    def begin(self, streams: np.ndarray, goal_feat: torch.Tensor) -> None:
        n = len(streams)
        self.nav = BatchNavigator(self.runtime, n, self.controller(n), self.arrival)
        self.nav.reset(np.arange(n), streams)
        self.nav.set_goals(np.arange(n), goal_feat)

    def step(self, rows: np.ndarray, frames: np.ndarray, odometry: np.ndarray | None,
             poses: np.ndarray, goals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.nav.act(rows, self.runtime.features(frames), odometry)

    def map_poses(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(estimates [n, 3], the goals' map poses [n, 3]) in map axes (None: no map)."""
        if self.nav is None or self.nav.localizer is None:
            return None
        return self.nav.localizer.estimate.numpy().copy(), self.nav.goal_map.numpy().copy()


class StatePolicy:
    """Diagnostic with privileges: a state-mode checkpoint fed the true poses, stopped by the
    truth (an oracle stop). Its figures are never the result."""

    privileged = True

    def __init__(self, runtime: PolicyRuntime, params: Params):
        norm = runtime.meta["state_norm"]  # required of a state-mode config.json
        self.runtime, self.norm, self.cfg = runtime, norm, params.evaluate
        self.controller: LearnedController | None = None
        self.stack: torch.Tensor | None = None

    def goal_features(self, images: np.ndarray, poses: np.ndarray) -> torch.Tensor:
        return pose_features(torch.from_numpy(np.asarray(poses)), self.norm)

    def begin(self, streams: np.ndarray, goal_feat: torch.Tensor) -> None:
        self.controller = LearnedController(self.runtime.policy, len(streams))
        self.controller.start(np.arange(len(streams)), streams)
        self.goal, self.stack = goal_feat, None

    def step(self, rows, frames, odometry, poses, goals) -> tuple[np.ndarray, np.ndarray]:
        x = pose_features(torch.from_numpy(np.asarray(poses)), self.norm)
        r = torch.from_numpy(rows)
        if self.stack is None:
            self.stack = x[:, None].repeat(1, self.runtime.history, 1)
        else:
            self.stack[r] = torch.cat([self.stack[r, 1:], x[:, None]], dim=1)
        commands = self.controller.command(rows, self.stack[r], self.goal[r])
        there = pose_reached(torch.from_numpy(poses), torch.from_numpy(goals), self.cfg.success_distance,
                             self.cfg.success_heading_deg).numpy()
        return commands, there

    def map_poses(self) -> None:
        return None


# ---------------------------------------------------------------- the episodes
def _run_chunk(sim: SimBatch, params: Params, policy, tasks: EvalTasks, idx: np.ndarray, n_real: int,
               goal_feat: torch.Tensor) -> dict:
    """The episodes of tasks idx (padded to the batch: rows >= n_real never act)."""
    cfg, n, steps = params.evaluate, sim.n, run_steps(params, tasks)
    sim.reset(tasks.start_pose[idx])
    sim.odometer = WheelOdometer(params.odometer, [[params.odometer.seed, tasks.seed, int(e)] for e in idx],
                                 1.0 / params.robot.control_hz)
    policy.begin(tasks.streams(idx), goal_feat)
    goal_pose = tasks.goal_pose[idx]
    traj = np.zeros((steps + 1, n, 3))
    est = None if policy.map_poses() is None else np.full((steps + 1, n, 3), np.nan)
    active = np.arange(n) < n_real
    declared, first_there = np.full(n, -1), np.full(n, -1)
    success = np.zeros(n, bool)
    for t in range(steps + 1):
        rows = np.flatnonzero(active)
        frames, poses = sim.observe(rows), sim.poses  # finished robots are not rendered
        traj[t] = poses
        there = pose_reached(torch.from_numpy(poses[rows]), torch.from_numpy(goal_pose[rows]), cfg.success_distance,
                             cfg.success_heading_deg).numpy()
        first_there[rows[there & (first_there[rows] < 0)]] = t
        odometry = None if t == 0 else sim.odometry[rows]
        commands, arrived = policy.step(rows, frames, odometry, poses[rows], goal_pose[rows])
        if est is not None:
            est[t] = policy.map_poses()[0]
        stop = rows[arrived]
        declared[stop], success[stop] = t, there[arrived]
        active[stop] = False
        if t == steps or not active.any():
            break
        actions = np.tile(STOP, (n, 1))
        actions[rows[~arrived]] = commands[~arrived]
        sim.step(actions)
    out = {"traj": traj, "declared_step": declared, "success": success, "first_there_step": first_there}
    if est is not None:
        out |= {"est": est, "goal_map": policy.map_poses()[1]}
    return out


def chunk_size(params: Params, tasks: EvalTasks, batch: int | None = None) -> int:
    return min(batch or params.evaluate.batch, len(tasks))


def n_chunks(params: Params, tasks: EvalTasks, batch: int | None = None) -> int:
    return -(-len(tasks) // chunk_size(params, tasks, batch))


def run_chunks(world: World, params: Params, tasks: EvalTasks, policy, goal_feat: torch.Tensor, indices: list[int],
               batch: int | None = None, progress: Callable[[int], None] = lambda n: None) -> list[ChunkResult]:
    """The episodes of chunks `indices` (chunk k: tasks [k * batch, (k + 1) * batch)); goal_feat:
    the policy's features of every goal image [G, ...]."""
    batch = chunk_size(params, tasks, batch)
    results = []
    with SimBatch(world, params.robot, params.camera, n=batch) as sim:
        for k in indices:
            t0 = time.perf_counter()
            idx = np.arange(k * batch, min((k + 1) * batch, len(tasks)))
            pad = np.concatenate([idx, np.full(batch - len(idx), idx[-1])])  # fill the last chunk
            out = _run_chunk(sim, params, policy, tasks, pad, len(idx), goal_feat[torch.from_numpy(tasks.goal_id[pad])])
            part = {key: v[:, :len(idx)] if key in PER_STEP else v[:len(idx)] for key, v in out.items()}
            results.append(ChunkResult(k, part, time.perf_counter() - t0))
            progress(len(idx))
    return results


def assemble(params: Params, tasks: EvalTasks, name: str, chunks: list[ChunkResult]) -> EvalResult:
    """One policy's EvalResult from all its chunks, in any order (seconds: their sum)."""
    chunks = sorted(chunks, key=lambda c: c.index)
    if [c.index for c in chunks] != list(range(len(chunks))) or sum(len(c.part["success"]) for c in chunks) != len(tasks):
        raise ValueError(f"{name}: chunks {[c.index for c in chunks]} do not cover the {len(tasks)} tasks")
    return _tabulate(params, tasks, name, [c.part for c in chunks], sum(c.seconds for c in chunks))


def _tabulate(params: Params, tasks: EvalTasks, name: str, parts: list[dict], seconds: float) -> EvalResult:
    cat = {k: np.concatenate([p[k] for p in parts], axis=1 if k in PER_STEP else 0) for k in parts[0]}
    hz, steps = params.robot.control_hz, run_steps(params, tasks)
    declared = cat["declared_step"]
    end = np.where(declared >= 0, declared, steps)
    trajs = [cat["traj"][:end[i] + 1, i] for i in range(len(end))]
    final = np.array([tr[-1] for tr in trajs])
    df = pd.DataFrame({
        "policy": name,
        "task_seed": tasks.seed,
        "episode": np.arange(len(tasks)),
        "goal_id": tasks.goal_id,
        "start_x": tasks.start_pose[:, 0], "start_y": tasks.start_pose[:, 1], "start_yaw": tasks.start_pose[:, 2],
        "goal_x": tasks.goal_pose[:, 0], "goal_y": tasks.goal_pose[:, 1], "goal_yaw": tasks.goal_pose[:, 2],
        "shortest_m": tasks.shortest,
        "ref_time_s": tasks.shortest / params.robot.vx_max,
        "declared_step": declared,  # -1: never declared arrival
        "there_at_declared": cat["success"],
        "first_there_step": cat["first_there_step"],  # -1: the truth never put it at the goal
        "steps": end,
        "path_m": np.array([navmetrics.path_length(tr[:, :2]) for tr in trajs]),
        "final_distance_m": np.linalg.norm(final[:, :2] - tasks.goal_pose[:, :2], axis=1),
    })
    df["limit_steps"] = episode_limit(params, tasks)
    df["control_hz"] = hz
    if "est" in cat:
        for key, value in map_errors([cat["est"][:end[i] + 1, i] for i in range(len(end))], trajs,
                                     cat["goal_map"], tasks.goal_pose).items():
            df[key] = value
    return EvalResult(df, trajs, seconds)


def map_errors(estimates: list[np.ndarray], trajs: list[np.ndarray], goal_map: np.ndarray,
               goal_pose: np.ndarray) -> dict[str, np.ndarray]:
    """Where a map-mode policy's errors lie, per episode (the simulator's true poses measure
    only; nothing the policy reads): the rigid motion that best fits all the localizer's
    estimates onto the true poses (posegraph.fit_rigid) takes them and the goals' map poses
    [E, 3] to the world. goal_map_error_m: the goal image's map pose from the true goal;
    localization_error_{median,max}_m: the estimates' from the robot's true positions."""
    est, true = np.concatenate(estimates), np.concatenate(trajs)
    ok = np.isfinite(est).all(axis=1)
    move = fit_rigid(torch.from_numpy(est[ok, :2]), torch.from_numpy(true[ok, :2]))
    to_world = lambda a: compose(move.expand(len(a), 3), torch.from_numpy(a)).numpy()  # noqa: E731
    loc = [np.linalg.norm(to_world(e)[:, :2] - t[:, :2], axis=1) for e, t in zip(estimates, trajs)]
    return {"goal_map_error_m": np.linalg.norm(to_world(goal_map)[:, :2] - goal_pose[:, :2], axis=1),
            "localization_error_median_m": np.array([np.nanmedian(e) for e in loc]),
            "localization_error_max_m": np.array([np.nanmax(e) for e in loc])}


def outcomes(df: pd.DataFrame, limit: int | None = None) -> pd.DataFrame:
    """Per episode at a step limit (default: each episode's own): declared, success (declared and
    truly there), passed_through (the truth put it at the goal by then), time_s of its end."""
    limit = df["limit_steps"].to_numpy() if limit is None else np.full(len(df), limit)
    declared = (df["declared_step"].to_numpy() >= 0) & (df["declared_step"].to_numpy() <= limit)
    first = df["first_there_step"].to_numpy()
    return pd.DataFrame({"declared": declared, "success": declared & df["there_at_declared"].to_numpy(),
                         "passed_through": (first >= 0) & (first <= limit),
                         "time_s": np.where(declared, df["declared_step"], limit) / df["control_hz"].to_numpy()},
                        index=df.index)


def summarize(df: pd.DataFrame, limit: int | None = None) -> dict[str, float]:
    """Flat metrics of one policy's episodes at a step limit (default: the evaluation's)."""
    o = outcomes(df, limit)
    s, n = o["success"].to_numpy(), len(df)
    false_stop = o["declared"] & ~o["success"]
    missed = o["passed_through"] & ~o["success"]
    far = df.loc[false_stop, "final_distance_m"]
    return {
        "success_rate": navmetrics.success_rate(s),
        "mean_time_s": navmetrics.mean_success_time(s, o["time_s"]),
        "stl": navmetrics.stl(s, o["time_s"], df["ref_time_s"]),
        "spl": navmetrics.spl(s, df["path_m"], df["shortest_m"]),
        "passthrough_success_rate": navmetrics.success_rate(o["passed_through"]),
        "arrival_precision": float(s.sum() / o["declared"].sum()) if o["declared"].any() else float("nan"),
        "arrival_recall": float(s.sum() / o["passed_through"].sum()) if o["passed_through"].any() else float("nan"),
        "false_stop_rate": float(false_stop.sum() / n),
        "missed_stop_rate": float(missed.sum() / n),
        "false_stop_distance_median_m": float(far.median()) if len(far) else float("nan"),
        "episodes": int(n),
        "limit_steps": int(df["limit_steps"].iloc[0] if limit is None else limit),
        "mean_shortest_m": float(df["shortest_m"].mean()),  # the tasks' scale (T* = shortest / vx_max)
    } | map_summary(df)


def map_summary(df: pd.DataFrame) -> dict[str, float]:
    """Medians of a map-mode policy's `map_errors` columns (none for other policies)."""
    if "goal_map_error_m" not in df or df["goal_map_error_m"].isna().all():
        return {}
    goal = df["goal_map_error_m"]
    return {"goal_map_error_median_m": float(goal.median()), "goal_map_error_p90_m": float(goal.quantile(0.9)),
            "localization_error_median_m": float(df["localization_error_median_m"].median())}


# ---------------------------------------------------------------- one task set, many policies
class Evaluator:
    """The world, one task set and its goal images, built once; then `policy(spec)` builds a
    policy and `chunks` / `run` drive it on exactly those episodes. Encoders are loaded once
    per distinct encoder and shared by the checkpoints that use it."""

    def __init__(self, params: Params, seed: int | None = None):
        self.params = params
        self.world = World.from_config(params.world)
        self.tasks = make_tasks(self.world, params, seed)
        with SimBatch(self.world, params.robot, params.camera, n=1) as sim:
            self.goal_images = sim.render_at(self.tasks.goal_poses)
        self._encoders: dict[str, FrameEncoder] = {}

    def encoder(self, info: dict) -> FrameEncoder:
        cfg = encoder_config(info, device=self.params.encode.device, batch_size=self.params.encode.batch_size)
        key = cfg.model_dump_json()
        if key not in self._encoders:
            self._encoders[key] = load_encoder(cfg)
        return self._encoders[key]

    def runtime(self, policy_dir: Path, settings: dict | None = None) -> PolicyRuntime:
        meta = read_config(policy_dir)
        sees_images = meta["mode"] in ("image", "map")
        return PolicyRuntime(policy_dir, encoder=self.encoder(meta["encoder"]) if sees_images else None,
                             settings=settings)

    def policy(self, spec: PolicySpec):
        settings = {k: v for k, v in (("localizer", spec.localizer), ("unblock", spec.unblock)) if v is not None}
        runtime = self.runtime(Path(spec.artifact), settings or None)
        if runtime.mode == "state":
            return StatePolicy(runtime, self.params)
        arrival = None if spec.arrival is None else ArrivalRule.from_meta(spec.arrival, spec.name)
        robot = runtime.meta["robot"]
        controllers = {"learned": lambda n: LearnedController(runtime.policy, n),
                       "random": lambda n: RandomController(self.params.evaluate.seed, n),
                       "pursuit": lambda n: PursuitController(self.params.pursuit, robot, n)}
        if spec.controller not in controllers:
            raise ValueError(f"{spec.name}: unknown controller {spec.controller!r} ({', '.join(controllers)})")
        return NavigatorPolicy(runtime, controllers[spec.controller], arrival)

    def prepared(self, spec: PolicySpec) -> tuple[object, torch.Tensor]:
        """(the policy, its features of every goal image), computed once for all chunks."""
        policy = self.policy(spec)
        return policy, policy.goal_features(self.goal_images, self.tasks.goal_poses)

    def chunks(self, prepared: tuple[object, torch.Tensor], indices: list[int], episodes: int | None = None,
               **kwargs) -> list[ChunkResult]:
        """Chunks of the first `episodes` tasks (None: all): chunk k is the same episodes either way."""
        return run_chunks(self.world, self.params, self.tasks.head(episodes), *prepared, indices, **kwargs)

    def run(self, spec: PolicySpec, episodes: int | None = None, **kwargs) -> EvalResult:
        tasks = self.tasks.head(episodes)
        chunks = self.chunks(self.prepared(spec), list(range(n_chunks(self.params, tasks, kwargs.get("batch")))),
                             episodes, **kwargs)
        return assemble(self.params, tasks, spec.name, chunks)
