"""`minav navigate` in the simulator: the loop's stopping rules, its log and latency report.

The artifact of most tests is a real, untrained one (the built-in thumbnail encoder and a
fresh actor, saved with checkpoint.save_policy): they check the deployment loop. The last
one runs the default pipeline's shipped policy (tests/assets/default_policy) to a goal.
"""

import json
import os
from pathlib import Path

import numpy as np
import pytest
import yaml

from minav_core.checkpoint import save_policy
from minav_core.choice import CriticChoice
from minav_core.config import EncodeConfig, Params
from minav_core.critic import TwinCritic
from minav_core.deploy import Navigator
from minav_core.drivers.navigate import navigate
from minav_core.encoders import load_encoder
from minav_core.policy import Actor, ActorSpec
from minav_core.sim.robot import SimRobot
from minav_core.sim.world import World
from tests.pipeline_params import tiny_params


def _untrained_artifact(directory: Path, choice: bool = False) -> Path:
    params = Params.model_validate(tiny_params())
    encoder = load_encoder(EncodeConfig(model="thumbnail", feature="grid", grid=4, input_height=32, input_width=32,
                                        device="cpu"))
    dim = encoder.info["dim"]
    policy = Actor(ActorSpec(feature_dim=dim, history=2, hidden=16, layers=1, projector=0, layer_norm=False, last_init=0.5))
    if choice:  # the critic's choice among 8 random candidates: a stochastic policy
        policy = CriticChoice(policy, TwinCritic(dim, 2, 16, 1, 0, False), candidates=8, seed=0)
    r = params.robot
    meta = {"step": 0, "mode": "image", "encoder": encoder.info, "thresholds": {"reward": 0.99, "success": 0.99},
            "robot": {"vx_max": r.vx_max, "vy_max": r.vy_max, "w_max": r.w_max, "control_hz": r.control_hz,
                      "smooth_hz": r.smooth_hz}, "world": params.world.name}
    return save_policy(directory, policy, meta)


@pytest.fixture(scope="module")
def artifact(tmp_path_factory):
    return _untrained_artifact(tmp_path_factory.mktemp("policy") / "policy")


@pytest.fixture(scope="module")
def choice_artifact(tmp_path_factory):
    return _untrained_artifact(tmp_path_factory.mktemp("choice") / "policy", choice=True)


@pytest.fixture()
def sim():
    params = Params.model_validate(tiny_params())
    world = World.from_config(params.world)
    with SimRobot(world, params.robot, params.camera) as robot:
        robot.reset(world.sample_free_poses(np.random.default_rng(0), 1, clearance=0.5)[0])
        yield robot


def test_goal_in_view_is_reached_at_once(artifact, sim):
    result = navigate(sim, Navigator(artifact), sim.observe().copy(), max_steps=5)
    assert result.reached and result.steps == 0 and len(result.records) == 1
    assert result.records[0]["similarity"] == pytest.approx(1.0, abs=1e-3)


def test_step_limit_ends_a_run_that_never_looks_like_the_goal(artifact, sim):
    start = sim.pose.copy()
    goal = sim.batch.render_at((start + np.array([0.0, 0.0, np.pi]))[None])[0]  # the view behind the robot
    result = navigate(sim, Navigator(artifact), goal, max_steps=4)
    assert not result.reached and result.steps == 4 and len(result.records) == 5
    assert [r["step"] for r in result.records] == [0, 1, 2, 3, 4]
    assert all(r["similarity"] < 0.99 and r["latency_ms"] > 0 for r in result.records)
    assert not np.allclose(result.records[-1]["pose"], start)  # the commands moved the robot
    np.testing.assert_allclose(result.records[0]["pose"], start, atol=1e-4)
    assert "executed" in result.records[0] and result.median_latency_ms > 0


def test_navigate_in_the_simulator_follows_the_evaluation_episode(artifact):
    """From an evaluation task's start towards its goal image, the deployment loop (one robot,
    Navigator) drives the same trajectory as the batched evaluator on that task."""
    from minav_core.evaluate import Evaluator

    params = Params.model_validate(tiny_params(evaluate={"max_steps": 6, "goals": 2, "starts": 1, "batch": 2}))
    evaluator = Evaluator(params)
    expected = evaluator.policy_dir(artifact).trajectories
    world, tasks = evaluator.world, evaluator.tasks
    with SimRobot(world, params.robot, params.camera) as robot:
        for i in range(len(tasks)):
            robot.reset(tasks.start_pose[i])
            goal = evaluator.goal_images[tasks.goal_id[i]]
            result = navigate(robot, Navigator(artifact), goal, max_steps=len(expected[i]) - 1)
            poses = np.array([r["pose"] for r in result.records])
            np.testing.assert_allclose(poses, expected[i], atol=2e-3)


def test_evaluate_stage_chunks_side_by_side_give_the_episodes_of_one_process(artifact, choice_artifact, tmp_path):
    """The evaluate stage spreads its policies' chunks over processes: the episodes are those of
    one process running them in turn (tasks, goal images and each chunk's draws are seeded)."""
    from stages.evaluate import run_policies

    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(tiny_params(evaluate={"max_steps": 6, "goals": 2, "starts": 2, "batch": 2})))
    runs = [("choice", choice_artifact), ("actor", artifact)]
    done = []
    alone, side_by_side = run_policies(path, runs, processes=1), run_policies(path, runs, processes=2, done=done.append)
    assert list(side_by_side) == ["choice", "actor"] and sorted(done) == ["actor", "actor", "choice", "choice"]
    for name in alone:
        assert len(alone[name].episodes) == 4 and int(alone[name].episodes["steps"].sum()) > 0
        assert alone[name].episodes.equals(side_by_side[name].episodes)
        for a, b in zip(alone[name].trajectories, side_by_side[name].trajectories):
            np.testing.assert_array_equal(a, b)
    # A policy held to the first chunk's episodes (the stage's baselines) runs exactly those.
    head = run_policies(path, [("actor", artifact)], processes=1, episodes={"actor": 2})["actor"]
    assert len(head.episodes) == 2
    assert head.episodes.equals(alone["actor"].episodes.iloc[:2])
    for a, b in zip(head.trajectories, alone["actor"].trajectories[:2]):
        np.testing.assert_array_equal(a, b)


