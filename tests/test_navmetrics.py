"""STL, SPL and success rate on hand-made episodes, checked against the formulas by hand."""

import math

import numpy as np
import pytest
import torch

from minav_core import navmetrics


# Four episodes: fast success, slow success, failure, success faster than the reference.
SUCCESS = [1, 1, 0, 1]
TIME = [10.0, 40.0, 40.0, 4.0]       # T_i, seconds
REF_TIME = [8.0, 10.0, 5.0, 5.0]     # T*_i
PATH = [5.0, 12.0, 9.0, 2.0]         # p_i, metres
SHORTEST = [4.0, 4.0, 2.5, 2.5]      # l*_i


def test_stl_matches_hand_computation():
    # (8/10 + 10/40 + 0 + 5/5) / 4
    expected = (0.8 + 0.25 + 0.0 + 1.0) / 4
    assert navmetrics.stl(SUCCESS, TIME, REF_TIME) == pytest.approx(expected)


def test_spl_matches_hand_computation():
    # (4/5 + 4/12 + 0 + 2.5/max(2, 2.5)) / 4
    expected = (0.8 + 1 / 3 + 0.0 + 1.0) / 4
    assert navmetrics.spl(SUCCESS, PATH, SHORTEST) == pytest.approx(expected)


def test_success_rate_and_mean_time():
    assert navmetrics.success_rate(SUCCESS) == pytest.approx(0.75)
    assert navmetrics.mean_success_time(SUCCESS, TIME) == pytest.approx((10 + 40 + 4) / 3)
    assert math.isnan(navmetrics.mean_success_time([0, 0], [1.0, 2.0]))


def test_all_failures_score_zero_and_perfect_runs_score_one():
    assert navmetrics.stl([0, 0], [1.0, 2.0], [1.0, 2.0]) == 0.0
    assert navmetrics.spl([1, 1], [3.0, 2.0], [3.0, 2.0]) == pytest.approx(1.0)


def test_mismatched_lengths_are_rejected():
    with pytest.raises(ValueError, match="same length"):
        navmetrics.stl([1, 0], [1.0], [1.0, 2.0])


def test_path_length_of_polylines():
    xy = np.array([[[0, 0], [3, 4], [3, 4], [3, 5]],
                   [[1, 1], [1, 1], [1, 1], [1, 1]]], dtype=float)
    np.testing.assert_allclose(navmetrics.path_length(xy), [6.0, 0.0])


def test_spearman_ceiling_is_one_for_rates_far_apart_and_low_for_close_ones():
    far = [0.1, 0.3, 0.5, 0.7, 0.9]  # 20 points apart, 600 episodes: a redraw never swaps two
    assert navmetrics.spearman_ceiling(far, 600) == pytest.approx(1.0)
    close = [0.860, 0.865, 0.870, 0.875, 0.880, 0.885, 0.890, 0.895]  # 0.5 points apart, SE ~2.3 at 200
    few, many = navmetrics.spearman_ceiling(close, 200), navmetrics.spearman_ceiling(close, 100_000)
    assert few < 0.6 < 0.95 < many  # more episodes per checkpoint raise the ceiling toward 1
    assert navmetrics.spearman_ceiling(close, 200, seed=3) == pytest.approx(few, abs=0.1)  # a median, not one draw


def test_spearman_ceiling_is_undefined_without_a_ranking_and_refuses_non_rates():
    assert navmetrics.spearman_ceiling([0.5], 200) is None
    assert navmetrics.spearman_ceiling([0.4, 0.4, 0.4], 200) is None
    with pytest.raises(ValueError, match="rates in \\[0, 1\\]"):
        navmetrics.spearman_ceiling([0.5, 1.5], 200)
    with pytest.raises(ValueError, match="at least one episode"):
        navmetrics.spearman_ceiling([0.2, 0.5], 0)


# ---------------------------------------------------------------- measured episodes
@pytest.fixture(scope="module")
def room():
    """The empty 8 m room and a 32-px camera, with tasks whose answers are known."""
    from minav_core.config import Params
    from minav_core.evaluate import EvalTasks
    from minav_core.sim.robot import SimBatch
    from minav_core.sim.world import World

    params = Params.model_validate({
        "world": {"name": "simple"}, "camera": {"width": 32, "height": 32},
        "collect": {"shards": [{"name": "s0", "seed": 0, "minutes": 1}]},
        "evaluate": {"max_steps": 12, "compare_steps": 0, "success_distance": 0.5, "success_heading_deg": 45.0}})
    world = World.from_config(params.world)
    # Two goals straight ahead of their starts (2 m along +x, 2 m along +y; cell centres, so the
    # graph's shortest path is the straight line), and the same two with the robot facing away.
    goals = np.array([[4.5, 4.5, 0.0], [5.5, 5.5, np.pi / 2]])
    starts = np.array([[2.5, 4.5, 0.0], [5.5, 3.5, np.pi / 2], [2.5, 4.5, np.pi], [5.5, 3.5, -np.pi / 2]])
    goal_id = np.array([0, 1, 0, 1])
    shortest = np.asarray(world.shortest_path_length(starts[:, :2], goals[goal_id, :2]))
    tasks = EvalTasks(goal_id, goals[goal_id], starts, shortest, goals, seed=7)
    with SimBatch(world, params.robot, params.camera, n=1) as sim:
        goal_images = sim.render_at(goals)
    return params, world, tasks, goal_images


