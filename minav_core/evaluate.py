"""Batched image-goal navigation episodes in simulation, scored two ways.

Tasks (`make_tasks`, seeded by evaluate.seed): `evaluate.goals` goal poses with at least
`evaluate.goal_clearance` metres to walls and obstacles, each with `evaluate.starts` start
poses (clearance robot.radius, as collection) at least `evaluate.min_start_distance` of
shortest path from their goal. Goal images are rendered at the goal poses
(`SimBatch.render_at`).

Episodes run in chunks of `evaluate.batch` tasks on one `SimBatch`, with the same 2 Hz
control, smoothing and collision guard as collection (`SimBatch.step`). Per policy step:
the policy's command for every active robot, one `SimBatch.step`, the active robots' frames
rendered and encoded in one encoder batch. A stochastic policy restarts its draws at every
chunk from (its seed, the chunk's index) (`EvalPolicy.reseed`), so a chunk's episodes do not
depend on which chunks ran before it, or in which process: the evaluate stage spreads the
chunks of all its policies over the cores (`run_chunks`, `assemble`). The policy sees a
`history`-frame stack (the first frame repeated at the start, as the dataset pads episode
starts) of
- image mode: the artifact's encoder features, centred (`deploy.PolicyRuntime.features`);
- state mode: pose features `policy.pose_features` with the checkpoint's `state_norm`,
  exactly as `dataset.py` builds them.

Success, after each executed step (the state the action arrives in, as the training reward):
- ground truth: within evaluate.success_distance metres and evaluate.success_heading_deg
  of the goal pose (`relabel.pose_reached`); the episode ends at the first one;
- similarity proxy (the paper's, for real robots): S(stack, goal) = mean_h cos(f_h, g)
  over the newest similarity_frames stacked encoder features (the training reward's,
  train.reward_history) >= the success threshold; its first step is recorded.
  Proxy success = the proxy fired by the episode's end. Agreement = share of episodes
  where both say the same.
Episodes that never succeed run `evaluate.max_steps` steps. time = steps / control_hz;
path length from the poses; T* = the shortest path a robot of radius robot.radius can drive
(World.shortest_path_length) / vx_max.
Metrics (`summarize`): success_rate, mean_time_s (successes), stl, spl,
similarity_success_rate, agreement (see `navmetrics`).
A map-mode policy's episodes also say where its errors lie (`map_errors`, true poses measuring
only): goal_map_error_m (how far from the true goal its goal image was placed on the map) and
localization_error_{median,max}_m, with their medians among the metrics.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd
import torch

from minav_core import navmetrics
from minav_core.checkpoint import read_config
from minav_core.config import Params
from minav_core.deploy import PolicyRuntime, embed_frames, encoder_config, similarity
from minav_core.encoders import FrameEncoder, load_encoder
from minav_core.localize import MapLocalizer
from minav_core.policy import pose_features
from minav_core.posegraph import compose, fit_rigid, noisy_motion, relative_pose
from minav_core.relabel import pose_reached
from minav_core.sim.robot import SimBatch
from minav_core.sim.world import World
from minav_core.waypoints import Waypoints

FeatureFn = Callable[[np.ndarray, np.ndarray], torch.Tensor]  # (frames uint8 [B,H,W,3], poses [B,3]) -> [B, D]
ActFn = Callable[[torch.Tensor | None, torch.Tensor | None], np.ndarray]  # (stack [B,H,D], goal [B,D]) -> [B, 3]
STOP = np.array([-1.0, 0.0, 0.0], dtype=np.float32)  # a_x = -1 is standstill
PER_STEP = ("traj", "est")  # chunk arrays [steps + 1, n, 3]; the others are [n, ...]


@dataclass
class EvalTasks:
    goal_id: np.ndarray  # int [E]
    goal_pose: np.ndarray  # [E, 3]
    start_pose: np.ndarray  # [E, 3]
    shortest: np.ndarray  # [E] metres, the shortest path from start to goal for the robot's disk
    goal_poses: np.ndarray  # [G, 3] the distinct goals (goal_pose = goal_poses[goal_id])

    def __len__(self) -> int:
        return len(self.goal_id)

    def head(self, n: int | None) -> EvalTasks:
        """The first n tasks (None: all); goal_poses stays whole, so goal_id still indexes it."""
        if n is None or n >= len(self):
            return self
        return EvalTasks(self.goal_id[:n], self.goal_pose[:n], self.start_pose[:n], self.shortest[:n], self.goal_poses)


@dataclass
class EvalPolicy:
    """What the evaluator drives: `act(stack, goal)` on features from `features` (None: the
    policy sees nothing, e.g. the random baseline)."""

    name: str
    act: ActFn
    features: FeatureFn | None
    history: int = 1
    reseed: Callable[[int], None] | None = None  # restart the random draws for chunk k (stochastic policies)
    # stateful features (a localizer): told the robots (rows) and whether their episodes begin,
    # before each of their features calls in the episodes (goal images are never announced)
    rows: Callable[[np.ndarray, bool], None] | None = None
    # stateful goals (waypoints): (rows, their goal images' features) -> the goal features the
    # actor reads now, asked before each act
    goal: Callable[[np.ndarray, torch.Tensor], torch.Tensor] | None = None
    # map-mode policies: () -> (the localizer's estimates [n, 3], the goals' map poses [n, 3], NaN
    # until placed), in map axes; read after each step to measure where the errors lie
    map_poses: Callable[[], tuple[np.ndarray, np.ndarray]] | None = None
    # what the goal images are read as when it is not `features` (a map policy's: embedding and thumbnail)
    goal_features: FeatureFn | None = None


@dataclass
class Proxy:
    """The similarity proxy of success: image features (centred, unit norm) and a threshold."""

    features: FeatureFn
    threshold: float
    history: int


@dataclass
class PreparedPolicy:
    """A policy, its proxy and the goal images' features under both, computed once for all chunks."""

    policy: EvalPolicy
    proxy: Proxy
    goal_px: torch.Tensor  # [G, D] proxy features of the goal images
    goal_feat: torch.Tensor | None  # [G, D'] the policy's own (None: it sees nothing)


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
def make_tasks(world: World, params: Params) -> EvalTasks:
    cfg = params.evaluate
    rng = np.random.default_rng(cfg.seed)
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
    return EvalTasks(goal_id, goals[goal_id], np.concatenate(starts), np.concatenate(shortest), goals)


