"""The critic's choice among candidate actions (choice.CriticChoice) and its checkpoints."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from minav_core.checkpoint import CheckpointError, load_policy, read_config, save_policy
from minav_core.choice import CANDIDATE_ROWS, CriticChoice
from minav_core.config import TrainConfig, load_params
from minav_core.critic import TwinCritic
from minav_core.dataset import load_offline_data
from minav_core.policy import Actor, ActorSpec, FrameEmbedding, with_embedding
from minav_core.relabel import HindsightSampler, stack_indices
from minav_core.td3bc import TD3BC, train_loop
from tests._artifact_meta import checkpoint_meta
from tests._corridor import corridor_x, features, write_corridor

D, K, H = 10, 4, 2  # raw feature size, embedded size, stacked frames


def _policy(candidates: int = 32, seed: int = 0, critics: int = 2, tie: float = 0.0) -> CriticChoice:
    torch.manual_seed(0)
    inner = Actor(ActorSpec(feature_dim=K, history=H, hidden=16, layers=2, projector=0, layer_norm=True, last_init=0.5))
    actor = with_embedding(inner, FrameEmbedding(D, 8, K))
    return CriticChoice(actor, TwinCritic(K, H, 16, 2, 0, True, members=critics), candidates, seed, tie)


@torch.no_grad()
def _replayed_values(policy: CriticChoice, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The candidates [B, n, 3] and their min-Q values [B, n] of the policy's next call, by hand."""
    policy.reset_generator()
    z, b, n = policy.embed(obs), obs.shape[0], policy.candidates + 1
    u = torch.rand(b, n, 3, generator=policy.gen) * 2 - 1
    u[:, 0] = policy.actor.act(obs)
    q = policy.critic.q_obs(z[:, None].expand(b, n, -1).reshape(-1, z.shape[1]), u.reshape(-1, 3)).min(0).values.view(b, n)
    policy.reset_generator()
    return u, q


def _obs(n: int = 9) -> torch.Tensor:
    return torch.randn(n, (H + 1) * D, generator=torch.Generator().manual_seed(1))


def test_choice_is_the_argmax_of_min_q_over_the_actor_and_the_drawn_candidates():
    policy, obs = _policy(), _obs()
    chosen = policy.act(obs)
    policy.reset_generator()  # replay the same draws by hand
    z = policy.embed(obs)  # the critic reads the embedded frames, as the trainer fed it
    assert z.shape == (9, (H + 1) * K)
    u = torch.rand(9, 33, 3, generator=policy.gen) * 2 - 1
    u[:, 0] = policy.actor.act(obs)
    q = policy.critic.q_obs(z[:, None].expand(9, 33, -1).reshape(-1, z.shape[1]), u.reshape(-1, 3)).min(0).values.view(9, 33)
    assert torch.equal(chosen, u[torch.arange(9), q.argmax(1)])
    best_of_actor = q[:, 0]
    assert torch.all(q.max(1).values >= best_of_actor)  # never worse than the actor's own action, by the critic
    assert chosen.abs().max() <= 1 and not torch.equal(chosen, u[:, 0])  # some rows take a candidate


def test_tie_break_takes_the_fastest_forward_of_the_near_best_candidates():
    obs = _obs()
    plain = _policy()
    u, q = _replayed_values(plain, obs)
    assert torch.equal(plain.act(obs), u[torch.arange(9), q.argmax(1)])  # tie 0: the argmax
    spread = float((q.max(1).values - q.min(1).values).min() / q.max(1).values.abs().max())
    tie = 0.3 * spread  # a tolerance that admits some candidates but not all
    policy = _policy(tie=tie)
    chosen = policy.act(obs)
    best = q.max(1, keepdim=True).values
    near = q >= best - tie * best.abs()
    assert torch.all(near.sum(1) >= 1) and torch.any(near.sum(1) > 1) and not torch.all(near)
    fastest = torch.where(near, u[..., 0], torch.full_like(q, -2)).max(1).values
    assert torch.equal(chosen[:, 0], fastest)
    picked = (u == chosen[:, None]).all(-1)  # the chosen row among the candidates
    assert torch.all(picked.sum(1) == 1) and torch.all(near[picked])  # a near-best candidate each time
    assert torch.all(chosen[:, 0] >= u[torch.arange(9), q.argmax(1), 0])  # never slower than the argmax
    with pytest.raises(ValueError, match=r"tie tolerance must lie in \[0, 1\), got 1.5"):
        _policy(tie=1.5)


