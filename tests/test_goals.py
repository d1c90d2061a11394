"""Goals: the SSD filter, centring, threshold calibration, precision/recall, the filter-goals stage."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
import yaml

from minav_core import goals, store
from minav_core.config import GoalsConfig


def _cfg(**kw) -> GoalsConfig:
    return GoalsConfig(**kw)


def test_valid_goals_with_an_absolute_threshold():
    ssd = np.array([0.01, 0.03, 0.02, 0.05], np.float32)
    index = goals.valid_goals(ssd, _cfg(ssd_threshold=0.02, ssd_quantile=None))
    np.testing.assert_array_equal(index, [1, 3])
    assert index.dtype == np.int64


@pytest.mark.parametrize("q, rejected", [(0.0, 0), (0.1, 10), (0.25, 25), (0.999, 99)])
def test_valid_goals_with_a_quantile_rejects_that_lowest_fraction(q, rejected):
    ssd = np.random.default_rng(0).permutation(100).astype(np.float32) / 100
    index = goals.valid_goals(ssd, _cfg(ssd_quantile=q))
    assert index.size == 100 - rejected
    assert ssd[index].min() > np.sort(ssd)[rejected - 1] if rejected else index.size == 100
    assert goals.ssd_threshold(ssd, _cfg(ssd_quantile=q)) < ssd[index].min()


def test_a_threshold_that_rejects_everything_is_a_clear_error():
    with pytest.raises(ValueError, match="filter_goals.ssd_threshold: 0.5 rejects every frame"):
        goals.valid_goals(np.full(10, 0.1, np.float32), _cfg(ssd_threshold=0.5, ssd_quantile=None))


def test_centring_removes_the_common_component():
    rng = np.random.default_rng(0)
    common = rng.normal(size=64)
    emb = common + 0.1 * rng.normal(size=(500, 64))
    emb = (emb / np.linalg.norm(emb, axis=1, keepdims=True)).astype(np.float16)
    raw = emb.astype(np.float32)
    assert (raw[:250] * raw[250:]).sum(1).mean() > 0.9  # everything looks alike before
    center = goals.embedding_center(emb)
    np.testing.assert_allclose(center, raw.mean(0), atol=1e-5)
    centred = goals.apply_center(emb, center)
    np.testing.assert_allclose(np.linalg.norm(centred, axis=1), 1.0, atol=1e-5)
    assert abs((centred[:250] * centred[250:]).sum(1).mean()) < 0.05  # and unrelated after
    as_torch = goals.apply_center(torch.from_numpy(raw), center)
    np.testing.assert_allclose(as_torch.numpy(), centred, atol=1e-6)
    np.testing.assert_allclose(goals.apply_center(raw, np.zeros(64, np.float32)),
                               raw / np.linalg.norm(raw, axis=1, keepdims=True), atol=1e-6)


def _synthetic_walks(n_episodes=20, steps=200, seed=0):
    """Random walks on a 10 m x 10 m plane; embeddings are random Fourier features of the position
    (similar for nearby positions, unrelated far apart), plus a common component and noise."""
    rng = np.random.default_rng(seed)
    start = rng.uniform(0, 10, size=(n_episodes, 1, 2))
    xy = np.clip(start + np.cumsum(rng.normal(scale=0.15, size=(n_episodes, steps, 2)), axis=1), 0, 10)
    xy = xy.reshape(-1, 2)
    freq = rng.normal(scale=1.5, size=(2, 256))
    phase = rng.uniform(0, 2 * np.pi, 256)
    emb = np.cos(xy @ freq + phase) + 3.0 + 0.2 * rng.normal(size=(xy.shape[0], 256))
    emb /= np.linalg.norm(emb, axis=1, keepdims=True)
    pose = np.concatenate([xy, np.zeros((xy.shape[0], 1))], axis=1)
    return emb.astype(np.float32), np.arange(1, n_episodes + 1) * steps, pose


def test_calibration_separates_near_from_far_without_ground_truth():
    emb, ends, pose = _synthetic_walks()
    cfg = _cfg(near_steps=2, far_steps=40)
    center = goals.embedding_center(emb)
    result = goals.calibrate_thresholds(emb, ends, cfg, center=center)
    reward, success = result["reward_threshold"], result["success_threshold"]
    assert -1 < success <= reward <= 1
    assert result["near_median"] > result["far_median"] + 0.3
    rng = np.random.default_rng(1)
    (ni, nj), (fi, fj) = goals.near_far_pairs(ends, emb.shape[0], cfg, rng)
    near = goals.pair_cosine(emb, ni, nj, center)
    far = goals.pair_cosine(emb, fi, fj, center)
    assert (near >= reward).mean() >= 0.45  # about half of the same-place pairs earn the reward
    assert (far >= reward).mean() <= 0.012  # and hardly any of the elsewhere pairs
    truth = goals.threshold_precision_recall(emb, pose, {"reward": reward}, center=center, n_frames=1500)
    assert truth["pose_near_pairs"] > 100 and truth["reward_precision"] > 0.8
    # raw cosine is dominated by the common component: calibration on it would be meaningless
    assert goals.calibrate_thresholds(emb, ends, cfg)["far_median"] > 0.8


def test_calibration_needs_long_enough_episodes():
    emb = np.eye(6, dtype=np.float32)
    with pytest.raises(ValueError, match="filter_goals.near_steps"):
        goals.calibrate_thresholds(emb, np.array([2, 4, 6]), _cfg(near_steps=2, far_steps=40))


def test_pose_near_wraps_the_heading():
    a = np.array([[0.0, 0.0, np.deg2rad(179)], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    b = np.array([[0.3, 0.0, np.deg2rad(-179)], [0.6, 0.0, 0.0], [0.0, 0.0, np.deg2rad(50)]])
    np.testing.assert_array_equal(goals.pose_near(a, b), [True, False, False])


def test_precision_recall_on_a_known_case():
    emb = np.array([[1, 0], [1, 0], [0, 1], [0, 1]], np.float32)
    pose = np.array([[0, 0, 0], [0.1, 0, 0], [5, 5, 0], [9, 9, 0]], np.float32)
    # pairs: (0,1) near & cos 1; (2,3) far & cos 1; the rest far & cos 0
    out = goals.threshold_precision_recall(emb, pose, {"reward": 0.5, "never": 1.5})
    assert out["pose_pairs"] == 6 and out["pose_near_pairs"] == 1
    assert out["reward_precision"] == 0.5 and out["reward_recall"] == 1.0
    assert out["never_precision"] is None and out["never_recall"] == 0.0


# ---------------------------------------------------------------- the filter-goals stage
def _write_shard(root, name, n, ssd, seed):
    emb, ends, pose = _synthetic_walks(n_episodes=2, steps=n // 2, seed=seed)
    frames = np.random.default_rng(seed).integers(0, 256, (n, 16, 16, 3), dtype=np.uint8)
    store.write_trajectory_shard(root / f"data/traj/{name}.zarr", frames, np.zeros((n, 3), np.float32),
                                 ends, pose.astype(np.float32), {}, chunk_rows=32)
    store.write_embedding_shard(root / f"data/emb/{name}.zarr", emb, ssd, {"encoder": {"id": "synthetic"},
                                                                           "id": "synthetic"})


def test_filter_goals_stage_writes_goals_stats_metrics_and_plots(tmp_path, monkeypatch):
    from stages import filter_goals

    monkeypatch.chdir(tmp_path)
    ssd_a = np.linspace(0.0, 0.1, 120, dtype=np.float32)  # first quarter below 0.025
    ssd_b = np.full(80, 0.05, np.float32)
    ssd_b[:10] = 0.001
    _write_shard(tmp_path, "a", 120, ssd_a, 0)
    _write_shard(tmp_path, "b", 80, ssd_b, 1)
    params = {"collect": {"shards": [{"name": "a", "seed": 0, "minutes": 1}, {"name": "b", "seed": 1, "minutes": 1}]},
              "filter_goals": {"ssd_threshold": 0.025, "ssd_quantile": None, "near_steps": 2, "far_steps": 20}}
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params))
    filter_goals.main(tmp_path / "params.yaml")

    data = np.load("data/goals/goals.npz")
    expected = np.concatenate([np.flatnonzero(ssd_a > 0.025), 120 + np.arange(10, 80)])
    np.testing.assert_array_equal(data["goal_index"], expected)
    assert data["center"].shape == (256,) and np.abs(data["center"]).sum() > 0
    stats = json.loads((tmp_path / "data/goals/stats.json").read_text())
    metrics = json.loads((tmp_path / "metrics/goals.json").read_text())
    for key in ["reward_threshold", "success_threshold", "ssd_threshold", "kept_fraction", "n_frames", "n_goals"]:
        assert key in metrics and key in stats
    assert stats["encoder"] == {"id": "synthetic"} and metrics["n_frames"] == 200
    assert metrics["kept_fraction"] == pytest.approx(expected.size / 200)
    assert metrics["success_threshold"] <= metrics["reward_threshold"]
    assert "reward_precision" in metrics and "success_recall" in metrics
    assert all(not isinstance(v, (dict, list)) for v in metrics.values())
    assert (tmp_path / "plots/ssd_hist.png").stat().st_size > 1000
    assert (tmp_path / "plots/ssd_extremes.png").stat().st_size > 1000


def test_filter_goals_rejects_an_embedding_shard_out_of_step(tmp_path, monkeypatch, capsys):
    from stages import filter_goals

    monkeypatch.chdir(tmp_path)
    _write_shard(tmp_path, "a", 40, np.full(40, 0.05, np.float32), 0)
    store.write_embedding_shard(tmp_path / "data/emb/a.zarr", np.eye(30, 8, dtype=np.float32),
                                np.ones(30, np.float32), {})
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(
        {"collect": {"shards": [{"name": "a", "seed": 0, "minutes": 1}]}}))
    with pytest.raises(SystemExit):
        filter_goals.main(tmp_path / "params.yaml")
    assert "30 embeddings but" in capsys.readouterr().err and not (tmp_path / "data/goals").exists()


def test_filter_goals_rejects_shards_from_different_encoders(tmp_path, monkeypatch, capsys):
    from stages import filter_goals

    monkeypatch.chdir(tmp_path)
    _write_shard(tmp_path, "a", 40, np.full(40, 0.05, np.float32), 0)
    _write_shard(tmp_path, "b", 40, np.full(40, 0.05, np.float32), 1)
    store.write_embedding_shard(tmp_path / "data/emb/b.zarr", np.eye(40, 8, dtype=np.float32), np.ones(40, np.float32),
                                {"encoder": {"id": "synthetic", "precision": "bf16"}})
    (tmp_path / "params.yaml").write_text(yaml.safe_dump({"collect": {"shards": [
        {"name": "a", "seed": 0, "minutes": 1}, {"name": "b", "seed": 1, "minutes": 1}]}}))
    with pytest.raises(SystemExit):
        filter_goals.main(tmp_path / "params.yaml")
    assert "encoder differs from data/emb/a.zarr in precision" in capsys.readouterr().err


def test_filter_goals_names_shards_of_different_embedding_dims(tmp_path, monkeypatch, capsys):
    from stages import filter_goals

    monkeypatch.chdir(tmp_path)
    _write_shard(tmp_path, "a", 40, np.full(40, 0.05, np.float32), 0)
    _write_shard(tmp_path, "b", 40, np.full(40, 0.05, np.float32), 1)
    store.write_embedding_shard(tmp_path / "data/emb/b.zarr", np.eye(40, 8, dtype=np.float32), np.ones(40, np.float32),
                                {"encoder": {"id": "synthetic"}, "id": "synthetic"})  # the same encoder attrs
    (tmp_path / "params.yaml").write_text(yaml.safe_dump({"collect": {"shards": [
        {"name": "a", "seed": 0, "minutes": 1}, {"name": "b", "seed": 1, "minutes": 1}]}}))
    with pytest.raises(SystemExit):
        filter_goals.main(tmp_path / "params.yaml")
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "256-d: data/emb/a.zarr; 8-d: data/emb/b.zarr" in err, err
