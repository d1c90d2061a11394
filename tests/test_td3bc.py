"""TD3+BC maths, learning on a synthetic corridor, checkpoints, divergence and the train stage."""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest
import torch

from minav_core.artifact_config import FORMAT
from minav_core.checkpoint import CheckpointError, load_policy, save_policy
from minav_core.choice import CriticChoice
from minav_core.config import TrainConfig, load_params
from minav_core.dataset import load_offline_data
from minav_core.policy import Actor, embedding_features
from minav_core.relabel import Batch, HindsightSampler, stack_indices
from minav_core import td3bc
from minav_core.td3bc import TD3BC, TrainingDiverged, TwinCritic, lr_factor, resolve_bf16, train_loop
from tests._artifact_meta import checkpoint_meta
from tests._corridor import corridor_x, features, write_corridor

SMALL = dict(hidden=32, layers=2, batch_size=64, history=4, precision="fp32")  # 4-frame states: obs of 4 x 6 + 6


def test_auto_precision_takes_bf16_only_on_bf16_units(monkeypatch):
    """On an AVX-512 CPU without bf16 units torch still runs bf16 (emulated, 3x slower than
    fp32 in the distance stage): 'auto' must not pick it there."""
    cpu = torch.device("cpu")
    monkeypatch.setattr(td3bc, "cpu_supports_bf16", lambda: False)
    assert not resolve_bf16("auto", cpu) and not resolve_bf16("fp32", cpu)
    monkeypatch.setattr(td3bc, "cpu_supports_bf16", lambda: True)
    assert resolve_bf16("auto", cpu) and not resolve_bf16("fp32", cpu)



def random_batch(cfg: TrainConfig, dim: int, seed: int = 0) -> Batch:
    g = torch.Generator().manual_seed(seed)
    b, width = cfg.batch_size, (cfg.history + 1) * dim
    r = (torch.rand(b, generator=g) < 0.3).float()
    obs, next_obs = torch.randn(b, width, generator=g), torch.randn(b, width, generator=g)
    next_obs[:, -dim:] = obs[:, -dim:]  # s and s' share the critic goal, as the sampler builds them
    actor_obs = torch.cat([obs[:, :-dim], torch.randn(b, dim, generator=g)], dim=1)  # same s_t, another goal
    return Batch(obs, torch.rand(b, 3, generator=g) * 2 - 1, next_obs, actor_obs, r, r, dim)


# ---------------------------------------------------------------- maths
@pytest.mark.parametrize("projector", [0, 8])
def test_fused_twin_critic_equals_two_separate_critics(projector):
    torch.manual_seed(0)
    critic = TwinCritic(6, 4, 16, 2, projector, layer_norm=True)
    s, a, g = torch.randn(5, 24), torch.rand(5, 3), torch.randn(5, 6)
    q = critic(s, a, g)
    assert q.shape == (2, 5)
    assert torch.allclose(critic(s, a, g, m=1)[0], q[0], atol=1e-6)  # the first member alone
    with torch.no_grad():  # perturbing member 1 leaves member 0 unchanged: the members are independent
        for p in critic.parameters():
            p[(slice(None), 1) if p.dim() == 3 and p.shape[0] != 2 else 1] += 0.5
    q2 = critic(s, a, g)
    assert torch.allclose(q2[0], q[0], atol=1e-6) and not torch.allclose(q2[1], q[1])


@pytest.mark.parametrize("critics, n_step", [(2, 1), (5, 1), (2, 3)])
def test_critic_target_is_the_minimum_over_all_critics(critics, n_step):
    """... discounted by gamma^n when the batches span n steps (train.n_step)."""
    cfg = TrainConfig(**SMALL, policy_noise=0.0, gamma=0.9, critics=critics, n_step=n_step)
    tr = TD3BC(cfg, 6)
    b = random_batch(cfg, 6)
    loss, q = tr.critic_loss(b)
    assert q.shape == (critics, cfg.batch_size) and tr.critic.spec.members == critics
    with torch.no_grad():
        a2 = tr.actor_target.act(b.next_obs)
        q_next = tr.critic_target(b.next_state, a2, b.goal).min(dim=0).values
        y = b.reward + 0.9 ** n_step * (1 - b.done) * q_next
        expect = ((tr.critic(b.state, b.action, b.goal) - y) ** 2).mean(dim=1).sum()
    assert torch.allclose(loss, expect, atol=1e-6)