# ---------------------------------------------------------------- policies and the proxy
def image_features(runtime: PolicyRuntime) -> FeatureFn:
    return lambda frames, poses: runtime.features(frames)


class TrackedMapPose:
    """The features of a map-mode policy in simulation. At each announced step the robots'
    odometer (their true motion since the last step, read with the `noise` of the odometry the
    map was built from) moves their localizer's estimates and their frames correct them.
    Goal images, never announced, are read as their embeddings and thumbnails (`goal_features`):
    a goal takes the map pose the localizer places it at (`MapLocalizer.place`), and `goal` gives
    the actor each robot's waypoint on the way to it (waypoints.py; the goal itself when
    waypoints is None).
    embed: frames -> centred embeddings; localizer: n -> a MapLocalizer of n robots; state:
    map poses -> the actor's frame features; thumbnail: images -> their thumbnails (None: the
    map has none)."""

    def __init__(self, embed: Callable[[np.ndarray], torch.Tensor], localizer: Callable[[int], MapLocalizer],
                 state: Callable[[torch.Tensor], torch.Tensor], noise: float, seed: int,
                 waypoints: Waypoints | None = None, thumbnail: Callable[[np.ndarray], torch.Tensor | None] | None = None):
        self.embed, self.new_localizer, self.state, self.noise, self.seed = embed, localizer, state, noise, seed
        self.thumbnail = thumbnail
        self.waypoints, self.goals, self.routes = waypoints, {}, {}
        self.pending: tuple[torch.Tensor, bool] | None = None
        self.localizer, self.last = localizer(0), torch.zeros(0, 3, dtype=torch.float64)
        self.gen = torch.Generator()
        self.reseed(0)

    def reseed(self, chunk: int) -> None:
        self.gen.manual_seed(self.seed * 2**32 + chunk)

    def rows(self, rows: np.ndarray, start: bool) -> None:
        self.pending = (torch.from_numpy(rows), start)

    def __call__(self, frames: np.ndarray, poses: np.ndarray) -> torch.Tensor:
        feat = self.embed(frames)
        if self.pending is None:
            return feat
        (rows, start), self.pending = self.pending, None
        true = torch.from_numpy(np.asarray(poses)).double()
        if start:
            self.localizer, self.last = self.new_localizer(len(rows)), true.clone()
            self.goals, self.routes = {}, {}
            return self.state(self.localizer.reset(rows, feat))
        odometry = noisy_motion(relative_pose(self.last[rows], true), self.noise, self.gen)
        self.last[rows] = true
        return self.state(self.localizer.update(rows, feat, odometry))

    def goal_features(self, images: np.ndarray, poses: np.ndarray) -> torch.Tensor:
        """Goal images -> [B, D + T]: their embeddings, then their thumbnails (T = 0 without)."""
        feat = self.embed(images)
        thumb = None if self.thumbnail is None else self.thumbnail(images)
        return feat if thumb is None else torch.cat([feat, thumb.to(feat.dtype)], dim=1)

    def place_goal(self, row: int, goal_feat: torch.Tensor) -> torch.Tensor:
        """The map pose [3] of robot row's goal image (`goal_features` [1, D + T])."""
        d = self.localizer.bank.shape[1]
        return self.localizer.place(goal_feat[:, :d], goal_feat[:, d:] if goal_feat.shape[1] > d else None)[0]

    def map_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """(estimates [n, 3], goals' map poses [n, 3], NaN where not yet placed) of the chunk's robots."""
        goals = np.full((len(self.localizer.estimate), 3), np.nan)
        for row, pose in self.goals.items():
            goals[row] = pose.numpy()
        return self.localizer.estimate.numpy().copy(), goals

    def goal(self, rows: np.ndarray, goal_feat: torch.Tensor) -> torch.Tensor:
        """The actor's goal features [B, 4] of rows, given their goal images' embeddings."""
        for i, row in enumerate(rows.tolist()):
            if row not in self.goals:  # the episode's first step
                self.goals[row] = self.place_goal(row, goal_feat[i:i + 1])
                if self.waypoints is not None:
                    self.routes[row] = self.waypoints.route(self.goals[row])
        if self.waypoints is None:
            return self.state(torch.stack([self.goals[row] for row in rows.tolist()]))
        return self.state(torch.stack([self.waypoints.waypoint(self.routes[row], self.localizer.estimate[row])
                                       for row in rows.tolist()]))


