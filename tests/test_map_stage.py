"""The map stage: a map of the recorded frames where the shards allow one, and a named
reason (that only map mode stops on) where they do not."""

import json

import numpy as np
import pytest
import yaml

from minav_core import store
from minav_core.config import load_params
from minav_core.dataset import DatasetError, load_offline_data
from minav_core.thumbnails import thumbnails
from stages import map as map_stage
from tests._corridor import write_corridor


def test_the_map_stage_maps_simulator_shards(tmp_path, monkeypatch):
    params = write_corridor(tmp_path, {"s0": 3}, length=40)
    monkeypatch.chdir(tmp_path)
    map_stage.main(params)
    metrics = json.loads((tmp_path / "metrics/map.json").read_text())
    with np.load(tmp_path / "data/map/map.npz") as z:
        assert z["poses"].shape == (120, 3) and z["closures"].shape == (metrics["closures"], 2)
        thumbs = z["thumbs"]
    size = load_params(params).map.thumbnail_size
    traj = store.open_trajectory_shard(tmp_path / "data/traj/s0.zarr")
    np.testing.assert_allclose(thumbs[:40], thumbnails(store.read_frames(traj, 0, 40), size).numpy(), atol=2e-3)
    assert thumbs.shape == (120, 3 * size * size)
    assert metrics["frames"] == 120 and metrics["map_error_median_m"] >= 0


def test_shards_without_odometry_get_no_map_and_map_mode_names_why(tmp_path, monkeypatch, capsys):
    params = write_corridor(tmp_path, {"s0": 2}, length=30)
    shard = store.open_trajectory_shard(tmp_path / "data/traj/s0.zarr")
    store.write_trajectory_shard(tmp_path / "data/traj/s0.zarr", np.asarray(shard.frames[:]), shard.actions,
                                 shard.episode_ends, None, {"world": "corridor"})  # a robot's shard without odometry
    monkeypatch.chdir(tmp_path)
    map_stage.main(params)
    assert "map: off (a shard records no odometry" in capsys.readouterr().err
    assert json.loads((tmp_path / "metrics/map.json").read_text())["off"].startswith("a shard records no odometry")
    raw = yaml.safe_load(params.read_text())
    raw["train"] = {"mode": "map", "reward": "map"}
    params.write_text(yaml.safe_dump(raw))
    with pytest.raises(DatasetError, match=r"data/map/map\.npz: the map stage built no map \(a shard records no odometry"):
        load_offline_data(load_params(params), tmp_path)


def test_odometry_tracks_run_across_the_episodes_of_shards_that_drove_on(tmp_path):
    params = write_corridor(tmp_path, {"s0": 2, "s1": 3}, length=30)
    shard = store.open_trajectory_shard(tmp_path / "data/traj/s1.zarr")
    store.write_trajectory_shard(tmp_path / "data/traj/s1.zarr", np.asarray(shard.frames[:]), shard.actions,
                                 shard.episode_ends, shard.pose, {"episode_start": "continue"})
    data = load_offline_data(load_params(params), tmp_path)
    assert data.track_end[:60].tolist() == data.ep_end[:60].tolist()  # s0 teleported between its episodes
    assert data.track_end[60:].tolist() == [149] * 90 and data.ep_end[60:].unique().tolist() == [89, 119, 149]


def test_odometry_tracks_run_on_across_shards_that_drove_on_from_the_one_before(tmp_path):
    params = write_corridor(tmp_path, {"s0": 2, "s1": 2, "s2": 1}, length=30)
    for name, attrs in (("s0", {"episode_start": "continue"}), ("s1", {"episode_start": "continue", "after": "s0"}),
                        ("s2", {"episode_start": "continue", "after": "s1"})):
        shard = store.open_trajectory_shard(tmp_path / f"data/traj/{name}.zarr")
        store.write_trajectory_shard(tmp_path / f"data/traj/{name}.zarr", np.asarray(shard.frames[:]), shard.actions,
                                     shard.episode_ends, shard.pose, attrs)
    data = load_offline_data(load_params(params), tmp_path)
    assert data.track_end.tolist() == [149] * 150  # one drive: s0 -> s1 -> s2
    # a shard that drove on from one that is not the shard before it in the list starts a track of its own
    shard = store.open_trajectory_shard(tmp_path / "data/traj/s2.zarr")
    store.write_trajectory_shard(tmp_path / "data/traj/s2.zarr", np.asarray(shard.frames[:]), shard.actions,
                                 shard.episode_ends, shard.pose, {"episode_start": "continue", "after": "s0"})
    data = load_offline_data(load_params(params), tmp_path)
    assert data.track_end.tolist() == [119] * 120 + [149] * 30