@pytest.mark.parametrize("form", ["raw", "normalized"])
def test_actor_loss_forms(form):
    cfg = TrainConfig(**SMALL, actor_loss=form, bc_lambda=0.3, alpha=2.5)
    tr = TD3BC(cfg, 6)
    b = random_batch(cfg, 6)
    loss, stats = tr.actor_loss(b)
    with torch.no_grad():
        pi = tr.actor(b.state, b.actor_goal)
        q = tr.critic(b.state, pi, b.actor_goal)[0]
        if form == "raw":  # -Q + lambda ||pi - a||^2: lambda weights BC
            expect = -q.mean() + 0.3 * ((pi - b.action) ** 2).sum(1).mean()
        else:  # -alpha Q / mean|Q| + MSE: alpha weights Q
            expect = -2.5 * q.mean() / q.abs().mean() + ((pi - b.action) ** 2).mean()
    assert torch.allclose(loss, expect, atol=1e-5)


def test_saturated_fraction_is_logged():
    cfg = TrainConfig(**SMALL, policy_freq=1)
    tr = TD3BC(cfg, 6)
    b = random_batch(cfg, 6)
    assert tr.update(b)["saturated"].item() == 0.0  # near-zero last layer: no saturation at start
    with torch.no_grad():
        tr.actor.net[-1].bias.copy_(torch.tensor([10.0, 0.0, -10.0]))
    assert math.isclose(tr.actor_loss(b)[1]["saturated"].item(), 2 / 3, rel_tol=1e-6)


def test_saturation_penalty_adds_a_hinge_past_the_knee_and_pulls_the_actor_back():
    base = TrainConfig(**SMALL, policy_freq=1, saturation_penalty=0.0)
    cfg = base.model_copy(update={"saturation_penalty": 0.5, "saturation_knee": 2.0})
    tr, plain = TD3BC(cfg, 6), TD3BC(base, 6)
    b = random_batch(cfg, 6)
    for net in (tr, plain):
        with torch.no_grad():
            net.actor.net[-1].bias.copy_(torch.tensor([5.0, 0.0, -1.0]))  # one component past the knee
    plain.actor.load_state_dict(tr.actor.state_dict())
    plain.critic.load_state_dict(tr.critic.state_dict())
    with torch.no_grad():
        pre = tr.actor.pre_tanh(b.actor_obs)
        hinge = 0.5 * (pre.abs() - 2.0).clamp_min(0).pow(2).sum(1).mean()
    assert hinge > 1.0
    assert torch.allclose(tr.actor_loss(b)[0], plain.actor_loss(b)[0] + hinge, atol=1e-5)
    loss, _ = tr.actor_loss(b)
    loss.backward()
    assert tr.actor.net[-1].bias.grad[0] > 0  # gradient descent lowers the saturated component


def test_cosine_lr_decays_to_a_tenth():
    assert lr_factor(0, 100, True) == 1.0 and math.isclose(lr_factor(100, 100, True), 0.1)
    assert math.isclose(lr_factor(50, 100, True), 0.55) and lr_factor(50, 100, False) == 1.0


def test_training_is_deterministic_for_a_seed(tmp_path):
    p = write_corridor(tmp_path, {"s": 3}, length=40, train=dict(SMALL, precision="auto"))
    params = load_params(p)
    data = load_offline_data(params, tmp_path)

    def run():
        tr, s = TD3BC(params.train, data.feature_dim), HindsightSampler(data, params.train)
        train_loop(tr, s.sample, 30, save_every=1000, log_every=10)
        return torch.cat([v.flatten() for v in tr.actor.state_dict().values()])

    assert torch.equal(run(), run())


# ---------------------------------------------------------------- learning
@pytest.mark.parametrize("actor_loss", ["raw", "normalized"])
def test_policy_points_toward_goals_on_both_sides(tmp_path, actor_loss):
    """Corridor: x_{t+1} = x_t + 0.04 a_0 under random actions; embeddings encode x. After
    training, a_0 must be positive for goals to the right and negative for goals to the left,
    with either actor loss. The raw form (the paper's, nearly no BC pull) may drive the tanh to
    full speed, which is right here; the normalized form's BC term keeps it off saturation.
    3,000 steps: at 1,500 the raw form was still short of it on some seeds (fp32, seeds 0-3:
    lowest accuracy 0.34 / 0.95 / 0.75 / 0.71; at 3,000 each 0.96 or more, both precisions)."""
    train = dict(hidden=64, layers=2, batch_size=128, geom_p=0.9, gamma=0.9, lr_actor=1e-3, lr_critic=1e-3,
                 actor_loss=actor_loss)
    p = write_corridor(tmp_path, {"a": 15, "b": 15}, length=100, seed=0, train=train)
    params = load_params(p)
    data = load_offline_data(params, tmp_path)
    tr = TD3BC(params.train, data.feature_dim)
    stats = train_loop(tr, HindsightSampler(data, params.train).sample, 3000, save_every=10**6, log_every=500)
    if actor_loss == "normalized":
        assert stats["saturated"] < 0.2
    x = corridor_x(tmp_path, p)
    t = torch.arange(0, data.n_frames, 7)
    t = t[(x[t] > 0.15) & (x[t] < 0.85)]
    states = data.feat[stack_indices(t, data.ep_start, params.train.history)].flatten(1)
    accuracy = {}
    for d in (0.1, 0.2):
        for side in (1, -1):
            g = x[t] + side * d
            with torch.no_grad():
                a0 = tr.actor(states, torch.from_numpy(features(g)))[:, 0].numpy()
            accuracy[(d, side)] = float(np.mean(np.sign(a0) == side))
    assert min(accuracy.values()) >= 0.75 and np.mean(list(accuracy.values())) >= 0.85, accuracy


