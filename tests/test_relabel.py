"""Offline data loading and hindsight relabelling on a synthetic corridor written through the store."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from minav_core import store
from minav_core.config import load_params
from minav_core.dataset import DatasetError, load_offline_data
from minav_core.relabel import HindsightSampler, geometric_offsets, rows, stack_indices, transition_starts
from tests._corridor import CENTRES, corridor_x, features, write_corridor

LENGTH = 30


def corridor(tmp_path, **train):
    """Two shards (3 + 2 episodes of 30 frames), goals = frames with x > 0.5."""
    p = write_corridor(tmp_path, {"s0": 3, "s1": 2}, length=LENGTH, goal_filter=lambda x: x > 0.5, train=train)
    params = load_params(p)
    return params, load_offline_data(params, tmp_path), corridor_x(tmp_path, p)


def test_episode_bounds_span_shards(tmp_path):
    _, data, _ = corridor(tmp_path)
    assert data.n_frames == 5 * LENGTH and data.n_episodes == 5
    starts = np.arange(5) * LENGTH
    np.testing.assert_array_equal(data.ep_start.numpy(), np.repeat(starts, LENGTH))
    np.testing.assert_array_equal(data.ep_end.numpy(), np.repeat(starts + LENGTH - 1, LENGTH))


def test_rows_gathers_what_indexing_gathers():
    table = torch.randn(50, 7)
    for shape in ((13,), (4, 5), (0,), (2, 3, 2)):
        idx = torch.randint(50, shape)
        assert torch.equal(rows(table, idx), table[idx])
    assert torch.equal(rows(torch.arange(50), torch.tensor([[3, 4], [49, 0]])), torch.tensor([[3, 4], [49, 0]]))


def test_geometric_offsets_have_the_expected_law():
    gen = torch.Generator().manual_seed(0)
    for p in (0.5, 0.9, 0.99):
        k = geometric_offsets(400_000, p, gen).double()
        assert k.min() >= 1
        assert abs(k.mean().item() - 1 / (1 - p)) < 0.02 / (1 - p)  # mean 1/(1-p)
        assert abs((k == 1).double().mean().item() - (1 - p)) < 0.005  # P(K=1) = 1-p


def test_future_goals_stay_inside_the_episode_after_t(tmp_path):
    params, data, _ = corridor(tmp_path, critic_future=1.0, critic_uniform=0.0, geom_p=0.9)
    t, g, _ = HindsightSampler(data, params.train).sample_indices(20_000)
    assert torch.all(g > t) and torch.all(g <= data.ep_end[t]) and torch.all(data.ep_start[g] == data.ep_start[t])
    # min(t + k, T): offsets that run past the end land on the last frame, the rest are exact
    k = (g - t).double()
    room = (data.ep_end[t] - t).double()
    inside = k < room
    mean_k = k[room >= LENGTH - 1].mean().item()  # t at episode start: truncation at 29 barely bites at p=0.9
    assert abs(mean_k - 10 * (1 - 0.9 ** (LENGTH - 1))) < 0.4 and inside.any()


def test_transitions_never_start_at_an_episode_last_frame(tmp_path):
    params, data, _ = corridor(tmp_path)
    starts = transition_starts(data.ep_end)
    assert starts.numel() == data.n_frames - data.n_episodes and torch.all(starts < data.ep_end[starts])
    t, _, _ = HindsightSampler(data, params.train).sample_indices(20_000)
    assert torch.all(t < data.ep_end[t])


def test_uniform_and_actor_goals_come_only_from_the_goal_set(tmp_path):
    params, data, x = corridor(tmp_path, critic_future=0.0, critic_uniform=1.0)
    valid = set(data.goal_index.tolist())
    assert valid == set(np.flatnonzero(x > 0.5).tolist())
    _, g, ga = HindsightSampler(data, params.train).sample_indices(20_000)
    assert set(g.tolist()) <= valid and set(ga.tolist()) <= valid
    assert len(set(g.tolist())) > 0.9 * len(valid)  # uniform: (almost) every goal drawn
    params, data, _ = corridor(tmp_path, critic_future=1.0, critic_uniform=0.0)
    _, g, ga = HindsightSampler(data, params.train).sample_indices(20_000)
    assert set(ga.tolist()) <= valid and not set(g.tolist()) <= valid  # actor uniform even when critic is future


def test_goal_mixture_proportions(tmp_path):
    params, data, _ = corridor(tmp_path, critic_current=0.2, critic_future=0.3, critic_uniform=0.5)
    t, g, _ = HindsightSampler(data, params.train).sample_indices(50_000)
    current = (g == t).double().mean().item()
    future = ((g > t) & (g <= data.ep_end[t])).double().mean().item()  # uniform lands here ~1/5 of the time
    assert abs(current - 0.2) < 0.015
    assert abs(future - (0.3 + 0.5 * 0.2)) < 0.05


def test_stacks_repeat_the_first_frame_at_episode_starts(tmp_path):
    params, data, _ = corridor(tmp_path)
    s = int(data.ep_start[LENGTH])  # second episode
    idx = stack_indices(torch.tensor([s, s + 1, s + 5]), data.ep_start, 4)
    assert idx.tolist() == [[s, s, s, s], [s, s, s, s + 1], [s + 2, s + 3, s + 4, s + 5]]
    # and the sampled tensors hold exactly those frames: s_t then s_{t+1}
    sampler = HindsightSampler(data, params.train)
    sampler.sample_indices = lambda n: (torch.tensor([s] * n), torch.tensor([s + 3] * n), torch.tensor([s + 3] * n))
    b = sampler.sample(2)
    f = data.feat
    assert torch.equal(b.state[0], f[[s, s, s, s]].flatten())
    assert torch.equal(b.next_state[0], f[[s, s, s, s + 1]].flatten())
    assert torch.equal(b.goal[0], f[s + 3]) and torch.equal(b.action[0], data.actions[s])


@pytest.mark.parametrize("history,reward_history,scored", [(4, 4, 4), (4, 2, 2), (2, 4, 2)])
def test_similarity_reward_and_done_follow_the_threshold_on_the_next_state(tmp_path, history, reward_history, scored):
    params, data, x = corridor(tmp_path, critic_future=0.5, critic_uniform=0.5, history=history,
                               reward_history=reward_history)
    sampler = HindsightSampler(data, params.train)
    torch.manual_seed(0)
    t, g, ga = sampler.sample_indices(4000)
    sampler.sample_indices = lambda n: (t, g, ga)
    b = sampler.sample(4000)
    emb = features(x)  # the stored features, recomputed independently
    ep_start = data.ep_start.numpy()
    # the newest `scored` frames of s_{t+1}: min(reward_history, history)
    nxt = np.maximum(t.numpy()[:, None] + 1 - np.arange(scored - 1, -1, -1), ep_start[t.numpy()][:, None])
    sim = (emb[nxt] * emb[g.numpy()][:, None]).sum(-1).mean(-1)  # S(s_{t+1}, g)
    expect = (sim >= data.reward_threshold).astype(np.float32)
    clear = np.abs(sim - data.reward_threshold) > 1e-3  # fp16 storage may flip exact ties
    np.testing.assert_array_equal(b.reward.numpy()[clear], expect[clear])
    assert torch.equal(b.done, b.reward) and 0.05 < b.reward.mean() < 0.95


def test_ground_truth_reward_uses_the_next_pose(tmp_path):
    params, data, x = corridor(tmp_path, reward="ground_truth", gt_distance=0.3)
    sampler = HindsightSampler(data, params.train)
    t, g, ga = sampler.sample_indices(4000)
    sampler.sample_indices = lambda n: (t, g, ga)
    r = sampler.sample(4000).reward.numpy()
    dist = np.abs(x[t.numpy() + 1] - x[g.numpy()]) * 5.0  # corridor pose x = 5 m * x, yaw 0
    clear = np.abs(dist - 0.3) > 1e-4
    np.testing.assert_array_equal(r[clear], (dist <= 0.3)[clear].astype(np.float32))
    assert 0.05 < r.mean() < 0.95


def test_n_step_transitions_arrive_n_frames_later_inside_the_episode(tmp_path):
    params, data, _ = corridor(tmp_path, n_step=3)
    sampler = HindsightSampler(data, params.train)
    starts = sampler.starts
    assert bool(torch.all(starts + 3 <= data.ep_end[starts]))  # three recorded successors
    assert starts.numel() == 5 * (LENGTH - 3)
    s = int(data.ep_start[LENGTH])  # second episode
    sampler.sample_indices = lambda n: (torch.tensor([s] * n), torch.tensor([s + 9] * n), torch.tensor([s + 9] * n))
    b = sampler.sample(2)
    f = data.feat
    assert torch.equal(b.state[0], f[[s, s, s, s]].flatten())
    assert torch.equal(b.next_state[0], f[[s, s + 1, s + 2, s + 3]].flatten())  # s_{t+3}
    assert torch.equal(b.action[0], data.actions[s])  # a_t: the first of the three recorded actions


def test_n_step_reward_is_the_discounted_first_arrival(tmp_path):
    params, data, x = corridor(tmp_path, reward="ground_truth", gt_distance=0.3, n_step=4, gamma=0.9)
    sampler = HindsightSampler(data, params.train)
    t, g, ga = sampler.sample_indices(4000)
    sampler.sample_indices = lambda n: (t, g, ga)
    b = sampler.sample(4000)
    t_, g_ = t.numpy(), g.numpy()
    dist = np.stack([np.abs(x[t_ + j] - x[g_]) * 5.0 for j in range(1, 5)], 1)  # pose x = 5 m * x
    clear = np.all(np.abs(dist - 0.3) > 1e-4, axis=1)
    hit = dist <= 0.3
    first = np.where(hit.any(1), hit.argmax(1), -1)  # j - 1 of the first arrival
    expect = np.where(first >= 0, 0.9 ** first, 0.0).astype(np.float32)
    np.testing.assert_allclose(b.reward.numpy()[clear], expect[clear], rtol=1e-6)
    np.testing.assert_array_equal(b.done.numpy()[clear], (first >= 0)[clear].astype(np.float32))
    assert (0 < expect).mean() > 0.05 and ((0 < expect) & (expect < 1)).any()  # some later arrivals


def test_n_step_longer_than_every_episode_fails_naming_the_key(tmp_path):
    params, data, _ = corridor(tmp_path, n_step=LENGTH)  # episodes of 30 frames have 29 successors at most
    with pytest.raises(ValueError, match="train.n_step"):
        HindsightSampler(data, params.train)


def test_one_step_is_the_default_and_fqe_keeps_it(tmp_path):
    from minav_core.fqe import fqe_sampler

    params, data, _ = corridor(tmp_path, n_step=4)
    assert HindsightSampler(data, params.train).n_step == 4
    assert fqe_sampler(data, params).n_step == 1  # FQE values the policy step by step
    params1, _, _ = corridor(tmp_path / "one")
    assert params1.train.n_step == 1


def test_fqe_fits_on_future_goals_in_the_share_asked(tmp_path):
    from minav_core.fqe import fqe_sampler

    params, data, _ = corridor(tmp_path)

    def ahead_and_in_g(share: float) -> tuple[float, float]:
        p = params.model_copy(update={"fqe": params.fqe.model_copy(update={"future_goals": share})})
        t, g, _ = fqe_sampler(data, p, seed=0).sample_indices(4000)
        ahead = (g > t) & (g <= data.ep_end[t])  # a later frame of t's own episode
        return float(ahead.float().mean()), float(torch.isin(g, data.goal_index).float().mean())

    ahead, in_g = ahead_and_in_g(0.0)
    assert in_g == 1.0 and ahead < 0.3  # all uniform over G: t's own future only by chance (1 episode in 5)
    ahead, in_g = ahead_and_in_g(0.5)
    assert 0.5 < ahead < 0.7 and in_g < 1.0  # half from the geometric future, the rest uniform over G


def test_state_mode_builds_pose_features(tmp_path):
    params, data, x = corridor(tmp_path, mode="state", reward="ground_truth")
    assert data.feat.shape == (5 * LENGTH, 4) and data.center is None
    c, s = data.state_norm["center"], data.state_norm["scale"]
    np.testing.assert_allclose(data.feat[:, 0].numpy(), (5 * x - c[0]) / s, atol=1e-5)
    assert data.feat[:, 0].abs().max() <= 1 + 1e-5
    np.testing.assert_allclose(data.feat[:, 2:].numpy(), np.tile([1.0, 0.0], (5 * LENGTH, 1)), atol=1e-6)  # cos, sin of yaw 0


def test_centring_subtracts_the_center_and_renormalizes(tmp_path):
    center = np.full(16, 0.1, np.float32)
    p = write_corridor(tmp_path, {"s0": 2}, length=LENGTH, center=center)
    params = load_params(p)
    data = load_offline_data(params, tmp_path)
    emb = features(corridor_x(tmp_path, p)).astype(np.float16).astype(np.float32) - center
    np.testing.assert_allclose(data.feat.numpy(), emb / np.linalg.norm(emb, axis=1, keepdims=True), atol=1e-5)
    assert torch.allclose(data.center, torch.from_numpy(center))


def test_inconsistent_shards_fail_with_the_file_named(tmp_path):
    p = write_corridor(tmp_path, {"s0": 2, "s1": 1}, length=LENGTH)
    params = load_params(p)
    emb = store.open_embedding_shard(tmp_path / "data/emb/s1.zarr")
    store.write_embedding_shard(tmp_path / "data/emb/s1.zarr", emb.embeddings[:-1], emb.ssd[:-1], emb.attrs)
    with pytest.raises(DatasetError, match=r"s1\.zarr.*29 embeddings for 30"):
        load_offline_data(params, tmp_path)
    np.savez(tmp_path / "data/goals/goals.npz", goal_index=np.array([0, 10_000]), center=np.zeros(16, np.float32))
    store.write_embedding_shard(tmp_path / "data/emb/s1.zarr", emb.embeddings, emb.ssd, emb.attrs)
    with pytest.raises(DatasetError, match=r"goals\.npz.*outside"):
        load_offline_data(params, tmp_path)


def test_state_mode_needs_ground_truth_reward(tmp_path):
    with pytest.raises(Exception, match="train.mode=state needs train.reward=ground_truth"):
        corridor(tmp_path, mode="state")


def test_geometric_inversion_matches_the_pmf():
    """P(K = k) = p^(k-1) (1-p) for the first few k (not only the mean)."""
    gen = torch.Generator().manual_seed(1)
    p = 0.7
    k = geometric_offsets(300_000, p, gen)
    for j in range(1, 6):
        assert abs((k == j).double().mean().item() - p ** (j - 1) * (1 - p)) < 0.004
    assert math.isclose(k.double().var().item(), p / (1 - p) ** 2, rel_tol=0.03)


def test_map_mode_reads_the_map_and_rewards_arrivals_in_it(tmp_path):
    """train.mode map: the state is the map's poses (not the shards' true ones), the map reward
    fires where the map pose reaches the goal's, and the embeddings stay beside them as the bank;
    a map of another length fails naming its file."""
    p = write_corridor(tmp_path, {"s0": 2}, length=LENGTH, train={"mode": "map", "reward": "map", "n_step": 1})
    params = load_params(p)
    with pytest.raises(DatasetError, match=r"data/map/map\.npz: not found \(run the map stage first\)"):
        load_offline_data(params, tmp_path)
    x = corridor_x(tmp_path, p)
    shifted = np.stack([x * 0 + 5.0, 10 * x, np.full_like(x, np.pi / 2)], 1).astype(np.float32)  # the map's own frame
    (tmp_path / "data/map").mkdir()
    np.savez(tmp_path / "data/map/map.npz", poses=shifted[:-1])
    with pytest.raises(DatasetError, match=rf"map\.npz: poses has shape \[{len(x) - 1}, 3\] and mapped \[{len(x) - 1}\], "
                                           rf"expected \[{len(x)}, 3\]"):
        load_offline_data(params, tmp_path)
    np.savez(tmp_path / "data/map/map.npz", poses=shifted)
    data = load_offline_data(params, tmp_path)
    assert data.mode == "map" and torch.equal(data.pose, torch.from_numpy(shifted))
    assert data.bank.shape == (len(x), len(CENTRES)) and data.feat.shape == (len(x), 4)
    t, far = torch.arange(len(x) - 1), torch.full((len(x) - 1,), int(np.argmax(np.abs(x - x[0]))))
    assert float(HindsightSampler(data, params.train).reward(t, far[:, None], far).mean()) < 0.5  # far in the map too
    np.savez(tmp_path / "data/map/map.npz", poses=np.zeros_like(shifted))  # a map that puts every frame in one place
    sampler = HindsightSampler(load_offline_data(params, tmp_path), params.train)
    assert bool((sampler.reward(t, far[:, None], far) == 1).all())  # the map's poses decide, not the true ones


def test_map_mode_leaves_out_the_episodes_off_the_map(tmp_path):
    p = write_corridor(tmp_path, {"s0": 3}, length=LENGTH, train={"mode": "map", "reward": "map"})
    params = load_params(p)
    x = corridor_x(tmp_path, p)
    mapped = np.ones(len(x), bool)
    mapped[LENGTH:2 * LENGTH] = False  # the second episode: no closure joins it to the others
    (tmp_path / "data/map").mkdir()
    thumbs = np.arange(len(x) * 2, dtype=np.float16).reshape(len(x), 2)
    np.savez(tmp_path / "data/map/map.npz", poses=np.stack([x, x, x], 1).astype(np.float32), mapped=mapped, thumbs=thumbs)
    image = params.train.model_copy(update={"mode": "image", "reward": "similarity"})
    full = load_offline_data(params.model_copy(update={"train": image}), tmp_path)
    data = load_offline_data(params, tmp_path)
    assert data.n_frames == 2 * LENGTH and data.n_episodes == 2
    assert data.ep_start.tolist() == [0] * LENGTH + [LENGTH] * LENGTH
    assert data.ep_end.tolist() == [LENGTH - 1] * LENGTH + [2 * LENGTH - 1] * LENGTH
    np.testing.assert_allclose(data.pose[LENGTH:, 0].numpy(), x[2 * LENGTH:])  # the third episode, renumbered
    assert torch.equal(data.bank[LENGTH:], full.feat[2 * LENGTH:])
    assert torch.equal(data.actions[LENGTH:], full.actions[2 * LENGTH:])
    np.testing.assert_array_equal(data.thumbs[LENGTH:].numpy(), thumbs[2 * LENGTH:])  # the goal placement's, kept alike
    kept_goals = full.goal_index[(full.goal_index < LENGTH) | (full.goal_index >= 2 * LENGTH)]
    assert torch.equal(data.goal_index, torch.where(kept_goals >= 2 * LENGTH, kept_goals - LENGTH, kept_goals))
    np.savez(tmp_path / "data/map/map.npz", poses=np.zeros((len(x), 3), np.float32), mapped=np.zeros(len(x), bool))
    with pytest.raises(DatasetError, match=r"map\.npz: the map holds none of the frames"):
        load_offline_data(params, tmp_path)
    np.savez(tmp_path / "data/map/map.npz", poses=np.stack([x, x, x], 1).astype(np.float32), thumbs=thumbs[1:])
    with pytest.raises(DatasetError, match=rf"map\.npz: thumbs has shape \[{len(x) - 1}, 2\], expected \[{len(x)}, T\]"):
        load_offline_data(params, tmp_path)