def checkpoint_policy(runtime: PolicyRuntime, name: str = "policy", odometer: tuple[float, int] = (0.05, 0),
                      tracker: type[TrackedMapPose] = TrackedMapPose) -> EvalPolicy:
    """An artifact's actor fed what it was trained on (image features, true pose features, or
    for a map-mode artifact its localizer's map poses, with a simulated odometer of (relative
    noise, seed), tracked by `tracker`); with a critic's choice, its candidate stream restarts
    per chunk."""
    reset = getattr(runtime.policy, "reset_generator", None)
    if runtime.mode == "map":
        tracked = tracker(runtime.features, runtime.localizer, runtime.pose_features, *odometer,
                          waypoints=runtime.waypoints(), thumbnail=runtime.thumbnails)

        def reseed(k: int) -> None:
            tracked.reseed(k)
            if reset is not None:
                reset(stream=k)

        return EvalPolicy(name, runtime.act, tracked, runtime.history, reseed=reseed, rows=tracked.rows, goal=tracked.goal,
                          map_poses=tracked.map_poses, goal_features=tracked.goal_features)
    if runtime.mode == "state":
        norm = runtime.meta.get("state_norm")
        if not norm:
            raise ValueError(f"{runtime.policy_dir}: a state-mode checkpoint needs state_norm in config.json")
        feats: FeatureFn = lambda frames, poses: pose_features(torch.from_numpy(np.asarray(poses)), norm)  # noqa: E731
    else:
        feats = image_features(runtime)
    return EvalPolicy(name, runtime.act, feats, runtime.history,
                      reseed=None if reset is None else lambda k: reset(stream=k))


