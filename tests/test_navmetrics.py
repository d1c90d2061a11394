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
    """The empty 8 m room, a 32-px camera and the random CNN for the proxy."""
    import torch

    from minav_core.config import EncodeConfig, Params
    from minav_core.deploy import embed_frames
    from minav_core.encoders import load_encoder
    from minav_core.evaluate import EvalTasks, Proxy
    from minav_core.sim.world import World

    params = Params.model_validate({
        "world": {"name": "simple"}, "camera": {"width": 32, "height": 32},
        "collect": {"shards": [{"name": "s0", "seed": 0, "minutes": 1}]},
        "evaluate": {"max_steps": 12, "success_distance": 0.5, "success_heading_deg": 45.0}})
    world = World.from_config(params.world)
    # Two goals straight ahead of their starts (2 m along +x, 2 m along +y; cell centres, so the
    # graph's shortest path is the straight line), and the same two with the robot facing away.
    goals = np.array([[4.5, 4.5, 0.0], [5.5, 5.5, np.pi / 2]])
    starts = np.array([[2.5, 4.5, 0.0], [5.5, 3.5, np.pi / 2], [2.5, 4.5, np.pi], [5.5, 3.5, -np.pi / 2]])
    goal_id = np.array([0, 1, 0, 1])
    shortest = np.asarray(world.shortest_path_length(starts[:, :2], goals[goal_id, :2]))
    tasks = EvalTasks(goal_id, goals[goal_id], starts, shortest, goals)
    encoder = load_encoder(EncodeConfig(model="random-cnn", feature="grid", grid=2, input_height=32, input_width=32))
    torch.set_num_threads(1)
    proxy = Proxy(lambda frames, poses: embed_frames(encoder, frames, None), threshold=0.99, history=4)
    return params, world, tasks, proxy


def _drive_forward():
    from minav_core.evaluate import EvalPolicy

    return EvalPolicy("forward", lambda stack, goal: np.tile([1.0, 0.0, 0.0], (goal.shape[0], 1)), None)


def test_evaluated_episodes_follow_the_metric_definitions(room):
    from minav_core.evaluate import run_episodes, summarize
    from minav_core.sim.robot import SimBatch

    params, world, tasks, proxy = room
    with SimBatch(world, params.robot, params.camera, n=1) as sim:
        goal_images = sim.render_at(tasks.goal_poses)
    result = run_episodes(world, params, tasks, _drive_forward(), proxy, goal_images, batch=4)
    df = result.episodes
    assert list(df["success"]) == [True, True, False, False]  # facing the goal: reached; facing away: not
    assert (df["steps"][2:] == params.evaluate.max_steps).all()
    np.testing.assert_allclose(df["time_s"], df["steps"] / params.robot.control_hz)
    np.testing.assert_allclose(df["ref_time_s"], df["shortest_m"] / params.robot.vx_max)
    np.testing.assert_allclose(df["shortest_m"][:2], [2.0, 2.0], atol=1e-9)  # one straight line each
    # Forward at <= vx_max: reaching 0.5 m short of the goal takes at least (l* - 0.5) / vx_max.
    assert (df["time_s"][:2] >= (df["shortest_m"][:2] - 0.5) / params.robot.vx_max).all()
    assert (df["final_distance_m"][:2] <= 0.5).all() and (df["final_distance_m"][2:] > 0.5).all()
    for tr, path in zip(result.trajectories, df["path_m"]):
        assert path == pytest.approx(navmetrics.path_length(tr[:, :2]))
    m = summarize(df)
    assert m["success_rate"] == 0.5
    assert m["stl"] == pytest.approx(navmetrics.stl(df["success"], df["time_s"], df["ref_time_s"]))
    assert m["spl"] == pytest.approx(navmetrics.spl(df["success"], df["path_m"], df["shortest_m"]))
    assert 0 < m["spl"] <= 0.5 and 0 < m["stl"] <= 0.5
    assert m["agreement"] == pytest.approx(np.mean(df["success"] == df["proxy_success"]))


def test_batched_episodes_equal_one_robot_at_a_time(room):
    from minav_core.evaluate import run_episodes
    from minav_core.sim.robot import SimBatch

    params, world, tasks, proxy = room
    with SimBatch(world, params.robot, params.camera, n=1) as sim:
        goal_images = sim.render_at(tasks.goal_poses)
    batched = run_episodes(world, params, tasks, _drive_forward(), proxy, goal_images, batch=3)  # 3 + 1 padded
    single = run_episodes(world, params, tasks, _drive_forward(), proxy, goal_images, batch=1)
    cols = ["success", "steps", "path_m", "final_distance_m"]
    pd_equal = batched.episodes[cols].reset_index(drop=True).equals(single.episodes[cols].reset_index(drop=True))
    assert pd_equal, (batched.episodes[cols], single.episodes[cols])


def test_stateful_features_are_told_their_robots(room):
    """A localizer's features learn which robots each call is for: all rows when a chunk's
    episodes begin, then the active ones each step (finished robots drop out); goal images
    are encoded unannounced. Stateful goals (waypoints) are asked for the active rows before
    each act, and the actor gets what they answer."""
    import torch

    from minav_core.evaluate import EvalPolicy, run_episodes
    from minav_core.sim.robot import SimBatch

    params, world, tasks, proxy = room
    with SimBatch(world, params.robot, params.camera, n=1) as sim:
        goal_images = sim.render_at(tasks.goal_poses)
    calls, told, asked = [], [], []

    def features(frames, poses):
        calls.append((told.pop() if told else None, len(frames)))
        return torch.zeros(len(frames), 2)

    def act(stack, goal):
        assert goal.shape[1] == 5  # the goal hook's answer, not the goal images' features
        return np.tile([1.0, 0.0, 0.0], (goal.shape[0], 1))

    def goal(rows, goal_feat):
        asked.append(tuple(rows))
        return torch.zeros(len(rows), 5)

    policy = EvalPolicy("forward", act, features, rows=lambda rows, start: told.append((tuple(rows), start)), goal=goal)
    df = run_episodes(world, params, tasks, policy, proxy, goal_images, batch=4).episodes
    assert calls[0] == (None, len(goal_images))  # the goal images, once
    assert calls[1] == (((0, 1, 2, 3), True), 4)
    steps = [c[0] for c in calls[2:]]
    assert all(not start and len(rows) == n for (rows, start), n in zip(steps, (c[1] for c in calls[2:])))
    assert steps[-1][0] == (2, 3)  # the robots facing away still drive at the end; the others arrived
    assert len(steps) == params.evaluate.max_steps and list(df["success"]) == [True, True, False, False]
    assert asked[0] == (0, 1, 2, 3) and asked[-1] == (2, 3) and len(asked) == params.evaluate.max_steps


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