def test_tie_break_toward_the_goal_reads_the_pose_features(tmp_path):
    torch.manual_seed(0)
    actor = Actor(ActorSpec(feature_dim=4, history=H, hidden=16, layers=2, projector=0, layer_norm=True, last_init=0.5))
    critic = TwinCritic(4, H, 16, 2, 0, True)
    # newest pose at the origin facing +x (cos 1, sin 0), the goal 1 m to its left: toward it is sway
    here, goal = torch.tensor([0.0, 0.0, 1.0, 0.0]), torch.tensor([0.0, 1.0, 0.0, 1.0])
    obs = torch.cat([torch.zeros(5, (H - 1) * 4), here.expand(5, 4), goal.expand(5, 4)], 1)
    policy = CriticChoice(actor, critic, 64, tie=0.999, goal_speeds=(0.5, 0.25))
    u, q = _replayed_values(policy, obs)
    toward = policy.speed_toward_goal(obs, u)
    torch.testing.assert_close(toward, u[..., 1] * 0.25, atol=1e-6, rtol=0)
    best = q.max(1, keepdim=True).values
    near = q >= best - 0.999 * best.abs()
    chosen = policy.act(obs)
    assert torch.equal(chosen[:, 1], torch.where(near, u[..., 1], torch.full_like(q, -2)).max(1).values)
    ahead = torch.cat([torch.zeros(5, (H - 1) * 4), here.expand(5, 4), torch.tensor([2.0, 0.0, 1.0, 0.0]).expand(5, 4)], 1)
    torch.testing.assert_close(policy.speed_toward_goal(ahead, u), (u[..., 0] + 1) * 0.25, atol=1e-6, rtol=0)
    loaded = load_policy(save_policy(tmp_path / "ck", policy, checkpoint_meta("state", step=1)))[0]
    assert loaded.goal_speeds == (0.5, 0.25) and torch.equal(loaded.act(obs), chosen)
    image = _policy()  # an actor on embedded image features has no pose to take a bearing from
    with pytest.raises(ValueError, match="toward the goal needs pose features"):
        CriticChoice(image.actor, image.critic, 8, tie=0.01, goal_speeds=(0.5, 0.25))


@pytest.mark.parametrize("projector", [0, 3])
def test_candidate_scores_equal_the_critic_on_repeated_observations(projector):
    """q_candidates computes the first layer's observation part once per observation: the same
    values as q_obs on each observation repeated for its candidates."""
    torch.manual_seed(0)
    critic = TwinCritic(K, H, 16, 2, projector, True)
    obs, u = torch.randn(7, (H + 1) * K), torch.rand(7, 5, 3) * 2 - 1
    repeated = critic.q_obs(obs[:, None].expand(7, 5, -1).reshape(35, -1), u.reshape(35, 3)).view(2, 7, 5)
    torch.testing.assert_close(critic.q_candidates(obs, u), repeated, rtol=0, atol=1e-6)


def test_choice_in_several_critic_passes_is_the_argmax_of_min_q():
    """Many observations are scored a block at a time (choice.CANDIDATE_ROWS): still the argmax."""
    policy, obs = _policy(), torch.randn(150, (H + 1) * D, generator=torch.Generator().manual_seed(2))
    assert 150 * 33 > 2 * CANDIDATE_ROWS  # at least three passes
    chosen = policy.act(obs)
    policy.reset_generator()
    u = torch.rand(150, 33, 3, generator=policy.gen) * 2 - 1
    u[:, 0] = policy.actor.act(obs)
    q = policy.critic.q_candidates(policy.embed(obs), u).min(0).values
    assert torch.equal(chosen, u[torch.arange(150), q.argmax(1)])


def test_choice_repeats_after_a_generator_reset_and_differs_by_seed():
    policy = _policy(seed=3)
    first = policy(_obs()[:, :H * D], _obs()[:, H * D:])
    policy.reset_generator()
    assert torch.equal(policy(_obs()[:, :H * D], _obs()[:, H * D:]), first)
    assert not torch.equal(_policy(seed=4)(_obs()[:, :H * D], _obs()[:, H * D:]), first)
    streams = []
    for k in (0, 1, 0):  # the stream of an index repeats, whatever ran before; indices differ
        policy.reset_generator(stream=k)
        streams.append(policy.act(_obs()))
    assert torch.equal(streams[0], streams[2]) and not torch.equal(streams[0], streams[1])
    assert not torch.equal(streams[0], first)
    with pytest.raises(ValueError, match="at least one candidate"):
        CriticChoice(_policy().actor, _policy().critic, 0)


