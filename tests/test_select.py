"""fqe-select, ship, fqe-audit and the shipped artifact.

- selection picks the highest FQE score, and ship's directory is that checkpoint with the
  run-time settings of params (a changed setting re-ships the same weights);
- the artifact round-trips through `Navigator`: the same commands as the actor run by hand
  on the same encoder features, and `reached` is the similarity proxy;
- a corrupt or missing checkpoint stops fqe-select with one line naming it, a choice that names
  a checkpoint the run does not hold stops ship;
- fqe-audit gives the Spearman of FQE against measured success rates, and says when it measured none.
"""

from __future__ import annotations

import filecmp
import json
import math
import shutil

import numpy as np
import pytest
import torch
import yaml
from safetensors.torch import load_file, save_file

from minav_core.checkpoint import CheckpointError, load_policy, save_policy
from minav_core.checkpoint_set import MARKER, mark_complete, mark_incomplete
from minav_core.config import EncodeConfig, Params
from minav_core.deploy import Navigator, PolicyRuntime
from minav_core.encoders import load_encoder
from minav_core.goals import apply_center
from minav_core.policy import Actor, ActorSpec, pose_features
from minav_core.ship import CHOICE, runtime_settings, ship
from stages import fqe_audit, fqe_select
from stages import ship as ship_stage
from tests._artifact_meta import checkpoint_meta
from tests._corridor import CENTRES, ENCODER, write_corridor
from tests.pipeline_params import tiny_params

HISTORY = 2
STEPS = (10, 20, 30)



SIMILARITY = {"rule": "similarity", "distance": 0.5, "heading_deg": 45.0}  # the arrival rule of an image-mode artifact

def _actor(feature_dim: int, seed: int, last_init: float = 0.5) -> Actor:
    torch.manual_seed(seed)
    return Actor(ActorSpec(feature_dim=feature_dim, history=HISTORY, hidden=16, layers=1, projector=0,
                           layer_norm=True, last_init=last_init))


def _meta(step: int, encoder: dict = ENCODER, mode: str = "image", **extra) -> dict:
    return checkpoint_meta(mode, encoder, step=step, world="corridor", **extra)


@pytest.fixture
def corridor(tmp_path, monkeypatch):
    """Corridor shards + goals, three checkpoints from differently seeded actors, run from tmp_path."""
    params = write_corridor(tmp_path, {"s0": 6}, length=40, train={"history": HISTORY})
    raw = yaml.safe_load(params.read_text())
    raw["fqe"] = {"steps": 30, "batch_size": 32, "hidden": 16, "layers": 1, "start_states": 6, "eval_goals": 8}
    params.write_text(yaml.safe_dump(raw))
    saved = [save_policy(tmp_path / f"data/train/checkpoints/step_{step:06d}", _actor(len(CENTRES), seed=i),
                         _meta(step)) for i, step in enumerate(STEPS)]
    mark_complete(tmp_path / "data/train/checkpoints", saved)  # as a finished train run does
    monkeypatch.chdir(tmp_path)
    # one process: spawning workers costs more than these tiny fits (the next test shares them out)
    monkeypatch.setattr(fqe_select, "usable_cores", lambda: 1)
    return tmp_path


def test_select_best_takes_the_highest_finite_score():
    assert fqe_select.select_best([1, 2, 3, 4], [0.1, 0.7, 0.3, 0.7]) == 1  # ties: the earliest
    assert fqe_select.select_best([1, 2, 3], [float("nan"), 0.2, 0.1]) == 1
    with pytest.raises(ValueError, match="NaN"):
        fqe_select.select_best([1, 2], [float("nan"), float("inf")])