class DriveForward:
    """A scripted policy for the bookkeeping: full speed ahead, declaring arrival at step
    `declare_at` (None: never)."""

    privileged = False

    def __init__(self, declare_at: int | None):
        self.declare_at, self.t = declare_at, 0

    def goal_features(self, images, poses):
        return torch.zeros(len(images), 1)

    def begin(self, streams, goal_feat):
        self.t = 0

    def step(self, rows, frames, odometry, poses, goals):
        assert (odometry is None) == (self.t == 0) and len(frames) == len(rows)
        arrived = np.full(len(rows), self.t == self.declare_at)
        self.t += 1
        return np.tile([1.0, 0.0, 0.0], (len(rows), 1)).astype(np.float32), arrived

    def map_poses(self):
        return None


def _episodes(room, policy, batch):
    from minav_core.evaluate import assemble, n_chunks, run_chunks

    params, world, tasks, goal_images = room
    goal_feat = policy.goal_features(goal_images, tasks.goal_poses)
    chunks = run_chunks(world, params, tasks, policy, goal_feat, list(range(n_chunks(params, tasks, batch))), batch)
    return assemble(params, tasks, "forward", chunks)


def test_a_declared_arrival_is_judged_by_the_truth_at_that_step(room):
    from minav_core.evaluate import outcomes, summarize

    params = room[0]
    result = _episodes(room, DriveForward(declare_at=8), batch=4)
    df = result.episodes
    assert list(df["declared_step"]) == [8] * 4 and list(df["steps"]) == [8] * 4
    assert list(df["there_at_declared"]) == [True, True, False, False]  # facing the goal: there; facing away: not
    o = outcomes(df)
    np.testing.assert_allclose(o["time_s"], 8 / params.robot.control_hz)
    np.testing.assert_allclose(df["ref_time_s"], df["shortest_m"] / params.robot.vx_max)
    np.testing.assert_allclose(df["shortest_m"][:2], [2.0, 2.0], atol=1e-9)  # one straight line each
    assert (df["final_distance_m"][:2] <= 0.5).all() and (df["final_distance_m"][2:] > 0.5).all()
    for tr, path in zip(result.trajectories, df["path_m"]):
        assert len(tr) == 9 and path == pytest.approx(navmetrics.path_length(tr[:, :2]))
    m = summarize(df)
    assert m["success_rate"] == 0.5 and m["arrival_precision"] == 0.5 and m["false_stop_rate"] == 0.5
    assert m["passthrough_success_rate"] == 0.5 and m["arrival_recall"] == 1.0 and m["missed_stop_rate"] == 0.0
    assert m["stl"] == pytest.approx(navmetrics.stl(o["success"], o["time_s"], df["ref_time_s"]))
    assert m["spl"] == pytest.approx(navmetrics.spl(o["success"], df["path_m"], df["shortest_m"]))
    assert 0 < m["spl"] <= 0.5 and 0 < m["stl"] <= 0.5
    assert m["false_stop_distance_median_m"] > 1.5  # driven away from the goal
    assert summarize(df, limit=7)["success_rate"] == 0.0  # declared after a 7-step limit: not in time


def test_passing_through_the_goal_without_declaring_it_is_no_success(room):
    from minav_core.evaluate import summarize

    params = room[0]
    df = _episodes(room, DriveForward(declare_at=None), batch=4).episodes
    assert (df["declared_step"] == -1).all() and (df["steps"] == params.evaluate.max_steps).all()
    assert list(df["first_there_step"] > 0) == [True, True, False, False]
    m = summarize(df)
    assert m["success_rate"] == 0.0 and m["passthrough_success_rate"] == 0.5 and m["missed_stop_rate"] == 0.5
    assert m["false_stop_rate"] == 0.0 and np.isnan(m["arrival_precision"]) and m["arrival_recall"] == 0.0


def test_batched_episodes_equal_one_robot_at_a_time(room):
    batched = _episodes(room, DriveForward(declare_at=9), batch=3).episodes  # 3 + 1 padded
    single = _episodes(room, DriveForward(declare_at=9), batch=1).episodes
    cols = ["declared_step", "there_at_declared", "first_there_step", "steps", "path_m", "final_distance_m"]
    assert batched[cols].reset_index(drop=True).equals(single[cols].reset_index(drop=True))


def test_map_errors_measure_goals_and_estimates_in_the_worlds_axes():
    """The map's axes are its own: a rigid motion of the truth reads as no error; an estimate or
    a goal moved off that motion reads as its offset, whatever the map's rotation."""
    from minav_core.evaluate import map_errors
    from minav_core.posegraph import compose, inverse

    rng = np.random.default_rng(0)
    world_of_map = np.array([2.0, -1.0, 1.2])  # (tx, ty, theta): map axes -> world
    to_map = lambda a: compose(inverse(torch.tensor(world_of_map))[None].expand(len(a), 3),  # noqa: E731
                               torch.from_numpy(a)).numpy()
    trajs = [np.c_[rng.uniform(0, 8, (20, 2)), rng.uniform(-3, 3, 20)] for _ in range(4)]
    estimates = [to_map(t) for t in trajs]
    estimates[1] = estimates[1].copy()
    estimates[1][5:8, 0] += 1.0  # three steps a metre off (in map axes: a metre in the world too)
    goals = np.array([t[-1] for t in trajs])
    goal_map = to_map(goals)
    goal_map[2, 1] += 0.5
    errors = map_errors(estimates, trajs, goal_map, goals)
    np.testing.assert_allclose(errors["goal_map_error_m"], [0, 0, 0.5, 0], atol=1e-6)
    np.testing.assert_allclose(errors["localization_error_max_m"], [0, 1, 0, 0], atol=1e-6)
    np.testing.assert_allclose(errors["localization_error_median_m"], 0, atol=1e-6)