def test_a_chunk_repeats_whatever_ran_before_it(choice_artifact):
    """Chunk 1 alone gives the episodes it gives after chunk 0 (its candidate draws restart
    from its own seed), so chunks can run in any order and process."""
    from minav_core.evaluate import Evaluator

    evaluator = Evaluator(Params.model_validate(tiny_params(evaluate={"max_steps": 6, "goals": 2, "starts": 2, "batch": 2})))
    prepared = evaluator.prepared(choice_artifact)
    after, alone = evaluator.chunks(prepared, [0, 1])[1], evaluator.chunks(prepared, [1])[0]
    assert after.index == alone.index == 1
    for key in after.part:
        np.testing.assert_array_equal(after.part[key], alone.part[key])


def test_navigate_stage_logs_every_step_and_reports_latency(artifact, tmp_path, monkeypatch, capsys):
    from stages.navigate import main

    (tmp_path / "params.yaml").write_text(yaml.safe_dump(tiny_params()))
    monkeypatch.chdir(tmp_path)
    main(policy=artifact, max_steps=3, eval_task=1, log=tmp_path / "nav.jsonl")
    out = capsys.readouterr().out
    lines = [json.loads(line) for line in (tmp_path / "nav.jsonl").read_text().splitlines()]
    assert 1 <= len(lines) <= 4 and set(lines[0]) >= {"step", "command", "similarity", "latency_ms", "pose"}
    assert "Latency per step (encode + policy): median" in out and "ground truth:" in out


def test_navigate_stage_rejects_a_bad_goal_in_one_line(artifact, tmp_path, monkeypatch, capsys):
    from stages.navigate import main

    (tmp_path / "params.yaml").write_text(yaml.safe_dump(tiny_params()))
    (tmp_path / "goal.png").write_bytes(b"not an image")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_info:
        main(policy=artifact, goal=tmp_path / "goal.png", max_steps=3)
    err = capsys.readouterr().err
    assert exit_info.value.code == 1 and err.count("\n") == 1 and "goal.png: not a decodable PNG/JPEG image" in err


ROOT = Path(__file__).resolve().parents[1]
# The policy `dvc repro` ships on the default params.yaml (standard world, the sim encoder, the
# distance embedding, 256 wide; SR 25.0% over the evaluation's 200 tasks, 2026-12-17), copied from data/select/policy.
# Regenerate after a change to the defaults: dvc repro && rm -r tests/assets/default_policy &&
# cp -r data/select/policy tests/assets/default_policy (with its encoder/: the sim encoder's own git blobs)
DEFAULT_POLICY = ROOT / "tests/assets/default_policy"


def test_trained_policy_reaches_an_evaluation_goal():
    """The default pipeline's shipped policy, run by the deployment loop from the evaluation's
    starts (nearest first), stops (on the similarity proxy) within the ground-truth success
    radius of a goal. MINAV_TRAINED_POLICY / MINAV_TRAINED_PARAMS point it at another artifact and its params."""
    from minav_core.config import load_params
    from minav_core.evaluate import Evaluator
    from minav_core.relabel import pose_reached
    import torch

    params = load_params(os.environ.get("MINAV_TRAINED_PARAMS", str(ROOT / "params.yaml")))
    evaluator = Evaluator(params)
    tasks, cfg = evaluator.tasks, params.evaluate
    navigator = Navigator(os.environ.get("MINAV_TRAINED_POLICY", str(DEFAULT_POLICY)))
    with SimRobot(evaluator.world, params.robot, params.camera) as robot:
        for i in np.argsort(tasks.shortest, kind="stable"):  # the nearest starts first: the likeliest reached
            robot.reset(tasks.start_pose[i])
            result = navigate(robot, navigator, evaluator.goal_images[tasks.goal_id[i]], cfg.max_steps)
            final = torch.tensor(result.records[-1]["pose"], dtype=torch.float64)
            goal = torch.as_tensor(tasks.goal_pose[i], dtype=torch.float64)
            if result.reached and bool(pose_reached(final, goal, cfg.success_distance, cfg.success_heading_deg)):
                return  # task i: reached, and stopped there by the proxy
    pytest.fail(f"no evaluation task reached (proxy stop within the success radius) in {len(tasks)}")


def test_a_robot_that_reports_its_pose_gives_its_step_odometry():
    from minav_core.drivers.navigate import step_odometry

    odometry, last = step_odometry(None, [1.0, 2.0, np.pi / 2])
    assert odometry is None and last.tolist() == [1.0, 2.0, np.pi / 2]  # the first frame: nothing moved yet
    odometry, last = step_odometry(last, [1.0, 2.5, np.pi / 2 + 0.1])  # 0.5 m along its heading, turning left
    np.testing.assert_allclose(odometry, [0.5, 0.0, 0.1], atol=1e-12)
    assert step_odometry(last, None) == (None, None)  # a real driver reports no pose: no odometry
