"""Collection: shard layout and round trip, determinism, coverage metrics, the two stages."""

import json

import numpy as np
import torch
import pytest
import yaml

from minav_core.collect import ShardStart, collect_shard, episode_lengths, explore, read_shard_start, shard_starts
from minav_core.config import load_params
from minav_core.coverage import coverage_metrics, normalized_entropy
from minav_core.noise import make_noise
from minav_core.posegraph import relative_pose
from minav_core.sim.world import World
from minav_core.store import open_trajectory_shard

PARAMS = {
    "world": {"name": "standard"},
    "camera": {"width": 32, "height": 32},
    "collect": {"episode_steps": 25, "frame_chunk": 16,
                "shards": [{"name": "a", "seed": 3, "minutes": 0.5}, {"name": "b", "seed": 4, "minutes": 0.25}]},
}


@pytest.fixture
def params(tmp_path):
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(PARAMS))
    return load_params(path)


# ---------------------------------------------------------------- coverage maths
def test_normalized_entropy_bounds_and_ordering():
    rng = np.random.default_rng(0)
    spread = rng.uniform(0, 8, size=(4000, 2))
    clustered = np.concatenate([rng.normal(4, 0.05, size=(3600, 2)), rng.uniform(0, 8, size=(400, 2))])
    e_spread, e_clustered = normalized_entropy(spread), normalized_entropy(clustered)
    assert 0.85 < e_spread <= 1.0
    assert 0.0 <= e_clustered < 0.5 * e_spread
    assert normalized_entropy(np.ones((100, 3))) == 0.0
    assert normalized_entropy(np.zeros((1, 2))) == 0.0
    # the resolution adapts to N: more samples of the same law keep eta about the same
    assert normalized_entropy(rng.uniform(0, 8, size=(40000, 2))) == pytest.approx(e_spread, abs=0.05)


def test_uniform_actions_cover_more_than_gaussian():
    def pooled(kind):
        return np.concatenate([make_noise(kind, 600, 3, np.random.default_rng(s)) for s in range(12)])

    assert normalized_entropy(pooled("pink_uniform")) > normalized_entropy(pooled("pink_gaussian")) + 0.05
    assert normalized_entropy(pooled("white_uniform")) > normalized_entropy(pooled("white_gaussian")) + 0.05


def test_coverage_metrics_keys():
    rng = np.random.default_rng(2)
    m = coverage_metrics(rng.uniform(0, 5, size=(500, 3)), rng.uniform(-1, 1, size=(500, 3)))
    assert set(m) == {"state_entropy", "action_entropy", "state_action_entropy"}
    assert all(0.0 <= v <= 1.0 for v in m.values())


# ---------------------------------------------------------------- collection
def test_episode_lengths():
    np.testing.assert_array_equal(episode_lengths(60, 25), [25, 25, 10])
    np.testing.assert_array_equal(episode_lengths(50, 25), [25, 25])


