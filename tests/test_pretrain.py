"""The project's pretrained simulator encoder: shipped weights load offline through the real path,
a tiny pretraining run goes end to end, and pretraining worlds never collide with pipeline worlds."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from minav_core.config import EncodeConfig, ParamsError, WorldConfig, load_params
from minav_core.encoders import load_encoder
from minav_core.pretrain.config import PretrainParams, load_pretrain_params
from minav_core.pretrain.heldout import ViewSet, place_metrics
from minav_core.pretrain.augment import augment_frames
from minav_core.pretrain.config import AugmentConfig
from minav_core.pretrain.objective import PairSampler, info_nce, motion_loss
from minav_core.pretrain.worlds import (HELDOUT_SEEDS, PIPELINE_SEEDS, PRETRAIN_SEEDS, SeedRangeError,
                                        is_builtin_layout, procedural_map, world_config)
from minav_core.sim.maps import BUILTIN_MAPS, parse_map

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "minav_core/assets/sim_encoder"
SHIPPED_DIM = 192  # documented in the model card and pretrain/README.md: CLS of a hidden-192 ViT


def _standard_views(poses: np.ndarray) -> np.ndarray:
    from minav_core.config import CameraConfig, RobotConfig
    from minav_core.sim.robot import SimBatch
    from minav_core.sim.world import World

    with SimBatch(World.from_config(WorldConfig(name="standard")), RobotConfig(), CameraConfig()) as sim:
        return sim.render_at(poses)


# ---------------------------------------------------------------- the shipped encoder
def test_shipped_encoder_loads_offline_and_gives_unit_norm_features(monkeypatch):
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setenv("TRANSFORMERS_OFFLINE", "1")
    enc = load_encoder(EncodeConfig(model=str(SHIPPED), feature="cls", input_height=128, input_width=128,
                                    device="cpu", precision="fp32"))
    assert enc.info["model_type"] == "dinov3_vit" and enc.info["dim"] == SHIPPED_DIM
    assert enc.info["patch_grid"] == [8, 8]
    # a view, the same place 0.1 m / 5 deg away, and the far corner of the room
    poses = np.array([[2.5, 2.5, 0.8], [2.6, 2.5, 0.9], [7.5, 7.5, -2.3]])
    emb, ssd = enc.encode(_standard_views(poses))
    assert emb.shape == (3, SHIPPED_DIM) and emb.dtype == np.float32 and np.all(ssd > 0)
    np.testing.assert_allclose(np.linalg.norm(emb, axis=1), 1.0, atol=1e-5)
    assert emb[0] @ emb[1] > emb[0] @ emb[2]
    card = (SHIPPED / "README.md").read_text()
    assert "Measured on held-out worlds" in card and "seeds 1000000.." in card


# ---------------------------------------------------------------- seed ranges
def test_seed_ranges_are_disjoint_and_pipeline_params_stay_in_theirs():
    ranges = [PIPELINE_SEEDS, PRETRAIN_SEEDS, HELDOUT_SEEDS]
    for a in range(3):
        for b in range(a + 1, 3):
            assert ranges[a].stop <= ranges[b].start
    params = load_params(ROOT / "params.yaml")
    for seed in [params.world.texture_seed, params.evaluate.seed, params.encode.seed,
                 *[s.seed for s in params.collect.shards]]:
        assert seed in PIPELINE_SEEDS
    pre = load_pretrain_params(ROOT / "pretrain/params.yaml")
    assert all(s in PRETRAIN_SEEDS for s in pre.worlds.seeds)
    assert all(s in HELDOUT_SEEDS for s in pre.heldout.seeds)
    for seed in pre.worlds.seeds:  # every pretraining world: texture seed = world seed, never a built-in map
        _, rows = procedural_map(seed)
        parse_map(rows)
        assert not is_builtin_layout(rows)
    assert world_config(pre.worlds.first_seed).texture_seed == pre.worlds.first_seed


@pytest.mark.parametrize("seed", [0, 1000, PIPELINE_SEEDS.stop - 1, HELDOUT_SEEDS.stop])
def test_pipeline_seeds_never_make_procedural_worlds(seed):
    with pytest.raises(SeedRangeError):
        world_config(seed)


def test_params_reject_pretraining_worlds_outside_their_range(tmp_path):
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump({"worlds": {"first_seed": 0}}))
    with pytest.raises(ParamsError, match="worlds.first_seed"):
        load_pretrain_params(path)
    path.write_text(yaml.safe_dump({"worlds": {"first_seed": PRETRAIN_SEEDS.stop - 2, "count": 5}}))
    with pytest.raises(ParamsError, match="pretraining range"):
        load_pretrain_params(path)
    assert is_builtin_layout(BUILTIN_MAPS["standard"])


# ---------------------------------------------------------------- objective and metrics
def test_pair_sampler_draws_positives_within_the_window_of_the_same_episode():
    ends = np.array([10, 13, 40, 60, 64])
    world = np.array([0, 0, 1, 2, 2])
    sampler = PairSampler(ends, world, positive_steps=3, pairs=60, worlds=2, seed=0)
    for _ in range(20):
        a, p = sampler.sample()
        ep = sampler.episode
        assert np.all(ep[a] == ep[p]) and np.all(a != p) and np.all(np.abs(a - p) <= 3)
        worlds = np.unique(world[ep[a]])
        assert worlds.size == 2


def test_motion_pairs_are_consecutive_frames_of_one_episode_with_one_augmentation_each():
    ends = np.array([10, 13, 40, 60, 64])
    sampler = PairSampler(ends, np.array([0, 0, 1, 2, 2]), positive_steps=3, pairs=4, worlds=2, seed=0)
    now = np.concatenate([sampler.sample_steps(50) for _ in range(20)])
    assert np.all(sampler.episode[now] == sampler.episode[now + 1])
    assert not np.isin(now, ends - 1).any()
    frames = torch.from_numpy(np.random.default_rng(0).integers(0, 256, (6, 16, 16, 3), dtype=np.uint8))
    pairs = frames.repeat_interleave(2, dim=0)  # each frame twice: only the augmentation can differ
    out = augment_frames(pairs, AugmentConfig(), torch.Generator().manual_seed(0), group=2)
    assert torch.equal(out[0::2], out[1::2])
    single = augment_frames(pairs, AugmentConfig(), torch.Generator().manual_seed(0))
    assert not torch.equal(single[0::2], single[1::2])  # group 1: an independent draw per frame
    with pytest.raises(ValueError, match="groups of 2"):
        augment_frames(frames[:3], AugmentConfig(), torch.Generator(), group=2)


def test_motion_loss_is_one_minus_r2_of_the_action():
    actions = torch.randn(256, 3) * torch.tensor([0.5, 0.2, 1.0])
    var = actions.var(0, unbiased=False)
    assert motion_loss(actions, actions, var) == 0
    mean = actions.mean(0).expand_as(actions)
    assert motion_loss(mean, actions, var).item() == pytest.approx(1.0, abs=1e-5)


def test_motion_objective_without_actions_fails_in_one_line():
    from minav_core.pretrain.train import pretrain

    params = PretrainParams.model_validate({"model": {"hidden_size": 32, "layers": 1, "heads": 2, "input_size": 32},
                                            "worlds": {"count": 1},
                                            "train": {"steps": 1, "pairs": 4, "worlds_per_batch": 1, "motion_pairs": 2}})
    frames = np.zeros((20, 32, 32, 3), np.uint8)
    with pytest.raises(ValueError, match="needs one action per frame"):
        pretrain(frames, np.array([10, 20]), np.array([0, 0]), params)


def test_info_nce_rewards_matching_pairs_and_masks_same_place_frames():
    torch.manual_seed(0)
    base = torch.nn.functional.normalize(torch.randn(8, 64), dim=1)
    z = torch.cat([base, base])  # every anchor's positive is identical, others nearly orthogonal
    index = torch.cat([torch.arange(0, 80, 10), torch.arange(0, 80, 10) + 1])
    episode = torch.cat([torch.arange(8), torch.arange(8)])
    good, acc = info_nce(z, index, episode, window=2, temperature=0.1)
    assert acc == 1.0
    shuffled, _ = info_nce(torch.cat([base, base[torch.randperm(8)]]), index, episode, 2, 0.1)
    assert good < shuffled
    # two anchors one step apart in one episode show the same place: masked, not pushed apart
    a0 = base[0]
    same = torch.stack([a0, a0, base[1], base[2]])
    z2 = torch.cat([same, same])
    idx2 = torch.tensor([5, 7, 50, 90, 6, 8, 51, 91])  # anchors, then their positives one step on
    ep2 = torch.tensor([0, 0, 1, 2, 0, 0, 1, 2])
    masked, _ = info_nce(z2, idx2, ep2, window=3, temperature=0.1)
    unmasked, _ = info_nce(z2, idx2, ep2, window=0, temperature=0.1)
    assert masked < unmasked - 0.1


def test_place_metrics_separate_a_pose_encoder_from_noise():
    rng = np.random.default_rng(0)
    db = np.column_stack([rng.uniform(0, 8, (300, 2)), rng.uniform(-np.pi, np.pi, 300)])
    src = rng.choice(300, 60, replace=False)
    query = db[src] + np.column_stack([rng.uniform(-0.1, 0.1, (60, 2)), rng.uniform(-0.1, 0.1, 60)])
    pose = np.concatenate([db, query])
    views = ViewSet("synthetic", np.zeros((360, 4, 4, 3), np.uint8), pose, 300)
    # place code: random Fourier features of (x, y, heading): cosine decays with pose distance
    w = rng.normal(0, 1.5, (3, 256))
    feats = np.column_stack([pose[:, 0], pose[:, 1], pose[:, 2] * 0.6]) @ w
    emb = np.concatenate([np.cos(feats), np.sin(feats)], axis=1)
    emb /= np.linalg.norm(emb, axis=1, keepdims=True)
    good = place_metrics(emb, views)
    noise = rng.normal(size=emb.shape)
    bad = place_metrics(noise / np.linalg.norm(noise, axis=1, keepdims=True), views)
    assert good["recall_at_1"] > 0.9 and good["auc"] > 0.95
    assert bad["recall_at_1"] < 0.2 and abs(bad["auc"] - 0.5) < 0.1
    assert good["curve"][0] > good["curve"][8]  # cosine falls from 0-0.25 m to 2-2.25 m


# ---------------------------------------------------------------- a tiny pretraining run, end to end
def test_tiny_pretraining_run_produces_a_loadable_directory(tmp_path, monkeypatch):
    from stages import pretrain_encoder

    monkeypatch.chdir(tmp_path)
    (tmp_path / "pretrain").mkdir()
    tiny = {"worlds": {"first_seed": PRETRAIN_SEEDS.start + 500, "count": 2},
            "explore": {"steps_per_world": 24, "episode_steps": 12},
            "model": {"patch_size": 16, "hidden_size": 32, "layers": 1, "heads": 2, "input_size": 64},
            "train": {"steps": 3, "pairs": 8, "worlds_per_batch": 2, "positive_steps": 2, "log_every": 1,
                      "motion_pairs": 4}}
    PretrainParams.model_validate(tiny)
    (tmp_path / "pretrain/params.yaml").write_text(yaml.safe_dump(tiny))
    pretrain_encoder.explore()
    pretrain_encoder.main()
    model = tmp_path / "pretrain/data/model"
    assert {"config.json", "model.safetensors", "pretrain.json"} <= {p.name for p in model.iterdir()}
    recipe = json.loads((model / "pretrain.json").read_text())
    assert recipe["frames"] == 48 and recipe["steps"] == 3
    metrics = json.loads((tmp_path / "pretrain/metrics/train.json").read_text())
    assert np.isfinite(metrics["final_loss"])
    curve = (tmp_path / "pretrain/plots/train_curve.csv").read_text().splitlines()
    assert curve[0].split(",")[:4] == ["step", "loss", "accuracy", "motion"] and len(curve) == 4
    pretrain_encoder.main(out=Path("again"))  # seeded: the same bytes again
    assert (tmp_path / "again/model.safetensors").read_bytes() == (model / "model.safetensors").read_bytes()
    enc = load_encoder(EncodeConfig(model=str(model), feature="cls", input_height=64, input_width=64,
                                    device="cpu", precision="fp32"))
    frames = np.random.default_rng(0).integers(0, 256, (3, 128, 128, 3), dtype=np.uint8)
    emb, _ = enc.encode(frames)
    assert emb.shape == (3, 32)
    np.testing.assert_allclose(np.linalg.norm(emb, axis=1), 1.0, atol=1e-5)


def test_pretraining_on_a_shard_without_world_bookkeeping_fails_in_one_line(tmp_path, monkeypatch, capsys):
    from minav_core import store
    from stages import pretrain_encoder

    monkeypatch.chdir(tmp_path)
    n = 16
    store.write_trajectory_shard("plain.zarr", np.zeros((n, 8, 8, 3), np.uint8), np.zeros((n, 3), np.float32),
                                 np.array([8, 16]), None, {"format": "minav-trajectory/1"})
    with pytest.raises(SystemExit) as exc:
        pretrain_encoder.main(params=ROOT / "pretrain/params.yaml", data=Path("plain.zarr"), out=Path("model"))
    assert exc.value.code == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: plain.zarr: attrs.episode_world") and "\n" not in err
    assert not Path("model").exists()