def test_fqe_select_chooses_the_highest_scoring_checkpoint_and_ship_ships_it(corridor):
    fqe_select.main(corridor / "params.yaml")
    table = np.genfromtxt(corridor / "plots/fqe_scores.csv", delimiter=",", names=True)
    metrics = json.loads((corridor / "metrics/fqe.json").read_text())
    best = int(np.argmax(table["fqe_score"]))
    assert list(table["step"]) == list(STEPS)
    assert metrics["selected_step"] == int(table["step"][best])
    assert math.isclose(metrics["selected_fqe"], table["fqe_score"][best], rel_tol=1e-6)
    assert len(set(np.round(table["fqe_score"], 6))) == len(STEPS)  # the checkpoints were told apart
    choice = json.loads((corridor / CHOICE).read_text())
    assert choice["selected"] == f"step_{metrics['selected_step']:06d}" and choice["step"] == metrics["selected_step"]
    assert [c["fqe_score"] for c in choice["checkpoints"]] == pytest.approx(list(table["fqe_score"]), rel=1e-6)
    assert not (corridor / "data/select/policy").exists()  # fqe-select chooses, ship ships
    assert (corridor / "plots/fqe_scores.png").stat().st_size > 0

    ship_stage.main(corridor / "params.yaml")
    shipped, source = corridor / "data/select/policy", corridor / f"data/train/checkpoints/{choice['selected']}"
    assert filecmp.cmpfiles(shipped, source, ["model.safetensors"], shallow=False)[0] == ["model.safetensors"]
    shipped_config = json.loads((shipped / "config.json").read_text())
    assert shipped_config == json.loads((source / "config.json").read_text()) | {"arrival": shipped_config["arrival"],
                                                                                 "unblock": {"enabled": True, "progress": 0.3}}
    assert shipped_config["arrival"] == {**SIMILARITY, "rule": "similarity"}  # the corridor's policy has no map: the proxy
    raw = yaml.safe_load((corridor / "params.yaml").read_text())
    raw["arrival"] = {"rule": "map", "distance": 0.25, "heading_deg": 30.0}
    (corridor / "params.yaml").write_text(yaml.safe_dump(raw))
    ship_stage.main(corridor / "params.yaml")  # a run-time setting changed: the same weights, re-shipped with it
    assert json.loads((shipped / "config.json").read_text())["arrival"] == {"rule": "similarity", "distance": 0.25,
                                                                           "heading_deg": 30.0}
    assert filecmp.cmpfiles(shipped, source, ["model.safetensors"], shallow=False)[0] == ["model.safetensors"]


@pytest.mark.parametrize("damage, expected", [
    ("missing", "data/select/choice.json: not found (run fqe-select first)"),
    ("other run", "data/select/choice.json: chose 'step_000099' among 1 checkpoints, but data/train/checkpoints holds "
                  "step_000010, step_000020, step_000030: re-run fqe-select"),
    ("malformed", "data/select/choice.json: expected {'selected': name"),
])
def test_ship_refuses_a_choice_that_is_not_of_this_run(corridor, capsys, damage, expected):
    if damage != "missing":
        CHOICE.parent.mkdir(parents=True)
        CHOICE.write_text("[1]" if damage == "malformed" else
                          json.dumps({"selected": "step_000099", "step": 99,
                                      "checkpoints": [{"name": "step_000099", "step": 99, "fqe_score": 0.5}]}))
    with pytest.raises(SystemExit) as exc:
        ship_stage.main(corridor / "params.yaml")
    err = capsys.readouterr().err.strip()
    assert exc.value.code == 1 and len(err.splitlines()) == 1 and expected in err, err
    assert not (corridor / "data/select/policy").exists()


def test_a_map_policy_ships_the_localizer_of_params_and_refuses_other_thumbnails(tmp_path):
    """A map-mode checkpoint (trained without run-time settings) gets params' localizer and
    waypoints settings, arrival rule and unblocking; a thumbnail size other than its map's is refused."""
    from minav_core.config import Params
    from minav_core.ship import LOCALIZER_KEYS, runtime_settings
    from minav_core.thumbnails import thumbnails

    poses = torch.tensor([[0.3 * i, 0.1 * i, 0.05 * i] for i in range(6)])
    frames = np.random.default_rng(0).integers(0, 256, (6, 32, 32, 3), dtype=np.uint8)
    meta = _meta(10, mode="map", state_norm={"center": [0.0, 0.0], "scale": 1.0},
                 map={"bank": torch.randn(6, 8), "poses": poses, "thumbs": thumbnails(frames, 4)})
    ckpt = save_policy(tmp_path / "ckpt", _actor(4, seed=5), meta)
    params = Params.model_validate(tiny_params(map={"gate": 0.7, "lookahead": 1.5, "thumbnail_size": 4}))
    settings = runtime_settings(params, "map")
    config = json.loads((ship(ckpt, settings, tmp_path / "policy") / "config.json").read_text())
    assert config["arrival"] == params.arrival.model_dump() and config["arrival"]["rule"] == "map_and_similarity"
    assert config["unblock"] == params.unblock.model_dump()
    assert set(config["localizer"]) == set(LOCALIZER_KEYS)
    assert (config["localizer"]["gate"], config["localizer"]["lookahead"], config["localizer"]["thumbnail_size"]) == (0.7, 1.5, 4)
    other = runtime_settings(Params.model_validate(tiny_params(map={"thumbnail_size": 8})), "map")
    with pytest.raises(CheckpointError, match=rf"{ckpt}: its map's thumbnails have 48 values, map.thumbnail_size 8 gives 192"):
        ship(ckpt, other, tmp_path / "other")
    assert not (tmp_path / "other").exists()