def random_policy(seed: int) -> EvalPolicy:
    """Uniform actions in [-1, 1]^3 (a seeded stream, restarted per chunk from (seed, chunk))."""
    state = {"rng": np.random.default_rng(seed)}

    def act(stack, goal) -> np.ndarray:
        n = stack.shape[0] if stack is not None else goal.shape[0]
        return state["rng"].uniform(-1.0, 1.0, (n, 3)).astype(np.float32)

    def reseed(k: int) -> None:
        state["rng"] = np.random.default_rng([seed, k])

    return EvalPolicy("random", act, None, 1, reseed=reseed)


# ---------------------------------------------------------------- the episodes
class _Stacks:
    """Per-robot feature histories [n, H, D], updated only for the rows given."""

    def __init__(self, first: torch.Tensor, history: int):
        self.x = first[:, None].repeat(1, history, 1)

    def push(self, rows: np.ndarray, f: torch.Tensor) -> None:
        idx = torch.from_numpy(rows)
        self.x[idx] = torch.cat([self.x[idx, 1:], f[:, None]], dim=1)


def _run_chunk(sim: SimBatch, params: Params, policy: EvalPolicy, proxy: Proxy, goal_pose: np.ndarray,
               start_pose: np.ndarray, goal_feat: torch.Tensor | None, goal_px: torch.Tensor, n_real: int) -> dict:
    cfg = params.evaluate
    n, steps = sim.n, cfg.max_steps
    share = policy.features is proxy.features  # image policies: one encoding serves both
    sim.reset(start_pose)
    frames, poses = sim.observe(), sim.poses
    px = proxy.features(frames, poses)
    x_stack = _Stacks(px, proxy.history)
    p_stack = None
    if policy.features is not None:
        if policy.rows is not None:
            policy.rows(np.arange(n), True)
        p_stack = _Stacks(px if share else policy.features(frames, poses), policy.history)
    traj = np.zeros((steps + 1, n, 3))
    traj[0] = poses
    est = None if policy.map_poses is None else np.full((steps + 1, n, 3), np.nan)
    if est is not None:
        est[0] = policy.map_poses()[0]
    active = np.arange(n) < n_real  # padding rows never act
    end_step = np.full(n, steps)
    success = np.zeros(n, bool)
    proxy_step = np.full(n, -1)
    sim_now = np.full(n, np.nan)
    sim_max = np.full(n, -np.inf)
    goal_t = torch.from_numpy(goal_pose)
    for t in range(1, steps + 1):
        rows = np.flatnonzero(active)
        actions = np.tile(STOP, (n, 1))
        sub = torch.from_numpy(rows)
        goal = goal_px[sub] if goal_feat is None else goal_feat[sub]
        actions[rows] = policy.act(None if p_stack is None else p_stack.x[sub],
                                   goal if policy.goal is None else policy.goal(rows, goal))
        sim.step(actions)
        frames, poses = sim.observe(rows), sim.poses  # finished robots are not rendered
        traj[t] = poses
        px = proxy.features(frames, poses[rows])  # one encoder batch for all active robots
        x_stack.push(rows, px)
        if p_stack is not None:
            if policy.rows is not None:
                policy.rows(rows, False)
            p_stack.push(rows, px if share else policy.features(frames, poses[rows]))
        if est is not None:
            est[t] = policy.map_poses()[0]
        s = similarity(x_stack.x[sub], goal_px[sub]).numpy()
        sim_now[rows] = s
        sim_max[rows] = np.maximum(sim_max[rows], s)
        fired = rows[(s >= proxy.threshold) & (proxy_step[rows] < 0)]
        proxy_step[fired] = t
        reached = pose_reached(torch.from_numpy(poses[rows]), goal_t[sub], cfg.success_distance,
                               cfg.success_heading_deg).numpy()
        done = rows[reached]
        success[done] = True
        end_step[done] = t
        active[done] = False
        if not active.any():
            break
    out = {"traj": traj, "end_step": end_step, "success": success, "proxy_step": proxy_step,
           "final_similarity": sim_now, "max_similarity": sim_max}
    if est is not None:
        out |= {"est": est, "goal_map": policy.map_poses()[1]}
    return out


