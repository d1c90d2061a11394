"""config.json validated as a whole (minav_core/artifact_config.py, issue 47 item 5).

- a freshly trained checkpoint and the artifact shipped from it validate, and so does the
  repository's default policy; a checkpoint has no arrival rule, a shipped artifact has one;
- a key missing (critic, mode, history, ...), a bad value, an unknown key or another format
  version stops every reader with one line naming the key, before anything is loaded;
- writers are refused the same way: a bad config.json never reaches the disk.
"""

from __future__ import annotations

import json
import shutil

import pytest

from minav_core.artifact_config import FORMAT, PolicyConfig, validate_config
from minav_core.checkpoint import CheckpointError, load_policy, read_config, save_policy, write_config
from minav_core.config import ArrivalConfig, MapConfig
from minav_core.deploy import Navigator, PolicyRuntime
from minav_core.policy import Actor, ActorSpec
from tests._artifact_meta import checkpoint_meta
from tests._corridor import write_corridor
from tests._robot_side import ROOT

DEFAULT_POLICY = ROOT / "tests/assets/default_policy"
SIMILARITY = {"rule": "similarity", "distance": 0.5, "heading_deg": 45.0}
TRAIN = {"steps": 10, "save_every": 10, "log_every": 5, "batch_size": 16, "hidden": 16, "layers": 1, "candidates": 8}


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """(checkpoint, artifact): a 10-step train run on the corridor, shipped by ship (minav_core/ship.py)."""
    from minav_core.ship import ship
    from stages import distance, train

    root = tmp_path_factory.mktemp("trained")
    params = write_corridor(root, {"a": 2}, length=40, train=TRAIN, distance={"dim": 0})
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(root)
        distance.main(params)
        train.main(params)
    checkpoint = root / "data/train/checkpoints/step_000010"
    return checkpoint, ship(checkpoint, {"arrival": SIMILARITY}, root / "data/select/policy")


def test_a_trained_checkpoint_and_its_shipped_artifact_validate(trained):
    checkpoint, artifact = trained
    config = validate_config(json.loads((checkpoint / "config.json").read_text()), checkpoint / "config.json")
    assert config.format == FORMAT and config.arrival is None and config.critic is not None and config.mode == "image"
    shipped = validate_config(json.loads((artifact / "config.json").read_text()), artifact / "config.json")
    assert shipped.arrival.rule == "similarity"
    assert shipped.model_dump(exclude={"arrival"}) == config.model_dump(exclude={"arrival"})
    assert isinstance(PolicyRuntime(artifact, load_image_encoder=False).arrival().rule, str)


def test_the_default_policy_asset_validates():
    """scripts/make_test_asset.py's map-mode artifact: its run-time settings attached, the package encoder named."""
    config = PolicyConfig.model_validate(read_config(DEFAULT_POLICY), strict=True)
    assert config.mode == "map" and config.has_map and config.localizer is not None
    assert config.arrival.rule == ArrivalConfig().rule and config.localizer.gain == MapConfig().gain  # today's defaults
    assert config.encoder.kind == "transformers" and config.encoder.files and config.encoder.bundle is None


def _drop(key):
    def change(config):
        head, _, tail = key.partition(".")
        del (config[head] if tail else config)[tail or head]
    return change


def _set(key, value):
    def change(config):
        head, _, tail = key.partition(".")
        (config[head] if tail else config)[tail or head] = value
    return change