def test_fqe_scores_are_deterministic(corridor):
    fqe_select.main(corridor / "params.yaml")
    first = (corridor / "plots/fqe_scores.csv").read_text()
    fqe_select.main(corridor / "params.yaml")
    assert (corridor / "plots/fqe_scores.csv").read_text() == first


def test_fqe_shared_out_over_processes_scores_as_one_process(corridor):
    """The stage shares the checkpoints out over the cores: every score and loss must be the one
    process's, bit for bit (each worker fits the same seeded anchor, then its share)."""
    from minav_core.checkpoint_set import checkpoint_dirs
    from minav_core.eval_runner import score_all

    dirs = [d for _, d in checkpoint_dirs()]
    one = score_all(corridor / "params.yaml", dirs, processes=1)
    two = score_all(corridor / "params.yaml", dirs, processes=2)
    assert len(set(one.scores)) == len(dirs)
    assert (two.scores, two.losses) == (one.scores, one.losses)


def test_a_corrupt_checkpoint_is_named_from_the_workers(corridor, capsys, monkeypatch):
    monkeypatch.setattr(fqe_select, "usable_cores", lambda: 2)
    (corridor / "data/train/checkpoints/step_000020/model.safetensors").write_bytes(b"\x00garbage")
    with pytest.raises(SystemExit):
        fqe_select.main(corridor / "params.yaml")
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "step_000020" in err and "corrupt" in err, err
    assert not (corridor / "data/select/policy").exists()