# ---------------------------------------------------------------- checkpoints
def test_checkpoint_round_trip(tmp_path):
    cfg = TrainConfig(**SMALL, projector=8)
    tr = TD3BC(cfg, 6)
    tr.update(random_batch(cfg, 6))
    tr.update(random_batch(cfg, 6, seed=1))
    center = torch.linspace(-0.1, 0.1, 6)
    meta = checkpoint_meta(step=2, success=0.75, center=center)
    save_policy(tmp_path / "ck", tr.actor, meta)
    cfgjson = json.loads((tmp_path / "ck/config.json").read_text())
    assert cfgjson["format"] == FORMAT and cfgjson["history"] == 4 and cfgjson["feature_dim"] == 6
    actor, loaded = load_policy(tmp_path / "ck")
    s, g = torch.randn(7, 24), torch.randn(7, 6)
    with torch.no_grad():
        assert torch.equal(actor(s, g), tr.actor(s, g))
    assert torch.equal(loaded["center"], center) and loaded["step"] == 2 and loaded["thresholds"]["success"] == 0.75
    assert torch.allclose(embedding_features(g, loaded["center"]).norm(dim=1), torch.ones(7))


def test_checkpoint_errors_name_the_directory(tmp_path):
    cfg = TrainConfig(**SMALL)
    ck = save_policy(tmp_path / "ck", TD3BC(cfg, 6).actor, checkpoint_meta(step=1))
    with pytest.raises(CheckpointError, match="nowhere.*not found"):
        load_policy(tmp_path / "nowhere")
    (ck / "model.safetensors").write_bytes((ck / "model.safetensors").read_bytes()[:100])
    with pytest.raises(CheckpointError, match=r"ck: model\.safetensors is corrupt"):
        load_policy(ck)
    (ck / "config.json").write_text("{not json")
    with pytest.raises(CheckpointError, match=r"ck: config\.json is not valid JSON"):
        load_policy(ck)
    (ck / "config.json").unlink()
    with pytest.raises(CheckpointError, match=r"ck: missing config\.json"):
        load_policy(ck)


def test_nan_in_a_batch_stops_training_and_keeps_the_last_good_checkpoint(tmp_path):
    p = write_corridor(tmp_path, {"s": 3}, length=40, train=SMALL)
    params = load_params(p)
    data = load_offline_data(params, tmp_path)
    tr, sampler = TD3BC(params.train, data.feature_dim), HindsightSampler(data, params.train)

    calls = []

    def sample(n):
        b = sampler.sample(n)
        calls.append(n)
        if len(calls) == 13:  # the batch of step 13 (sampled ahead, while step 12 runs)
            b.obs[3, 0] = float("nan")
        return b

    saved = []
    save = lambda step: saved.append(save_policy(tmp_path / f"ck/step_{step:06d}", tr.actor, checkpoint_meta(step=step)))  # noqa: E731
    with pytest.raises(TrainingDiverged, match="NaN or Inf between steps 10 and 15"):
        train_loop(tr, sample, 40, save_every=5, log_every=5, on_save=save)
    assert [d.name for d in saved] == ["step_000005", "step_000010"]
    actor, meta = load_policy(saved[-1])
    assert meta["step"] == 10 and all(torch.isfinite(v).all() for v in actor.state_dict().values())