def test_choice_checkpoint_round_trip_and_errors(tmp_path):
    policy = _policy(candidates=16, seed=5, critics=4, tie=0.01)
    ck = save_policy(tmp_path / "ck", policy, checkpoint_meta(step=3))
    config = json.loads((ck / "config.json").read_text())
    assert config["candidates"] == 16 and config["candidate_seed"] == 5 and config["critic"]["feature_dim"] == K
    assert config["candidate_tie"] == 0.01
    loaded, meta = load_policy(ck)
    assert isinstance(loaded, CriticChoice) and meta["step"] == 3 and loaded.critic.spec.members == 4
    assert loaded.tie == 0.01
    policy.reset_generator()
    assert torch.equal(loaded.act(_obs()), policy.act(_obs()))
    del config["candidate_tie"]  # no tie tolerance: refused, not the plain argmax
    (ck / "config.json").write_text(json.dumps(config))
    with pytest.raises(CheckpointError, match=r"ck/config\.json: key 'candidate_tie' missing \(a policy with a critic"):
        load_policy(ck)
    config["candidate_tie"] = 1.0
    (ck / "config.json").write_text(json.dumps(config))
    with pytest.raises(CheckpointError, match=r"ck/config\.json: key 'candidate_tie': must be less than 1, got 1.0$"):
        load_policy(ck)
    config["candidate_tie"] = 0.01
    actor_only = save_policy(tmp_path / "actor", policy.actor, checkpoint_meta(step=3))  # no critic: the Actor loads
    assert isinstance(load_policy(actor_only)[0], Actor) and read_config(actor_only)["critic"] is None

    config["critic"]["hidden"] = 32  # weights no longer fit the described critic
    (ck / "config.json").write_text(json.dumps(config))
    with pytest.raises(CheckpointError, match=r"ck: model\.safetensors does not match the critic"):
        load_policy(ck)
    config["critic"]["hidden"], config["candidates"] = 16, 0
    (ck / "config.json").write_text(json.dumps(config))
    with pytest.raises(CheckpointError,
                       match=r"ck/config\.json: key 'candidates': must be greater than or equal to 1, got 0$"):
        load_policy(ck)
    del config["candidates"]
    (ck / "config.json").write_text(json.dumps(config))
    with pytest.raises(CheckpointError, match=r"ck/config\.json: key 'candidates' missing"):
        load_policy(ck)


def test_choice_of_a_trained_corridor_critic_points_toward_goals(tmp_path):
    """Corridor (x_{t+1} = x_t + 0.04 a_0), trained as in test_td3bc's learning test: the
    critic's choice among the actor's action and random candidates moves toward goals on both
    sides, at two goal distances."""
    train = dict(hidden=64, layers=2, batch_size=128, geom_p=0.9, gamma=0.9, lr_critic=1e-3, precision="fp32")
    p = write_corridor(tmp_path, {"a": 15, "b": 15}, length=100, seed=0, train=train)
    params = load_params(p)
    data = load_offline_data(params, tmp_path)
    cfg = params.train
    tr = TD3BC(cfg, data.feature_dim)
    train_loop(tr, HindsightSampler(data, cfg).sample, 1500, save_every=10**6, log_every=500)
    x = corridor_x(tmp_path, p)
    t = torch.arange(0, data.n_frames, 7)
    t = t[(x[t] > 0.15) & (x[t] < 0.85)]
    states = data.feat[stack_indices(t, data.ep_start, cfg.history)].flatten(1)
    choice = CriticChoice(tr.actor, tr.critic, 64)
    accuracy = {}
    for d in (0.1, 0.2):
        for side in (1, -1):
            goals = torch.from_numpy(features(x[t] + side * d))
            accuracy[(d, side)] = float(np.mean(np.sign(choice(states, goals)[:, 0].numpy()) == side))
    assert min(accuracy.values()) >= 0.75 and np.mean(list(accuracy.values())) >= 0.85, accuracy


def test_train_config_candidates_default_and_range():
    assert TrainConfig().candidates == 256 and TrainConfig().choice_tie_steps == 1.0
    with pytest.raises(ValueError):
        TrainConfig(candidates=-1)
    with pytest.raises(ValueError):
        TrainConfig(choice_tie_steps=-0.5)
    image = dict(mode="image", reward="similarity")
    assert TrainConfig(mode="map", reward="map").choice_toward_goal and not TrainConfig(**image).choice_toward_goal
    assert not TrainConfig(mode="map", reward="map", choice_tie_break="forward").choice_toward_goal
    with pytest.raises(ValueError, match="choice_tie_break=toward_goal needs a pose state"):
        TrainConfig(**image, choice_tie_break="toward_goal")
