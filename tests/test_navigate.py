"""`minav navigate` in the simulator: the loop's stopping rules, its log and latency report.

The artifact of most tests is a real, untrained one (the built-in thumbnail encoder and a
fresh actor, saved with checkpoint.save_policy): they check the deployment loop
(tests/test_shipping.py runs the default pipeline's shipped policy, tests/assets/default_policy).
"""

import json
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
from minav_core.ship import LOCALIZER_KEYS
from tests._artifact_meta import checkpoint_meta, thumbnail_info
from tests.pipeline_params import tiny_params


SIMILARITY_ARRIVAL = {"rule": "similarity", "distance": 0.5, "heading_deg": 45.0}


def _untrained_artifact(directory: Path, choice: bool = False) -> Path:
    dim = thumbnail_info()["dim"]  # the thumbnail encoder, checkpoint_meta's default
    policy = Actor(ActorSpec(feature_dim=dim, history=2, hidden=16, layers=1, projector=0, layer_norm=False, last_init=0.5))
    if choice:  # the critic's choice among 8 random candidates: a stochastic policy
        policy = CriticChoice(policy, TwinCritic(dim, 2, 16, 1, 0, False), candidates=8, seed=0)
    return save_policy(directory, policy, checkpoint_meta(success=0.99, arrival=SIMILARITY_ARRIVAL))


def _map_artifact(directory: Path) -> Path:
    """An untrained map-mode artifact whose map is a short exploration's frames at their true
    poses, with the critic's choice (per-robot candidate streams) and the map arrival rule."""
    import torch

    from minav_core.collect import explore
    from minav_core.config import MapConfig
    from minav_core.dataset import fit_state_norm
    from minav_core.deploy import embed_frames
    from minav_core.thumbnails import thumbnails

    params = Params.model_validate(tiny_params())
    encoder = load_encoder(EncodeConfig(model="thumbnail", feature="grid", grid=4, input_height=32, input_width=32,
                                        device="cpu"))
    world = World.from_config(params.world)
    data = explore(world, params.robot, params.camera, params.collect, 5, 120)
    bank = embed_frames(encoder, data.frames, None)
    cfg = MapConfig()
    actor = Actor(ActorSpec(feature_dim=4, history=2, hidden=16, layers=1, projector=0, layer_norm=False, last_init=0.5))
    policy = CriticChoice(actor, TwinCritic(4, 2, 16, 1, 0, False), candidates=8, seed=3,
                          goal_speeds=(params.robot.vx_max, params.robot.vy_max))
    meta = checkpoint_meta("map", encoder.info, success=0.5, state_norm=fit_state_norm(data.pose),
                           localizer={k: getattr(cfg, k) for k in LOCALIZER_KEYS},
                           map={"bank": bank, "poses": torch.from_numpy(data.pose),
                                "thumbs": thumbnails(data.frames, cfg.thumbnail_size)},
                           arrival={"rule": "map", "distance": 0.5, "heading_deg": 45.0})
    return save_policy(directory, policy, meta)


@pytest.fixture(scope="module")
def artifact(tmp_path_factory):
    return _untrained_artifact(tmp_path_factory.mktemp("policy") / "policy")


@pytest.fixture(scope="module")
def choice_artifact(tmp_path_factory):
    return _untrained_artifact(tmp_path_factory.mktemp("choice") / "policy", choice=True)


@pytest.fixture(scope="module")
def map_artifact(tmp_path_factory):
    return _map_artifact(tmp_path_factory.mktemp("map") / "policy")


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


@pytest.mark.parametrize("which", ["artifact", "map_artifact"])
def test_navigate_in_the_simulator_repeats_the_evaluation_episode_step_for_step(which, request):
    """The deployment loop (one robot, Navigator, its wheel odometer and random stream) drives
    the evaluator's episode of the same task step for step: the same poses, the same step of
    declared arrival and so the same outcome."""
    from minav_core.evaluate import Evaluator, PolicySpec, run_steps

    policy_dir = request.getfixturevalue(which)
    params = Params.model_validate(tiny_params(evaluate={"max_steps": 8, "compare_steps": 0, "goals": 2, "starts": 2,
                                                         "batch": 3}))
    evaluator = Evaluator(params, seed=params.evaluate.heldout_seed)
    result = evaluator.run(PolicySpec("policy", policy_dir))
    tasks, steps = evaluator.tasks, run_steps(params, evaluator.tasks)
    for i in range(len(tasks)):
        with SimRobot(evaluator.world, params.robot, params.camera, odometer=params.odometer,
                      odometer_seed=[params.odometer.seed, tasks.seed, i]) as robot:
            robot.reset(tasks.start_pose[i])
            goal = evaluator.goal_images[tasks.goal_id[i]]
            run = navigate(robot, Navigator(policy_dir), goal, max_steps=steps, stream=int(tasks.streams([i])[0]))
        poses = np.array([r["pose"] for r in run.records])
        np.testing.assert_allclose(poses, result.trajectories[i], atol=1e-3)
        row = result.episodes.iloc[i]
        assert run.reached == (row["declared_step"] >= 0)
        assert run.steps == row["steps"]