def chunk_size(params: Params, tasks: EvalTasks, batch: int | None = None) -> int:
    return min(batch or params.evaluate.batch, len(tasks))


def n_chunks(params: Params, tasks: EvalTasks, batch: int | None = None) -> int:
    return -(-len(tasks) // chunk_size(params, tasks, batch))


def prepare(policy: EvalPolicy, proxy: Proxy, tasks: EvalTasks, goal_images: np.ndarray) -> PreparedPolicy:
    """Encode the goal images once (all of them, whichever chunks run: the same encoder batch)."""
    goal_px = proxy.features(goal_images, tasks.goal_poses)
    goal_feat, read_goals = None, policy.goal_features or policy.features
    if read_goals is not None:
        goal_feat = goal_px if read_goals is proxy.features else read_goals(goal_images, tasks.goal_poses)
    return PreparedPolicy(policy, proxy, goal_px, goal_feat)


def run_chunks(world: World, params: Params, tasks: EvalTasks, prepared: PreparedPolicy, indices: list[int],
               batch: int | None = None, progress: Callable[[int], None] = lambda n: None) -> list[ChunkResult]:
    """The episodes of chunks `indices` (chunk k: tasks [k * batch, (k + 1) * batch)), `batch`
    simulators at a time (evaluate.batch by default)."""
    batch = chunk_size(params, tasks, batch)
    policy, results = prepared.policy, []
    with SimBatch(world, params.robot, params.camera, n=batch) as sim:
        for k in indices:
            t0 = time.perf_counter()
            idx = np.arange(k * batch, min((k + 1) * batch, len(tasks)))
            pad = np.concatenate([idx, np.full(batch - len(idx), idx[-1])])  # fill the last chunk
            gid = torch.from_numpy(tasks.goal_id[pad])
            if policy.reseed is not None:
                policy.reseed(k)
            out = _run_chunk(sim, params, policy, prepared.proxy, tasks.goal_pose[pad], tasks.start_pose[pad],
                             None if prepared.goal_feat is None else prepared.goal_feat[gid], prepared.goal_px[gid], len(idx))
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


def run_episodes(world: World, params: Params, tasks: EvalTasks, policy: EvalPolicy, proxy: Proxy,
                 goal_images: np.ndarray, batch: int | None = None,
                 progress: Callable[[int], None] = lambda n: None) -> EvalResult:
    """Run every task's episode, `batch` simulators at a time (evaluate.batch by default)."""
    prepared = prepare(policy, proxy, tasks, goal_images)
    chunks = run_chunks(world, params, tasks, prepared, list(range(n_chunks(params, tasks, batch))), batch, progress)
    return assemble(params, tasks, policy.name, chunks)


def _tabulate(params: Params, tasks: EvalTasks, name: str, parts: list[dict], seconds: float) -> EvalResult:
    cat = {k: np.concatenate([p[k] for p in parts], axis=1 if k in PER_STEP else 0) for k in parts[0]}
    hz = params.robot.control_hz
    end = cat["end_step"]
    trajs = [cat["traj"][:end[i] + 1, i] for i in range(len(end))]
    path = np.array([navmetrics.path_length(tr[:, :2]) for tr in trajs])
    final = np.array([tr[-1] for tr in trajs])
    proxy_step = cat["proxy_step"]
    px_pose = np.array([trajs[i][s] if s >= 0 else np.full(3, np.nan) for i, s in enumerate(proxy_step)])
    proxy_success = proxy_step >= 0
    df = pd.DataFrame({
        "policy": name,
        "episode": np.arange(len(tasks)),
        "goal_id": tasks.goal_id,
        "start_x": tasks.start_pose[:, 0], "start_y": tasks.start_pose[:, 1], "start_yaw": tasks.start_pose[:, 2],
        "goal_x": tasks.goal_pose[:, 0], "goal_y": tasks.goal_pose[:, 1], "goal_yaw": tasks.goal_pose[:, 2],
        "shortest_m": tasks.shortest,
        "ref_time_s": tasks.shortest / params.robot.vx_max,
        "success": cat["success"],
        "steps": end,
        "time_s": end / hz,
        "path_m": path,
        "final_distance_m": np.linalg.norm(final[:, :2] - tasks.goal_pose[:, :2], axis=1),
        "proxy_success": proxy_success,
        "proxy_step": proxy_step,
        "proxy_distance_m": np.linalg.norm(px_pose[:, :2] - tasks.goal_pose[:, :2], axis=1),
        "final_similarity": cat["final_similarity"],
        "max_similarity": cat["max_similarity"],
    })
    df["agree"] = df["success"] == df["proxy_success"]
    if "est" in cat:
        for key, value in map_errors([cat["est"][:end[i] + 1, i] for i in range(len(end))], trajs,
                                     cat["goal_map"], tasks.goal_pose).items():
            df[key] = value
    return EvalResult(df, trajs, seconds)


def map_errors(estimates: list[np.ndarray], trajs: list[np.ndarray], goal_map: np.ndarray,
               goal_pose: np.ndarray) -> dict[str, np.ndarray]:
    """Where a map-mode policy's errors lie, per episode (the simulator's true poses measure
    only; nothing the policy reads): the map's axes are its own, so the rigid motion that best
    fits all the localizer's estimates onto the true poses (posegraph.fit_rigid, refitted without
    outliers) takes them and the goals' map poses [E, 3] to the world. goal_map_error_m: the goal
    image's map pose from the true goal; localization_error_{median,max}_m: the estimates' from the
    robot's true positions over the episode (estimates and trajs: [steps + 1, 3] per episode).
    Where the map itself is bent (metrics/map.json's map error) one rigid motion leaves the bend
    in both."""
    est, true = np.concatenate(estimates), np.concatenate(trajs)
    move = fit_rigid(torch.from_numpy(est[:, :2]), torch.from_numpy(true[:, :2]))
    to_world = lambda a: compose(move.expand(len(a), 3), torch.from_numpy(a)).numpy()  # noqa: E731
    loc = [np.linalg.norm(to_world(e)[:, :2] - t[:, :2], axis=1) for e, t in zip(estimates, trajs)]
    return {"goal_map_error_m": np.linalg.norm(to_world(goal_map)[:, :2] - goal_pose[:, :2], axis=1),
            "localization_error_median_m": np.array([np.median(e) for e in loc]),
            "localization_error_max_m": np.array([e.max() for e in loc])}


def summarize(df: pd.DataFrame) -> dict[str, float]:
    """Flat metrics of one policy's episodes."""
    s = df["success"].to_numpy()
    return {
        "success_rate": navmetrics.success_rate(s),
        "mean_time_s": navmetrics.mean_success_time(s, df["time_s"]),
        "stl": navmetrics.stl(s, df["time_s"], df["ref_time_s"]),
        "spl": navmetrics.spl(s, df["path_m"], df["shortest_m"]),
        "similarity_success_rate": navmetrics.success_rate(df["proxy_success"]),
        "agreement": float(df["agree"].mean()),
        "episodes": int(len(df)),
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
    """The world, the tasks and their goal images, built once; then `policy_dir(...)` or
    `random()` runs a policy on exactly those episodes. Encoders are loaded once per
    distinct encoder and shared by the checkpoints that use it."""

    def __init__(self, params: Params, root: Path = Path(".")):
        self.params, self.root = params, Path(root)
        self.world = World.from_config(params.world)
        self.tasks = make_tasks(self.world, params)
        with SimBatch(self.world, params.robot, params.camera, n=1) as sim:
            self.goal_images = sim.render_at(self.tasks.goal_poses)
        self._encoders: dict[str, FrameEncoder] = {}
        self._goals_proxy: Proxy | None = None

    def encoder(self, info: dict) -> FrameEncoder:
        cfg = encoder_config(info, device=self.params.encode.device, batch_size=self.params.encode.batch_size)
        key = cfg.model_dump_json()
        if key not in self._encoders:
            self._encoders[key] = load_encoder(cfg)
        return self._encoders[key]

    def goals_proxy(self) -> Proxy:
        """The proxy from data/goals/ (its encoder, centre and success threshold): for policies
        that do not see images (state mode, random)."""
        if self._goals_proxy is None:
            goals_dir = self.root / "data/goals"
            stats = json.loads((goals_dir / "stats.json").read_text())
            with np.load(goals_dir / "goals.npz") as z:
                center = torch.from_numpy(np.asarray(z["center"], np.float32))
            center = center if bool(torch.any(center != 0)) else None
            encoder = self.encoder(stats["encoder"])
            self._goals_proxy = Proxy(lambda frames, poses: embed_frames(encoder, frames, center),
                                      float(stats["success_threshold"]), self.params.train.similarity_frames)
        return self._goals_proxy

    def runtime(self, policy_dir: Path) -> PolicyRuntime:
        meta = read_config(policy_dir)
        sees_images = meta.get("mode", "image") in ("image", "map")
        return PolicyRuntime(policy_dir, encoder=self.encoder(meta.get("encoder") or {}) if sees_images else None)

    def run(self, policy: EvalPolicy, proxy: Proxy, **kwargs) -> EvalResult:
        return run_episodes(self.world, self.params, self.tasks, policy, proxy, self.goal_images, **kwargs)

    def policy_and_proxy(self, policy_dir: Path | None, name: str = "policy") -> tuple[EvalPolicy, Proxy]:
        """An artifact's policy (None: the random baseline) and the proxy it is scored with."""
        if policy_dir is None:
            return random_policy(self.params.evaluate.seed), self.goals_proxy()
        runtime = self.runtime(Path(policy_dir))
        policy = checkpoint_policy(runtime, name, odometer=(self.params.map.odometry_noise, self.params.map.seed))
        if runtime.mode == "image":  # the artifact's own proxy, as Navigator computes it
            return policy, Proxy(policy.features, runtime.success_threshold, runtime.similarity_frames)
        return policy, self.goals_proxy()

    def prepared(self, policy_dir: Path | None, name: str = "policy") -> PreparedPolicy:
        return prepare(*self.policy_and_proxy(policy_dir, name), self.tasks, self.goal_images)

    def chunks(self, prepared: PreparedPolicy, indices: list[int], episodes: int | None = None,
               **kwargs) -> list[ChunkResult]:
        """Chunks of the first `episodes` tasks (None: all): chunk k is the same episodes either way."""
        return run_chunks(self.world, self.params, self.tasks.head(episodes), prepared, indices, **kwargs)

    def policy_dir(self, policy_dir: Path, name: str = "policy", **kwargs) -> EvalResult:
        return self.run(*self.policy_and_proxy(policy_dir, name), **kwargs)

    def random(self, **kwargs) -> EvalResult:
        return self.run(*self.policy_and_proxy(None), **kwargs)