@pytest.mark.parametrize("damage,expected", [
    ("weights", "model.safetensors is corrupt"),
    ("config", "missing config.json"),
    ("shape", "does not match the actor"),
])
def test_a_corrupt_checkpoint_is_named(corridor, capsys, damage, expected):
    bad = corridor / "data/train/checkpoints/step_000020"
    if damage == "weights":
        (bad / "model.safetensors").write_bytes(b"\x00garbage")
    elif damage == "config":
        (bad / "config.json").unlink()
    else:
        save_policy(bad, _actor(len(CENTRES) + 1, seed=0), _meta(20))
        cfg = json.loads((bad / "config.json").read_text())
        cfg["actor"]["feature_dim"] = cfg["feature_dim"] = len(CENTRES)
        (bad / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(SystemExit) as exc:
        fqe_select.main(corridor / "params.yaml")
    assert exc.value.code == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "step_000020" in err and expected in err, err
    assert not (corridor / "data/select/policy").exists()  # nothing shipped from a failed run


def test_missing_checkpoints_are_named(corridor, capsys):
    import shutil

    shutil.rmtree(corridor / "data/train/checkpoints")
    with pytest.raises(SystemExit):
        fqe_select.main(corridor / "params.yaml")
    assert "data/train/checkpoints" in capsys.readouterr().err


@pytest.mark.parametrize("damage, expected", [
    ("unmark", "data/train/checkpoints: unfinished checkpoint set (no complete.json"),
    ("remove", "missing: step_000030; not recorded: none"),
    ("add", "missing: none; not recorded: step_000040"),
])
def test_an_unfinished_or_changed_checkpoint_set_is_refused(corridor, capsys, damage, expected):
    """A train run killed after some checkpoints left no marker: fqe-select (and evaluate's
    checkpoints directory) refuse the set instead of shipping the best of a part."""
    from minav_core.checkpoint_set import resolve_policy

    root = corridor / "data/train/checkpoints"
    if damage == "unmark":  # as a train run does first, before it clears the set
        mark_incomplete(root)
        assert not (root / MARKER).exists()
    elif damage == "remove":
        import shutil

        shutil.rmtree(root / "step_000030")
    else:
        save_policy(root / "step_000040", _actor(len(CENTRES), seed=9), _meta(40))
    with pytest.raises(SystemExit) as exc:
        fqe_select.main(corridor / "params.yaml")
    assert exc.value.code == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and expected in err, err
    assert not (corridor / "data/select/policy").exists()
    with pytest.raises(ValueError, match="checkpoint"):
        resolve_policy(root)


@pytest.mark.parametrize("similarity_frames", [None, 1])
def test_artifact_round_trips_through_navigator(tmp_path, similarity_frames):
    cfg = EncodeConfig(model="random-cnn", feature="grid", grid=2, input_height=32, input_width=32, seed=3)
    encoder = load_encoder(cfg)
    dim = encoder.info["dim"]
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, (5, 32, 32, 3), dtype=np.uint8)
    goal = rng.integers(0, 256, (32, 32, 3), dtype=np.uint8)
    emb, _ = encoder.encode(np.concatenate([frames, goal[None]]))
    center = emb.mean(axis=0)
    actor = _actor(dim, seed=7)
    meta = _meta(10, encoder.info, center=center)
    meta["thresholds"]["similarity_frames"] = similarity_frames or HISTORY  # the newest frames, or the whole stack
    ckpt = save_policy(tmp_path / "data/train/checkpoints/step_000010", actor, meta)
    shipped = ship(ckpt, {"arrival": SIMILARITY}, tmp_path / "data/select/policy")

    # By hand: float16-rounded embeddings (as the shards store them), centred, stacked
    # (the first frame repeated), the actor loaded back from the artifact.
    feats = apply_center(torch.from_numpy(emb.astype(np.float16).astype(np.float32)), torch.from_numpy(center))
    loaded, meta = load_policy(shipped)
    nav = Navigator(shipped)
    assert nav.control_hz == 2.0 and nav.runtime.history == HISTORY
    for t in range(len(frames)):
        command, reached = nav.act(frames[t], goal)
        stack = feats[[max(t - 1, 0), t]]
        with torch.no_grad():
            expected = loaded(stack.reshape(1, -1), feats[-1:])[0].numpy()
            direct = actor(stack.reshape(1, -1), feats[-1:])[0].numpy()
        np.testing.assert_allclose(command, expected, atol=1e-6)
        np.testing.assert_allclose(command, direct, atol=1e-6)
        s = float((stack[-(similarity_frames or HISTORY):] @ feats[-1]).mean())
        assert nav.last_similarity == pytest.approx(s, abs=1e-5)
        assert reached == (s >= meta["thresholds"]["success"])
        assert command.dtype == np.float32 and np.all(np.abs(command) <= 1)
    nav.reset()  # a new episode: the history restarts from the next frame
    command, _ = nav.act(frames[3], goal)
    with torch.no_grad():
        expected = loaded(feats[[3, 3]].reshape(1, -1), feats[-1:])[0].numpy()
    np.testing.assert_allclose(command, expected, atol=1e-6)
    # Reaching the goal: the goal image itself, held for a full history, scores S = 1.
    nav.reset()
    assert nav.act(goal, goal)[1] is True


@pytest.mark.parametrize("change, expected", [
    (lambda t: t.pop("success"), "key 'thresholds.success' missing (expected a number)"),
    (lambda t: t.update(similarity_frames="four"), "key 'thresholds.similarity_frames': expected an integer, got 'four'"),
])
def test_an_artifact_without_a_usable_success_test_fails_naming_the_key(tmp_path, change, expected):
    policy = save_policy(tmp_path / "policy", _actor(len(CENTRES), seed=0), _meta(10))
    config = json.loads((policy / "config.json").read_text())
    change(config["thresholds"])
    (policy / "config.json").write_text(json.dumps(config))
    with pytest.raises(CheckpointError) as err:
        PolicyRuntime(policy, load_image_encoder=False)
    assert str(err.value) == f"{policy / 'config.json'}: {expected}"


