"""The distance embedding: it learns distances on the corridor, travels inside the actor,
and its artifact round-trips or fails with one line naming the file."""

from __future__ import annotations

import pytest
import torch

from minav_core.config import DistanceConfig, TrainConfig, load_params
from minav_core.dataset import load_offline_data
from minav_core.distance import (EmbeddingError, distance_spearman, embed_features, fit_embedding, load_embedding,
                                 save_embedding)
from minav_core.policy import Actor, ActorSpec, FrameEmbedding, split_embedding, with_embedding
from minav_core.relabel import HindsightSampler
from tests._corridor import TRAIN as CORRIDOR_TRAIN, write_corridor

SMALL = DistanceConfig(dim=4, steps=1500, width=64, batch_size=128)
TRAIN = TrainConfig(**CORRIDOR_TRAIN, precision="fp32")  # the corridor's image features and similarity reward


@pytest.fixture(scope="module")
def corridor(tmp_path_factory):
    root = tmp_path_factory.mktemp("corridor")
    return load_offline_data(load_params(write_corridor(root, {"s0": 20}, length=100)), root)


@pytest.fixture(scope="module")
def fit(corridor):
    return fit_embedding(corridor, SMALL, TRAIN)


def test_learned_distances_rank_true_distances(corridor, fit):
    torch.manual_seed(0)
    untrained = FrameEmbedding(corridor.feature_dim, SMALL.width, SMALL.dim).eval()
    before, after = distance_spearman(untrained, corridor, 0), fit.stats["embedding_distance_spearman"]
    assert after > 0.8 and after > before + 0.2, (before, after)


def test_embedded_features_are_standardized(corridor, fit):
    z = embed_features(fit.embedding, corridor.feat)
    assert z.shape == (corridor.n_frames, SMALL.dim)
    assert z.mean(0).abs().max() < 1e-3 and abs(float(z.std(0).mean()) - 1) < 1e-3


def test_actor_with_embedding_reads_raw_features(corridor, fit):
    inner = Actor(ActorSpec(feature_dim=SMALL.dim, history=2, hidden=16, layers=2, projector=0, layer_norm=True, last_init=0.5))
    full = with_embedding(inner, fit.embedding)
    raw = corridor.feat[:30].reshape(10, 3, -1)  # [B, history + goal, D]
    inside = embed_features(fit.embedding, raw.flatten(0, 1)).reshape(10, -1)
    torch.testing.assert_close(full.act(raw.flatten(1)), inner.act(inside))
    assert full.spec.feature_dim == corridor.feature_dim and not any(p.requires_grad for p in full.embedding.parameters())
    embedding, back = split_embedding(full)  # what FQE fits its critic on
    assert embedding is full.embedding and back.spec == inner.spec
    torch.testing.assert_close(back.act(inside), inner.act(inside))


def test_sampler_observes_embedded_features_and_rewards_raw_ones(corridor, fit):
    z = embed_features(fit.embedding, corridor.feat)
    plain, embedded = (HindsightSampler(corridor, TRAIN, seed=3, obs_feat=f) for f in (None, z))
    a, b = plain.sample(64), embedded.sample(64)
    assert b.obs.shape[1] == (TRAIN.history + 1) * SMALL.dim
    torch.testing.assert_close(a.reward, b.reward)  # same draws, same rewards: scored on data.feat
    assert a.reward.sum() > 0


def test_embedding_round_trips_and_off(tmp_path, corridor, fit):
    save_embedding(tmp_path / "on", fit.embedding, fit.stats)
    loaded = load_embedding(tmp_path / "on")
    torch.testing.assert_close(embed_features(loaded, corridor.feat), embed_features(fit.embedding, corridor.feat))
    assert load_embedding(save_embedding(tmp_path / "off", None, {})) is None


def test_bad_embedding_artifacts_fail_naming_the_file(tmp_path, fit):
    with pytest.raises(EmbeddingError, match="config.json: not found"):
        load_embedding(tmp_path / "missing")
    d = save_embedding(tmp_path / "d", fit.embedding, {})
    (d / "embedding.safetensors").write_bytes(b"not a tensor file")
    with pytest.raises(EmbeddingError, match=r"embedding\.safetensors: missing, corrupt"):
        load_embedding(d)
    (d / "config.json").write_text('{"format": "something-else", "dim": 4}')
    with pytest.raises(EmbeddingError, match="format is 'something-else'"):
        load_embedding(d)


def test_fqe_splits_one_shared_embedding_and_refuses_two(fit):
    from pathlib import Path

    from minav_core.checkpoint import CheckpointError
    from minav_core.fqe import shared_embedding

    inner = Actor(ActorSpec(feature_dim=SMALL.dim, history=2, hidden=16, layers=2, projector=0, layer_norm=True))
    other = FrameEmbedding(fit.embedding.net[0].in_features, SMALL.width, SMALL.dim)
    same = [with_embedding(inner, fit.embedding) for _ in range(2)]
    embedding, actors = shared_embedding(same, [Path("a"), Path("b")])
    assert embedding is same[0].embedding and all(a.spec.feature_dim == SMALL.dim for a in actors)
    with pytest.raises(CheckpointError, match="b: its distance embedding differs"):
        shared_embedding([same[0], with_embedding(inner, other)], [Path("a"), Path("b")])


def test_probe_sees_the_embedding_every_n_steps_and_changes_nothing(corridor):
    cfg = SMALL.model_copy(update={"steps": 30})
    seen = []
    probed = fit_embedding(corridor, cfg, TRAIN, probe=lambda step, phi: seen.append((step, distance_spearman(phi, corridor, 0))),
                           probe_every=10)
    plain = fit_embedding(corridor, cfg, TRAIN)
    assert [s for s, _ in seen] == [10, 20, 30] and all(-1 <= r <= 1 for _, r in seen)
    for a, b in zip(probed.embedding.state_dict().values(), plain.embedding.state_dict().values()):
        assert torch.equal(a, b)