def test_collect_shard_layout_round_trip_and_determinism(params, tmp_path):
    spec = params.collect.shards[0]
    path = tmp_path / "traj" / "a.zarr"
    data = collect_shard(path, params, spec)
    shard = open_trajectory_shard(path)
    assert len(shard) == 60 and shard.frames.shape == (60, 32, 32, 3) and shard.frames.dtype == np.uint8
    np.testing.assert_array_equal(shard.episode_ends, [25, 50, 60])
    np.testing.assert_array_equal(shard.actions, data.actions)
    assert data.frames is None  # streamed to the store, not held in memory
    assert shard.actions.dtype == np.float32 and np.abs(shard.actions).max() <= 1.0
    assert shard.pose.dtype == np.float32 and shard.pose.shape == (60, 3)
    world = World.from_config(params.world)
    assert world.is_free(shard.pose[:, :2].astype(float), 0.1).all()
    # the robot drives on across its episodes: it moves continuously
    step = np.linalg.norm(np.diff(shard.pose[:, :2], axis=0), axis=1)
    assert step.max() <= params.robot.vx_max / params.robot.control_hz * 1.2 + 1e-6
    # the wheel odometer's readings: each step's motion to the next frame, in its axes, with its errors
    assert shard.odometry.dtype == np.float32 and shard.odometry.shape == (60, 3)
    true = relative_pose(torch.from_numpy(shard.pose[:-1]).double(), torch.from_numpy(shard.pose[1:]).double()).numpy()
    moved = np.abs(true[:, 0]) > 0.05
    assert np.median(np.abs(shard.odometry[:-1, 0][moved] / true[moved, 0] - 1)) < 0.15
    assert not np.allclose(shard.odometry[:-1], true, atol=1e-3)
    a = shard.attrs
    for key in ("world", "robot", "camera", "control_hz", "action_ranges", "noise", "image_size",
                "package_version", "episode_steps"):
        assert key in a
    assert a["episode_start"] == "continue" and a["odometer"]["kind"] == "sim-wheel"
    assert a["noise"] == {"kind": "pink_uniform", "seed": 3, "beta": 1.0, "ou_theta": 0.15, "ou_sigma": 0.3}
    assert a["image_size"] == [32, 32] and a["action_ranges"]["vx"] == [0.0, params.robot.vx_max]
    assert a["world"]["name"] == "standard" and len(a["world"]["map"]) == 10
    # same params and seed: the same bytes; another seed: other data
    again = explore(world, params.robot, params.camera, params.collect, spec.seed, 60)
    np.testing.assert_array_equal(again.frames, shard.frames[...])
    np.testing.assert_array_equal(again.actions, data.actions)
    other = explore(world, params.robot, params.camera, params.collect, 99, 60, with_frames=False)
    assert other.frames is None and not np.array_equal(other.actions, data.actions)


def test_continuing_episodes_drive_on_from_where_the_last_ended(params):
    world = World.from_config(params.world)
    steps = params.robot.vx_max / params.robot.control_hz * 1.2 + 1e-6
    off = params.collect.model_copy(update={"episode_start": "random"})
    reset = explore(world, params.robot, params.camera, off, 3, 75, with_frames=False)
    drove = explore(world, params.robot, params.camera, params.collect, 3, 75, with_frames=False)
    np.testing.assert_array_equal(drove.episode_ends, reset.episode_ends)
    np.testing.assert_array_equal(drove.pose[:25], reset.pose[:25])  # the same first episode
    jumps = lambda d: np.linalg.norm(d.pose[d.episode_ends[:-1], :2] - d.pose[d.episode_ends[:-1] - 1, :2], axis=1)  # noqa: E731
    assert jumps(drove).max() <= steps  # one step's motion across each episode boundary
    assert jumps(reset).max() > 1.0  # a teleport to a random pose


def test_shards_drive_on_from_where_the_one_before_ended(params, tmp_path):
    world = World.from_config(params.world)
    starts = shard_starts(world, params)
    assert starts[0] == ShardStart("a") and starts[1].after == "a"
    a = collect_shard(tmp_path / "a.zarr", params, params.collect.shards[0], starts[0])
    np.testing.assert_allclose(starts[1].pose, a.end_pose)  # the replay without frames drove as the collection did
    b = collect_shard(tmp_path / "b.zarr", params, params.collect.shards[1], starts[1])
    np.testing.assert_allclose(b.pose[0], a.end_pose, atol=1e-6)
    assert open_trajectory_shard(tmp_path / "b.zarr").attrs["after"] == "a"
    # a's last odometry reading is the step into b's first frame
    last = relative_pose(torch.from_numpy(a.pose[-1:]).double(), torch.from_numpy(b.pose[:1]).double()).numpy()[0]
    assert np.abs(a.odometry[-1, :2] - last[:2]).max() < 0.02
    teleported = shard_starts(world, params.model_copy(update={"collect": params.collect.model_copy(
        update={"shard_start": "random"})}))
    assert teleported == [ShardStart("a"), ShardStart("b")]