def _map_navigator(tmp_path, poses: torch.Tensor, localizer: dict, thumbs=None):
    """A shipped map-mode artifact over six random frames at `poses` and its Navigator;
    thumbs: frames -> the map's thumbnails of them (None: a map without)."""
    from minav_core.deploy import embed_frames

    cfg = EncodeConfig(model="random-cnn", feature="grid", grid=2, input_height=32, input_width=32, seed=3)
    encoder = load_encoder(cfg)
    frames = np.random.default_rng(0).integers(0, 256, (6, 32, 32, 3), dtype=np.uint8)
    bank = embed_frames(encoder, frames, None)
    norm = {"center": [0.75, 0.25], "scale": 1.0}
    actor = _actor(4, seed=5)
    meta = _meta(10, encoder.info, "map", state_norm=norm,
                 map={"bank": bank, "poses": poses, "thumbs": None if thumbs is None else thumbs(frames)})
    defaults = runtime_settings(Params.model_validate(tiny_params()), "map")["localizer"]
    settings = {"arrival": SIMILARITY, "localizer": defaults | {"top_k": 3, "gate": 1.0, "gain": 0.5, "max_misses": 4,
                                                                "correction_temperature": 0.0,  # the nearest corrects
                                                                **localizer}}
    shipped = ship(save_policy(tmp_path / "ckpt", actor, meta), settings, tmp_path / "policy")
    nav = Navigator(shipped)
    stored = nav.runtime.map["bank"]  # float16 in the artifact
    assert torch.allclose(stored, bank, atol=2e-3) and torch.equal(nav.runtime.map["poses"], poses)

    def expected(rows, goal):
        with torch.no_grad():
            return actor(pose_features(poses[rows], norm).reshape(1, -1), pose_features(goal[None], norm))[0].numpy()

    return nav, frames, expected, meta


def test_a_map_artifact_localizes_through_navigator(tmp_path):
    """A map-mode artifact carries its map: Navigator localizes each frame (odometry predicts,
    the most similar recorded frame corrects) and feeds the actor the map poses; without
    odometry after the first frame it stops with one line."""
    from minav_core.posegraph import relative_pose

    poses = torch.tensor([[0.3 * i, 0.1 * i, 0.05 * i] for i in range(6)])
    nav, frames, pose_goal, meta = _map_navigator(tmp_path, poses, {"lookahead": 0.0})
    expected = lambda rows: pose_goal(rows, poses[5])  # noqa: E731
    command, _ = nav.act(frames[0], frames[5])  # starts where its most similar recorded frame lies
    np.testing.assert_allclose(command, expected([0, 0]), atol=1e-5)
    command, _ = nav.act(frames[1], frames[5], odometry=relative_pose(poses[0].double(), poses[1].double()).numpy())
    np.testing.assert_allclose(command, expected([0, 1]), atol=1e-5)
    with pytest.raises(ValueError, match=r"Navigator.act: a map-mode policy needs odometry = \(dx, dy, dyaw\)"):
        nav.act(frames[2], frames[5])
    del meta["map"]
    bare = tmp_path / "bare"
    with pytest.raises(CheckpointError, match=rf"^{bare}/config.json: key 'has_map': a map-mode policy carries its map"):
        save_policy(bare, _actor(4, seed=5), meta)
    assert not bare.exists()  # refused before anything is written
    shutil.copytree(nav.runtime.policy_dir, bare)  # the artifact with its map's tensors taken out
    tensors = load_file(bare / "model.safetensors")
    save_file({k: v for k, v in tensors.items() if not k.startswith("map.")}, bare / "model.safetensors")
    with pytest.raises(CheckpointError, match=rf"{bare}: config.json says has_map but model.safetensors lacks map.bank"):
        PolicyRuntime(bare, load_image_encoder=False)