REMAKE = "re-make it with `dvc repro ship` (train onward when its checkpoints are of that version too)"
CASES = [
    (_drop("critic"), "key 'critic' missing (expected the critic's spec, or null for the plain actor)"),
    (_drop("mode"), "key 'mode' missing (expected one of 'image', 'state', 'map')"),
    (_drop("history"), "key 'history' missing (expected an integer)"),
    (_drop("thresholds.similarity_frames"), "key 'thresholds.similarity_frames' missing (expected an integer)"),
    (_drop("encoder.sha256"), "key 'encoder.sha256' missing (expected a string)"),
    (_drop("robot.guard_distance"), "key 'robot.guard_distance' missing (expected a number)"),
    (_drop("candidate_tie"), "key 'candidate_tie' missing (a policy with a critic needs candidates, candidate_seed, "
                             "candidate_tie, candidate_goal_speeds)"),
    (_set("robot.vx_max", "fast"), "key 'robot.vx_max': expected a number, got 'fast'"),
    (_set("robot.vx_max", -1), "key 'robot.vx_max': must be greater than 0, got -1"),
    (_set("mode", "images"), "key 'mode': expected one of 'image', 'state', 'map', got 'images'"),
    (_set("fit", None), "key 'fit': expected one of 'center_crop', 'stretch', got None"),
    (_set("has_center", "yes"), "key 'has_center': expected true or false, got 'yes'"),
    (_set("history", 3), "keys 'history' and 'feature_dim' (3, 4) must be the actor's (8, 4)"),
    (_set("state_norm", None), "key 'state_norm' is null, but a mode 'map' policy reads pose features"),
    (_set("mode", "image"), "key 'has_map': a map-mode policy carries its map, another mode none "
                            "(mode 'image', has_map True)"),
    (_set("localizer.gate", "1 m"), "key 'localizer.gate': expected a number, got '1 m'"),
    (_set("arrival.rule", "near"), "key 'arrival.rule': expected one of 'map', 'similarity', 'map_and_similarity', "
                                   "got 'near'"),
    (_set("robot.smooth_hz", 3.0), "key 'robot': robot.smooth_hz (3) must be a whole multiple of robot.control_hz"),
    (_set("speed", 1.0), f"key 'speed' is not a key of {FORMAT} (a typo, or written by another version?)"),
    (_set("format", "minav-policy/1"), f"format 'minav-policy/1' is not supported; this version reads '{FORMAT}': "
                                       f"{REMAKE}"),
    (_set("format", "minav-policy/3"), f"format 'minav-policy/3' is not supported; this version reads '{FORMAT}': "
                                       f"{REMAKE}"),
]


@pytest.fixture()
def artifact(tmp_path):
    return shutil.copytree(DEFAULT_POLICY, tmp_path / "policy")


@pytest.mark.parametrize("change, expected", CASES)
def test_a_bad_config_is_one_line_naming_the_key_and_loads_nothing(artifact, change, expected):
    config = json.loads((artifact / "config.json").read_text())
    change(config)
    (artifact / "config.json").write_text(json.dumps(config))
    for load in (read_config, load_policy, Navigator):
        with pytest.raises(CheckpointError) as err:
            load(artifact)
        assert str(err.value) == f"{artifact / 'config.json'}: {expected}"


def test_a_null_critic_over_critic_weights_is_refused(artifact):
    config = json.loads((artifact / "config.json").read_text())
    config = {k: v for k, v in config.items() if not k.startswith("candidate")} | {"critic": None}
    (artifact / "config.json").write_text(json.dumps(config))
    with pytest.raises(CheckpointError, match=rf"^{artifact}: config.json critic is null but model.safetensors carries "
                                              "critic weights$"):
        load_policy(artifact)


def test_writers_are_refused_before_anything_is_written(tmp_path, artifact):
    actor = Actor(ActorSpec(feature_dim=48, history=2, hidden=16, layers=1, projector=0, layer_norm=False))
    meta = checkpoint_meta()
    del meta["thresholds"]
    with pytest.raises(CheckpointError) as err:
        save_policy(tmp_path / "ckpt", actor, meta)
    assert str(err.value) == f"{tmp_path / 'ckpt/config.json'}: key 'thresholds' missing (expected an object with " \
                             "reward, success, similarity_frames, gt_distance, gt_heading_deg)"
    assert not (tmp_path / "ckpt").exists()
    before = (artifact / "config.json").read_text()
    with pytest.raises(CheckpointError, match=r"key 'arrival.distance': must be greater than 0, got 0"):
        write_config(artifact, read_config(artifact) | {"arrival": SIMILARITY | {"distance": 0}})
    assert (artifact / "config.json").read_text() == before


def test_a_checkpoint_without_run_time_settings_loads_but_does_not_navigate(trained, artifact):
    """A training checkpoint is valid without its arrival rule and localizer (ship attaches them);
    deployment refuses it in one line."""
    checkpoint, _ = trained
    assert "arrival" not in read_config(checkpoint)
    with pytest.raises(CheckpointError, match=rf"^{checkpoint}: config.json has no arrival rule .*`dvc repro ship`$"):
        PolicyRuntime(checkpoint, load_image_encoder=False).arrival()
    config = json.loads((artifact / "config.json").read_text())
    del config["localizer"]
    (artifact / "config.json").write_text(json.dumps(config))
    assert read_config(artifact)["mode"] == "map"
    with pytest.raises(CheckpointError) as err:
        Navigator(artifact)
    assert str(err.value) == (f"{artifact}: config.json has no localizer (a map-mode checkpoint gets it when shipped): "
                              "re-ship it with `dvc repro ship`")
