"""FQE on a small goal-conditioned chain MDP whose values are known exactly.

States 0..N-1 on a line (one-hot features), the action's first dim moves one state
(a > 0 right, a <= 0 left, walls clamp), goals are states, and as in the trainer the reward
is for arriving: r = done = 1 when s' == g. The dataset holds both actions everywhere (a
uniform behaviour policy), so FQE must use the evaluated policy's action at s' to recover
that policy's values rather than the behaviour's. The truth is tabular policy evaluation
on the exact model.
"""

import numpy as np
import pytest
import torch

from minav_core.critic import EnsembleLinear
from minav_core.fqe import FQE, score_policies
from minav_core.relabel import Batch
from minav_core.td3bc import TwinCritic

N = 6
GAMMA = 0.9
RIGHT, LEFT = 0.5, -0.5



def step(s, a):
    return (s + np.where(np.asarray(a) > 0, 1, -1)).clip(0, N - 1)


def one_hot(s) -> torch.Tensor:
    return torch.nn.functional.one_hot(torch.as_tensor(s).long(), N).float()


def as_action(a) -> torch.Tensor:
    """1-d chain action -> the 3-d command the critic takes (the other two dims unused)."""
    return torch.nn.functional.pad(torch.as_tensor(a).reshape(-1, 1).float(), (0, 2))


# Policies: tabular rules on (state index, goal index), wrapped as feature -> action maps.
RULES = {
    "always_right": lambda s, g: np.full(np.shape(s), RIGHT),
    "toward_goal": lambda s, g: np.where(g >= s, RIGHT, LEFT),
}


def as_policy(rule):
    """obs = [one_hot(s), one_hot(g)] -> the rule's action."""
    return lambda obs: as_action(rule(obs[:, :N].argmax(-1).numpy(), obs[:, N:].argmax(-1).numpy()))


def joint(s, g) -> torch.Tensor:
    return torch.cat([one_hot(s), one_hot(g)], dim=1)


def true_q(rule) -> np.ndarray:
    """Q^pi[s, a, g] (a: 0 = right, 1 = left) by iterating the Bellman equation to convergence."""
    s, g = np.meshgrid(np.arange(N), np.arange(N), indexing="ij")
    v = np.zeros((N, N))  # V^pi[s, g] = Q^pi(s, pi(s, g), g)
    for _ in range(500):
        nxt = step(s, rule(s, g))
        v = np.where(nxt == g, 1.0, GAMMA * v[nxt, g])
    q = np.empty((N, 2, N))
    for i, a in enumerate((RIGHT, LEFT)):
        nxt = step(s, np.full_like(s, a, dtype=float))
        q[:, i] = np.where(nxt == g, 1.0, GAMMA * v[nxt, g])
    return q


def make_sampler(seed: int):
    rng = np.random.default_rng(seed)

    def sample(batch_size: int) -> Batch:
        s = rng.integers(0, N, batch_size)
        a = np.where(rng.random(batch_size) < 0.5, RIGHT, LEFT)
        g = rng.integers(0, N, batch_size)
        nxt = step(s, a)
        r = torch.as_tensor(nxt == g).float()
        obs = joint(s, g)
        return Batch(obs=obs, action=as_action(a), next_obs=joint(nxt, g), actor_obs=obs, reward=r, done=r, feature_dim=N)

    return sample


def make_fqe(seed: int = 0) -> FQE:
    torch.manual_seed(seed)
    critic = TwinCritic(feature_dim=N, history=1, hidden=64, layers=2, projector=0, layer_norm=True)
    return FQE(critic, gamma=GAMMA, lr=1e-3, tau=0.05)


@pytest.mark.parametrize("name", sorted(RULES))
def test_fqe_recovers_the_policy_values(name):
    fqe = make_fqe()
    fqe.fit(as_policy(RULES[name]), make_sampler(1), steps=800, batch_size=128)
    s, a, g = np.meshgrid(np.arange(N), np.array([RIGHT, LEFT]), np.arange(N), indexing="ij")
    with torch.no_grad():
        est = fqe.critic.q_obs(joint(s.ravel(), g.ravel()), as_action(a.ravel())).mean(dim=0)
    np.testing.assert_allclose(est.numpy().reshape(N, 2, N), true_q(RULES[name]), atol=0.05)


def test_the_behaviour_policy_values_differ():
    """Guard on the test itself: the two policies' values and the behaviour's are far apart."""
    right, toward = true_q(RULES["always_right"]), true_q(RULES["toward_goal"])
    assert np.abs(right - toward).max() > 0.5