def test_the_policy_stops_itself_and_is_judged_there(map_artifact):
    """An episode ends where the policy declares arrival; success is the truth at that step,
    and the goal passed through without a declaration counts only as the diagnostic."""
    from minav_core.evaluate import Evaluator, PolicySpec, outcomes, summarize

    params = Params.model_validate(tiny_params(evaluate={"max_steps": 10, "compare_steps": 14, "goals": 2, "starts": 2,
                                                         "batch": 4}))
    evaluator = Evaluator(params)
    df = evaluator.run(PolicySpec("policy", map_artifact)).episodes
    declared = df["declared_step"] >= 0
    assert (df.loc[declared, "steps"] == df.loc[declared, "declared_step"]).all()
    assert (df.loc[~declared, "steps"] == 14).all()  # ran on to the comparison limit
    o = outcomes(df)
    assert (o["success"] == (declared & (df["declared_step"] <= 10) & df["there_at_declared"])).all()
    s = summarize(df)
    assert s["limit_steps"] == 10 and summarize(df, 14)["limit_steps"] == 14
    assert s["false_stop_rate"] == pytest.approx(((o["declared"]) & ~o["success"]).mean())
    assert s["success_rate"] <= s["passthrough_success_rate"] or s["success_rate"] <= o["declared"].mean()


def test_evaluate_stage_chunks_side_by_side_give_the_episodes_of_one_process(artifact, choice_artifact, tmp_path):
    """The evaluate stage spreads its policies' chunks over processes: the episodes are those of
    one process running them in turn (tasks, goal images and each episode's draws are seeded)."""
    from minav_core.evaluate import PolicySpec
    from minav_core.eval_runner import run_policies

    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(tiny_params(evaluate={"max_steps": 6, "goals": 2, "starts": 2, "batch": 2})))
    runs = [PolicySpec("choice", choice_artifact), PolicySpec("actor", artifact, arrival=SIMILARITY_ARRIVAL)]
    done = []
    alone, side_by_side = run_policies(path, runs, processes=1), run_policies(path, runs, processes=2, done=done.append)
    assert list(side_by_side) == ["choice", "actor"] and sorted(done) == ["actor", "actor", "choice", "choice"]
    for name in alone:
        assert len(alone[name].episodes) == 4 and int(alone[name].episodes["steps"].sum()) > 0
        assert alone[name].episodes.equals(side_by_side[name].episodes)
        for a, b in zip(alone[name].trajectories, side_by_side[name].trajectories):
            np.testing.assert_array_equal(a, b)
    # A policy held to the first chunk's episodes (the stage's baselines) runs exactly those.
    head = run_policies(path, [PolicySpec("actor", artifact)], processes=1, episodes={"actor": 2})["actor"]
    assert len(head.episodes) == 2
    assert head.episodes.equals(alone["actor"].episodes.iloc[:2])
    for a, b in zip(head.trajectories, alone["actor"].trajectories[:2]):
        np.testing.assert_array_equal(a, b)


def test_a_chunk_repeats_whatever_ran_before_it(choice_artifact):
    """Chunk 1 alone gives the episodes it gives after chunk 0 (each episode's draws come from
    its own stream), so chunks can run in any order and process."""
    from minav_core.evaluate import Evaluator, PolicySpec

    evaluator = Evaluator(Params.model_validate(tiny_params(evaluate={"max_steps": 6, "goals": 2, "starts": 2, "batch": 2})))
    prepared = evaluator.prepared(PolicySpec("choice", choice_artifact))
    after, alone = evaluator.chunks(prepared, [0, 1])[1], evaluator.chunks(prepared, [1])[0]
    assert after.index == alone.index == 1
    for key in after.part:
        np.testing.assert_array_equal(after.part[key], alone.part[key])


def test_an_artifact_without_an_arrival_rule_is_refused_in_one_line(artifact, tmp_path):
    import shutil

    from minav_core.checkpoint import CheckpointError

    old = tmp_path / "old"
    shutil.copytree(artifact, old)
    config = json.loads((old / "config.json").read_text())
    del config["arrival"]
    (old / "config.json").write_text(json.dumps(config))
    with pytest.raises(CheckpointError, match="no arrival rule .* re-ship it with `dvc repro ship`"):
        Navigator(old)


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