def test_a_map_artifact_places_the_goal_image_by_its_thumbnail_too(tmp_path):
    """The map's thumbnails of frames 4 and 5 swapped: the goal image (frame 5) is most similar
    to frame 5's embedding but matches frame 4's thumbnail, which outweighs it (weight 10), so the
    actor is sent to frame 4; the shipped thumbnails are the map's."""
    from minav_core.thumbnails import thumbnails

    poses = torch.tensor([[0.3 * i, 0.1 * i, 0.05 * i] for i in range(6)])
    swapped = lambda frames: thumbnails(frames[[0, 1, 2, 3, 5, 4]], 4)  # noqa: E731
    nav, frames, pose_goal, _ = _map_navigator(tmp_path, poses, {"lookahead": 0.0, "goal_candidates": 6,
                                                                  "goal_thumbnail_weight": 10.0, "thumbnail_size": 4},
                                                 thumbs=swapped)
    assert torch.allclose(nav.runtime.map["thumbs"], swapped(frames), atol=2e-3)  # float16 in the artifact
    command, _ = nav.act(frames[0], frames[5])
    np.testing.assert_allclose(command, pose_goal([0, 0], poses[4]), atol=1e-5)


def test_a_map_artifact_gives_its_actor_the_waypoint_on_the_path_to_the_goal(tmp_path):
    """Recorded frames 0.2 m apart on a line: from frame 0 the actor's goal is the first frame
    at least `lookahead` (0.5 m) along the path to the goal (frame 5): frame 3, facing along it."""
    poses = torch.tensor([[0.2 * i, 0.0, 0.1] for i in range(6)])
    nav, frames, expected, _ = _map_navigator(tmp_path, poses, {"lookahead": 0.5, "link": 0.3})
    command, _ = nav.act(frames[0], frames[5])
    np.testing.assert_allclose(command, expected([0, 0], torch.tensor([0.6, 0.0, 0.0])), atol=1e-5)


def test_measured_success_rates_give_the_ranking_and_its_ceiling(corridor, monkeypatch):
    """With fqe.measure_sr fqe-audit's metrics carry the Spearman of FQE against the checkpoints'
    success rates and the ceiling of such a ranking at that many episodes (navmetrics.spearman_ceiling).
    The corridor has no simulator: each checkpoint's episodes are given (successes 2, 5, 8 of 10)."""
    import pandas as pd

    from minav_core.navmetrics import spearman_ceiling

    fqe_select.main(corridor / "params.yaml")
    fqe_audit.main(corridor / "params.yaml")  # fqe.measure_sr false: nothing measured, and it says so
    assert json.loads((corridor / "metrics/fqe_audit.json").read_text()) == {"measured": False}
    assert pd.read_csv(corridor / "plots/fqe_audit.csv").empty and (corridor / "plots/fqe_vs_sr.png").stat().st_size > 0
    raw = yaml.safe_load((corridor / "params.yaml").read_text())
    raw["fqe"]["measure_sr"] = True
    (corridor / "params.yaml").write_text(yaml.safe_dump(raw))
    seen = {}

    def episodes(params, dirs, task_sets, settings, processes):
        seen.update(dirs=[d.name for d in dirs], settings=settings)
        one = lambda k: pd.DataFrame({"declared_step": 10, "there_at_declared": [True] * k + [False] * (10 - k),  # noqa: E731
                                      "first_there_step": 8, "limit_steps": 60, "control_hz": 2.0, "ref_time_s": 4.0,
                                      "path_m": 2.0, "shortest_m": 2.0, "final_distance_m": 1.0})
        return {d.name: one(k) for d, k in zip(dirs, (2, 5, 8))}

    monkeypatch.setattr(fqe_audit, "sr_episodes", episodes)
    fqe_audit.main(corridor / "params.yaml")
    metrics = json.loads((corridor / "metrics/fqe_audit.json").read_text())
    selected = json.loads((corridor / "metrics/fqe.json").read_text())["selected_step"]
    assert seen["dirs"] == [f"step_{s:06d}" for s in STEPS] and seen["settings"]["arrival"]["rule"] == "similarity"
    assert metrics["measured"] and metrics["sr_episodes"] == 10 and metrics["best_sr_step"] == STEPS[2]
    assert metrics["selected_step"] == selected and metrics["selected_sr"] == [0.2, 0.5, 0.8][STEPS.index(selected)]
    assert metrics["spearman_sr_ceiling"] == pytest.approx(spearman_ceiling([0.2, 0.5, 0.8], 10))
    assert -1 <= metrics["spearman_fqe_sr"] <= 1
    assert list(pd.read_csv(corridor / "plots/fqe_audit.csv")["success_rate"]) == [0.2, 0.5, 0.8]