def test_anchored_scores_are_the_mean_start_goal_values_and_rank_policies():
    states = one_hot(np.arange(N))
    expected = {}
    for name, rule in RULES.items():
        s, g = np.meshgrid(np.arange(N), np.arange(N), indexing="ij")
        expected[name] = true_q(rule)[s, np.where(rule(s, g) > 0, 0, 1), g].mean()
    names = ["always_right", "toward_goal"]
    scores = score_policies([as_policy(RULES[n]) for n in names], make_fqe, make_sampler, states, states,
                            steps=400, batch_size=128, anchor_steps=600)
    for name, score in zip(names, scores):  # each fine-tuned from the anchor (the mixture's fit)
        assert score == pytest.approx(expected[name], abs=0.04), name
    assert scores[1] > scores[0]


def test_scores_do_not_depend_on_the_order_of_the_checkpoints():
    """Every fit starts from the same anchor on the same batches: no position in the list is favoured."""
    policies = [as_policy(RULES[n]) for n in sorted(RULES)]
    states = one_hot(np.arange(N))
    kw = dict(steps=100, batch_size=64)
    alone = [score_policies([pol], make_fqe, make_sampler, states, states, anchor_steps=0, **kw)[0] for pol in policies]
    together = score_policies(policies[::-1], make_fqe, make_sampler, states, states, anchor_steps=0, **kw)[::-1]
    assert together == pytest.approx(alone, abs=1e-6)  # fits are independent of the company
    forward = score_policies(policies, make_fqe, make_sampler, states, states, anchor_steps=300, **kw)
    backward = score_policies(policies[::-1], make_fqe, make_sampler, states, states, anchor_steps=300, **kw)[::-1]
    assert forward == pytest.approx(backward, abs=0.03)  # the anchor is the mixture, whatever the order


def make_ensemble_fqe(members: int, seed: int = 0) -> FQE:
    torch.manual_seed(seed)
    critic = TwinCritic(feature_dim=N, history=1, hidden=64, layers=2, projector=0, layer_norm=True, members=members)
    return FQE(critic, gamma=GAMMA, lr=1e-3, tau=0.05)


@pytest.mark.parametrize("projector", [0, 8])
def test_per_member_rows_give_each_member_its_own_values(projector):
    """q_obs on [m, B, .] rows: member j's values are those of the shared path on member j's rows."""
    torch.manual_seed(0)
    critic = TwinCritic(feature_dim=N, history=1, hidden=32, layers=2, projector=projector, layer_norm=True, members=3)
    obs, act = torch.randn(3, 5, 2 * N), torch.rand(3, 5, 3) * 2 - 1
    with torch.no_grad():
        per_member = critic.q_obs(obs, act)
        shared = torch.stack([critic.q_obs(obs[j], act[j])[j] for j in range(3)])
    assert per_member.shape == (3, 5)
    torch.testing.assert_close(per_member, shared)


def test_ensemble_members_fit_independently_on_their_own_rows():
    """A member's update reads only its own share of the batch: replacing the other members'
    rows leaves its weights exactly as they were."""
    policy = as_policy(RULES["toward_goal"])
    batch = make_sampler(3)(2 * 64)
    other = make_sampler(4)(2 * 64)
    mixed = Batch(**{k: torch.cat([getattr(batch, k)[:64], getattr(other, k)[64:]]) if k != "feature_dim" else N
                     for k in ("obs", "action", "next_obs", "actor_obs", "reward", "done", "feature_dim")})
    a, b = make_ensemble_fqe(2), make_ensemble_fqe(2)
    for _ in range(3):
        a.update(policy, batch)
        b.update(policy, mixed)
    def member(f, j):  # EnsembleLinear weights are [in, members, out], the rest [members, ...]
        return [p[:, j] if isinstance(m, EnsembleLinear) and n == "weight" else p[j]
                for m in f.critic.modules() for n, p in m.named_parameters(recurse=False)]

    for pa, pb in zip(member(a, 0), member(b, 0)):
        torch.testing.assert_close(pa, pb)
    assert any(not torch.equal(pa, pb) for pa, pb in zip(member(a, 1), member(b, 1)))


def test_an_ensemble_recovers_the_policy_values():
    fqe = make_ensemble_fqe(4)
    rule = RULES["toward_goal"]
    fqe.fit(as_policy(rule), make_sampler(1), steps=800, batch_size=32)
    s, a, g = np.meshgrid(np.arange(N), np.array([RIGHT, LEFT]), np.arange(N), indexing="ij")
    with torch.no_grad():
        est = fqe.critic.q_obs(joint(s.ravel(), g.ravel()), as_action(a.ravel())).mean(dim=0)
    np.testing.assert_allclose(est.numpy().reshape(N, 2, N), true_q(rule), atol=0.05)