def test_a_shard_start_file_that_is_missing_malformed_or_another_shards_is_named(tmp_path):
    path = tmp_path / "a.json"
    for text, expected in ((None, "missing"), ("{", "not JSON"), ('{"shard": "a", "pose": [1, 2]}', "expected"),
                           ('{"shard": "b", "after": null, "pose": null}', "the start of shard 'b', expected 'a'")):
        if text is not None:
            path.write_text(text)
        with pytest.raises(ValueError, match=expected) as err:
            read_shard_start(path, "a")
        assert str(path) in str(err.value) and "\n" not in str(err.value)
    path.write_text('{"shard": "a", "after": "z", "pose": [1, 2, 0.5]}')
    assert read_shard_start(path, "a") == ShardStart("a", (1.0, 2.0, 0.5), "z")


def test_noise_kind_changes_the_data(params):
    world = World.from_config(params.world)
    white = params.collect.model_copy(update={"noise": "white_uniform"})
    pink = explore(world, params.robot, params.camera, params.collect, 1, 50, with_frames=False)
    flat = explore(world, params.robot, params.camera, white, 1, 50, with_frames=False)
    lag1 = [np.corrcoef(d.actions[1:25, 2], d.actions[:24, 2])[0, 1] for d in (pink, flat)]
    assert lag1[0] > lag1[1] + 0.3  # pink commands are smooth in time, white ones are not


# ---------------------------------------------------------------- stages
def test_collect_and_coverage_stages(tmp_path, monkeypatch, capsys):
    from stages import collect as collect_stage
    from stages import coverage as coverage_stage
    from stages import starts as starts_stage

    monkeypatch.chdir(tmp_path)
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(PARAMS))
    with pytest.raises(SystemExit):
        collect_stage.main("a")  # no start yet
    assert "data/starts/a.json: missing" in capsys.readouterr().err and not (tmp_path / "data/traj").exists()
    starts_stage.main()
    assert "starts (continue): | a -> b -> data/starts" in capsys.readouterr().out
    collect_stage.main("a", seed=3, minutes=0.5)
    collect_stage.main("b")
    assert (tmp_path / "data/traj/a.zarr").is_dir() and (tmp_path / "data/traj/b.zarr").is_dir()
    assert not list((tmp_path / "data/traj").glob("*.tmp"))
    assert "collect b: 30 frames in 2 episodes (0.25 robot-min, on from a" in capsys.readouterr().out
    coverage_stage.main()
    metrics = json.loads((tmp_path / "metrics/collect.json").read_text())
    assert metrics["frames"] == 90 and metrics["episodes"] == 5
    for key in ("state_entropy", "action_entropy", "state_action_entropy"):
        assert 0.0 < metrics[key] <= 1.0
    png = (tmp_path / "plots/collect_trajectories.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_collect_stage_rejects_unknown_shard(tmp_path, monkeypatch, capsys):
    from stages import collect as collect_stage

    monkeypatch.chdir(tmp_path)
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(PARAMS))
    with pytest.raises(SystemExit) as exit_:
        collect_stage.main("nope")
    assert exit_.value.code == 1
    err = capsys.readouterr().err.strip()
    assert "collect.shards" in err and "'nope'" in err and "\n" not in err
    with pytest.raises(SystemExit):
        collect_stage.main("a", seed=4, minutes=0.5)  # dvc.yaml's copy of the entry disagrees with params
    assert "--seed 4 does not match collect.shards[a].seed = 3" in capsys.readouterr().err
    assert not (tmp_path / "data").exists()


def test_coverage_stage_names_a_missing_shard(tmp_path, monkeypatch, capsys):
    from stages import coverage as coverage_stage

    monkeypatch.chdir(tmp_path)
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(PARAMS))
    with pytest.raises(SystemExit):
        coverage_stage.main()
    assert "data/traj/a.zarr" in capsys.readouterr().err
    assert not (tmp_path / "metrics/collect.json").exists()