# ---------------------------------------------------------------- the stage
def test_train_stage_writes_checkpoints_curves_and_metrics(tmp_path, monkeypatch):
    from stages import distance, train as stage

    write_corridor(tmp_path, {"a": 2, "b": 1}, length=40,
                   train=dict(SMALL, steps=20, save_every=10, log_every=5, reward_history=2),
                   distance=dict(dim=4, steps=10, width=16, batch_size=32))
    monkeypatch.chdir(tmp_path)
    (tmp_path / "data/train/checkpoints/step_999999").mkdir(parents=True)  # stale, from an earlier run
    distance.main(tmp_path / "params.yaml")
    stage.main(tmp_path / "params.yaml")
    ckpts = sorted(d.name for d in (tmp_path / "data/train/checkpoints").iterdir())
    assert ckpts == ["complete.json", "step_000010", "step_000020"]  # the finished run's set, marked complete
    metrics = json.loads((tmp_path / "metrics/train.json").read_text())
    assert metrics["steps"] == 20 and metrics["steps_per_s"] > 0 and 0 <= metrics["saturated_fraction"] <= 1
    assert all(isinstance(v, (int, float)) for v in metrics.values())
    curve = (tmp_path / "dvclive/train/plots/metrics/critic_loss.tsv").read_text().splitlines()
    assert curve[0].split("\t")[:2] == ["step", "critic_loss"] and len(curve) == 1 + 4
    _, meta = load_policy(tmp_path / "data/train/checkpoints/step_000020")
    assert meta["thresholds"]["reward"] == 0.9 and meta["robot"]["control_hz"] == 2.0 and meta["mode"] == "image"
    assert meta["thresholds"]["similarity_frames"] == 2  # train.reward_history rides along to the run-time proxy
    policy, meta = load_policy(tmp_path / "data/train/checkpoints/step_000020")
    assert isinstance(policy, CriticChoice) and meta["candidates"] == 256  # the critic chooses at run time
    assert policy.spec.embedding == 4 and policy.spec.feature_dim == 16  # the embedding rides in front of the actor
    assert policy.critic.spec.feature_dim == 4  # the critic reads the embedded features, as in training
    assert json.loads((tmp_path / "metrics/distance.json").read_text())["embedding_distance_spearman"] > -1


def test_bc_baseline_trains_the_actor_alone_into_its_own_run(tmp_path, monkeypatch):
    from stages import distance, train as stage

    write_corridor(tmp_path, {"a": 2}, length=40, train=dict(SMALL, steps=10, save_every=10, log_every=5),
                   distance=dict(dim=0))
    monkeypatch.chdir(tmp_path)
    distance.main(tmp_path / "params.yaml")  # off: the actor reads the raw features
    stage.main(tmp_path / "params.yaml", bc=True)
    actor = load_policy(tmp_path / "data/train_bc/checkpoints/step_000010")[0]
    assert isinstance(actor, Actor) and actor.spec.embedding == 0  # no critic to choose with
    assert sorted(d.name for d in (tmp_path / "data/train_bc/checkpoints").iterdir()) == ["complete.json", "step_000010"]
    assert not (tmp_path / "data/train").exists()
    metrics = json.loads((tmp_path / "metrics/train_bc.json").read_text())
    assert metrics["critic_loss"] == 0 and metrics["bc_mse"] > 0


def test_policy_and_bc_side_by_side_give_the_weights_of_each_alone(tmp_path, monkeypatch):
    """--with-bc (the pipeline's train stage) trains the baseline in a spawned process beside the
    policy: both must write the checkpoints and metrics each writes alone (seeded, one thread)."""
    from stages import distance, train as stage

    def outputs() -> dict:
        files = {p: p.read_bytes() for run in ("train", "train_bc") for p in (tmp_path / f"data/{run}").rglob("*") if p.is_file()}
        metrics = {run: {k: v for k, v in json.loads((tmp_path / f"metrics/{run}.json").read_text()).items()
                         if "seconds" not in k and "per_s" not in k} for run in ("train", "train_bc")}
        return {"files": {str(p.relative_to(tmp_path)): b for p, b in files.items()}, "metrics": metrics}

    write_corridor(tmp_path, {"a": 2}, length=40, train=dict(SMALL, steps=20, save_every=10, log_every=5, threads=1),
                   distance=dict(dim=4, steps=10, width=16, batch_size=32))
    monkeypatch.chdir(tmp_path)
    distance.main(tmp_path / "params.yaml")
    stage.main(tmp_path / "params.yaml")
    stage.main(tmp_path / "params.yaml", bc=True)
    alone = outputs()
    assert len(alone["files"]) > 4
    for run in ("train", "train_bc"):  # nothing of the runs alone may stand in for the side-by-side ones
        shutil.rmtree(tmp_path / f"data/{run}")
        (tmp_path / f"metrics/{run}.json").unlink()
    monkeypatch.setattr(stage, "usable_cores", lambda: 2)  # side by side even where one core is usable
    stage.main(tmp_path / "params.yaml", with_bc=True)
    assert outputs() == alone
