"""Shipping: the selected artifact runs on a robot without the repository (issue 49).

- the ship stage's `ship` copies the encoder into the artifact (encoder/), and the artifact, copied
  into an empty folder outside the repository as `dvc artifacts get` does, runs `Navigator` from
  there in a process that has none of the pipeline's packages (tests/_robot_side.py), with the
  commands of the artifact in the repository; `minav navigate --robot ros2` gets as far as ROS 2
  itself there, reading no params.yaml;
- an encoder other than the recorded one (weights, config, seed, another copy) is refused in
  one line naming what was expected and what was found, and a missing or damaged encoder folder
  is named file by file;
- a hub encoder ships from the local hub cache and then runs without it; the package's own
  encoder, named by its package path, resolves from any folder.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from safetensors.torch import load_file, save_file

from minav_core.checkpoint import CheckpointError, read_config, save_policy, write_config
from minav_core.config import EncodeConfig
from minav_core.deploy import Navigator
from minav_core.drivers.settings import GuardConfig, artifact_robot
from minav_core.encoders import load_encoder
from minav_core.policy import Actor, ActorSpec
from minav_core.ship import ship
from tests._artifact_meta import checkpoint_meta
from tests._robot_side import ROOT, robot_side

DEFAULT_POLICY = ROOT / "tests/assets/default_policy"  # scripts/make_test_asset.py
RUNTIME = ("arrival", "localizer")  # what ship attaches (minav_core/ship.py)
SETTINGS = {k: v for k, v in read_config(DEFAULT_POLICY).items() if k in RUNTIME}  # the default policy's own
SIMILARITY = {"rule": "similarity", "distance": 0.5, "heading_deg": 45.0}  # an image-mode artifact's arrival rule


def _checkpoint(directory, source=DEFAULT_POLICY):
    """The default policy as train writes its checkpoints: config.json + model.safetensors, no
    encoder/ and no run-time settings."""
    directory.mkdir(parents=True)
    shutil.copy(source / "model.safetensors", directory)
    config = {k: v for k, v in read_config(source).items() if k not in RUNTIME}
    config["encoder"] = {k: v for k, v in config["encoder"].items() if k != "bundle"}
    write_config(directory, config)
    return directory


@pytest.fixture(scope="module")
def shipped(tmp_path_factory):
    """The default policy shipped by the ship stage's own code, then fetched into an empty folder;
    it stops by the similarity proxy, which a goal image held for a full history passes wherever
    the robot's map places it."""
    repo = tmp_path_factory.mktemp("repo")
    settings = SETTINGS | {"arrival": SETTINGS["arrival"] | {"rule": "similarity"}}
    artifact = ship(_checkpoint(repo / "data/train/checkpoints/step_007000"), settings, repo / "data/select/policy")
    robot = tmp_path_factory.mktemp("robot")
    shutil.copytree(artifact, robot / "robot_policy")  # what `dvc artifacts get ... -o robot_policy/` writes
    return robot / "robot_policy"


def _fresh(shipped, tmp_path):
    return shutil.copytree(shipped, tmp_path / "robot_policy")


def _one_line(exc_info) -> str:
    message = str(exc_info.value)
    assert "\n" not in message
    return message


RUN_NAVIGATOR = """
import json, numpy as np, torch
torch.set_num_threads(1)
from minav_core.deploy import Navigator
nav = Navigator("robot_policy")
z = np.load("frames.npz")
steps = [nav.act(frame, z["goal"], None if i == 0 else z["odometry"][i]) for i, frame in enumerate(z["frames"])]
print(json.dumps({"encoder": nav.runtime.encoder.info["id"], "commands": [c.tolist() for c, _ in steps],
                  "reached": [bool(r) for _, r in steps]}))
"""


def test_the_shipped_artifact_carries_its_encoder(shipped):
    config = read_config(shipped)
    info = config["encoder"]
    assert sorted(p.name for p in (shipped / "encoder").iterdir()) == ["config.json", "model.safetensors"]
    assert info["bundle"] == "encoder" and set(info["files"]) == {"config.json", "model.safetensors"}
    for name in info["files"]:  # the package's shipped encoder, byte for byte
        assert (shipped / "encoder" / name).read_bytes() == (ROOT / "minav_core/assets/sim_encoder" / name).read_bytes()
    assert (shipped / "model.safetensors").read_bytes() == (DEFAULT_POLICY / "model.safetensors").read_bytes()
    assert {"robot", "camera", "fit"} <= set(config) and config["robot"]["smooth_tau"] == 0.25


def test_the_shipped_artifact_runs_outside_the_repository_without_the_pipeline(shipped, monkeypatch):
    """From the fetched folder, in a process without mujoco, zarr, dvc or pandas (scipy only for
    a map-mode artifact: the `map-mode` extra): the same commands as the artifact run with the whole
    install, and the goal held for a full history is reached. The robot's odometry is exact."""
    from minav_core.config import CameraConfig, RobotConfig, WorldConfig
    from minav_core.posegraph import relative_pose
    from minav_core.sim.robot import SimBatch
    from minav_core.sim.world import World

    robot = shipped.parent
    monkeypatch.chdir(robot)
    world = World.from_config(WorldConfig())  # the default policy's world and camera
    poses = world.sample_free_poses(np.random.default_rng(0), 4, clearance=0.5)
    poses = np.concatenate([poses[1:], np.repeat(poses[:1], 4, 0)])  # three other places, then the goal's
    with SimBatch(world, RobotConfig(), CameraConfig(), n=1) as sim:
        frames = sim.render_at(poses)
    goal = frames[-1]
    odometry = np.zeros((len(poses), 3))  # row i: the motion from pose i - 1 to pose i (row 0 unused)
    odometry[1:] = relative_pose(torch.from_numpy(poses[:-1]), torch.from_numpy(poses[1:])).numpy()
    np.savez(robot / "frames.npz", frames=frames, goal=goal, odometry=odometry)
    map_mode = read_config(shipped)["mode"] == "map"
    out = robot_side(["-c", RUN_NAVIGATOR], cwd=robot, allow=("scipy",) if map_mode else ())
    assert out.returncode == 0, out.stderr[-3000:]
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["encoder"] == "robot_policy/encoder"  # its own copy, not the repository's
    nav = Navigator(shipped)
    for i, (frame, command, reached) in enumerate(zip(frames, result["commands"], result["reached"])):
        expected, expected_reached = nav.act(frame, goal, None if i == 0 else odometry[i])
        np.testing.assert_allclose(command, expected, atol=1e-5)
        assert reached == expected_reached
    assert result["reached"][-1] and not result["reached"][0]


def test_navigate_on_ros2_reads_no_params_and_needs_only_the_robot_side_install(shipped):
    """`minav navigate --robot ros2` from the fetched folder, without params.yaml: the artifact, its
    encoder, the robot file and the goal image load, and it stops (one line) only at ROS 2 itself."""
    robot = shipped.parent
    from PIL import Image

    Image.fromarray(np.random.default_rng(1).integers(0, 256, (480, 640, 3), dtype=np.uint8)).save(robot / "goal.png")
    (robot / "robot.yaml").write_text("ros2:\n  image_topic: /camera/color/image_raw\n  image_type: compressed\n"
                                      "guard:\n  guard_distance: 0.4\n")
    args = ["-m", "stages.cli", "navigate", "--policy", "robot_policy", "--goal", "goal.png", "--robot", "ros2"]
    out = robot_side([*args, "--robot-config", "robot.yaml"], cwd=robot)
    assert out.returncode == 1 and not (robot / "params.yaml").exists()
    assert out.stderr.strip().splitlines()[-1] == \
        "error: --robot ros2 needs a sourced ROS 2 installation with rclpy (No module named 'rclpy'); for a ROS 2 " \
        "built for another Python, set ros2.python to it (e.g. /usr/bin/python3)", out.stderr
    (robot / "robot.yaml").write_text("ros2:\n  image_topc: /x\n")
    out = robot_side([*args, "--robot-config", "robot.yaml"], cwd=robot)
    assert out.returncode == 1
    assert out.stderr.strip().splitlines()[-1] == "error: robot.yaml: ros2.image_topc: unknown key (typo?)"


def test_the_artifact_gives_the_driver_its_robot_camera_and_fit(shipped):
    meta = read_config(shipped)
    run = artifact_robot(shipped, meta, GuardConfig(guard_distance=0.4))
    assert (run.camera.width, run.camera.height, run.fit) == (128, 128, "center_crop")
    assert run.robot.guard_distance == 0.4 and run.robot.vx_max == meta["robot"]["vx_max"]
    assert run.robot.control_hz == 2.0 and run.robot.smooth_tau == meta["robot"]["smooth_tau"]
    with pytest.raises(CheckpointError) as err:
        artifact_robot(shipped, {k: v for k, v in meta.items() if k != "camera"})
    assert _one_line(err).startswith(f"{shipped / 'config.json'}: camera: Field required")


def test_the_package_encoder_resolves_from_any_folder(shipped, tmp_path, monkeypatch):
    """A checkpoint names the shipped simulator encoder by its package path: outside the repository
    that is the installed package's copy (the files the artifact carries)."""
    monkeypatch.chdir(tmp_path)
    info = read_config(shipped)["encoder"]
    encoder = load_encoder(EncodeConfig(model=info["id"], feature="cls", input_height=128, input_width=128, device="cpu"))
    assert encoder.info["files"] == info["files"] and encoder.info["sha256"] == info["sha256"]


def _resave(path, change):
    tensors = load_file(str(path))
    change(tensors)
    save_file(tensors, str(path))


@pytest.mark.parametrize("damage, expected", [
    ("missing folder", "encoder: not found; the artifact ships its encoder there (config.json, model.safetensors)"),
    ("missing weights", "encoder/model.safetensors: missing (expected sha256 7932742dbea77432)"),
    ("truncated weights", "encoder/model.safetensors: sha256 "),
    ("other weights", "encoder/model.safetensors: sha256 "),
    ("other config", "encoder/config.json: sha256 "),
    ("extra file", "encoder/model.safetensors.index.json: not a file of the encoder the policy was trained on"),
])
def test_a_missing_or_damaged_encoder_folder_is_named(shipped, tmp_path, damage, expected):
    policy = _fresh(shipped, tmp_path)
    folder = policy / "encoder"
    if damage == "missing folder":
        shutil.rmtree(folder)
    elif damage == "missing weights":
        (folder / "model.safetensors").unlink()
    elif damage == "truncated weights":
        data = (folder / "model.safetensors").read_bytes()
        (folder / "model.safetensors").write_bytes(data[: len(data) // 2])
    elif damage == "other weights":  # one weight changed: a different encoder
        _resave(folder / "model.safetensors", lambda t: t[next(iter(t))].add_(1e-3))
    elif damage == "other config":
        config = json.loads((folder / "config.json").read_text())
        (folder / "config.json").write_text(json.dumps({**config, "layer_norm_eps": 1e-6}))
    else:
        (folder / "model.safetensors.index.json").write_text("{}")
    with pytest.raises(CheckpointError) as err:
        Navigator(policy)
    message = _one_line(err)
    assert message.startswith(str(policy / expected.split(":")[0])) and expected in message, message
    if damage != "missing folder":
        assert "(config.json encoder.files)" in message and "fetch the artifact again" in message


def test_another_encoder_is_refused_naming_expected_and_found(shipped, tmp_path):
    """A different encoder given in place of the artifact's (`encoder_model`): the weights and the
    config enter the hash, so a changed config alone is refused; an identical copy is accepted."""
    policy = _fresh(shipped, tmp_path)
    copy = shutil.copytree(policy / "encoder", tmp_path / "copy")
    assert Navigator(policy, encoder_model=str(copy)).runtime.encoder.info["id"] == str(copy)
    config = json.loads((copy / "config.json").read_text())
    (copy / "config.json").write_text(json.dumps({**config, "layer_norm_eps": 1e-6}))
    found = load_encoder(EncodeConfig(model=str(copy), feature="cls", input_height=128, input_width=128,
                                      device="cpu")).info["sha256"]
    expected = read_config(policy)["encoder"]["sha256"]
    with pytest.raises(CheckpointError) as err:
        Navigator(policy, encoder_model=str(copy))
    assert _one_line(err) == (f"{policy}: encoder '{copy}' has sha256 {found[:16]}, the artifact expects {expected[:16]} "
                              "('minav_core/assets/sim_encoder', config.json encoder.sha256, differing in config.json)")


def test_a_builtin_encoder_is_rebuilt_from_its_recipe_and_checked(tmp_path):
    """random-cnn ships no files: id, revision and seed rebuild it, and the sha256 of the weights
    they rebuild is checked (a recorded seed the weights do not come from is refused)."""
    encoder = load_encoder(EncodeConfig(model="random-cnn", feature="grid", grid=2, input_height=32, input_width=32,
                                        seed=3, device="cpu"))
    actor = Actor(ActorSpec(feature_dim=encoder.info["dim"], history=2, hidden=16, layers=1, projector=0,
                            layer_norm=False, last_init=0.5))
    policy = ship(save_policy(tmp_path / "ckpt", actor, checkpoint_meta(encoder=encoder.info)), {"arrival": SIMILARITY},
                  tmp_path / "policy")
    assert not (policy / "encoder").exists()
    assert Navigator(policy).runtime.encoder.info["sha256"] == encoder.info["sha256"]
    config = read_config(policy)
    config["encoder"]["seed"] = 4
    write_config(policy, config)
    with pytest.raises(CheckpointError, match=rf"^{policy}: encoder 'random-cnn' has sha256 [0-9a-f]{{16}}, the artifact "
                                              rf"expects {encoder.info['sha256'][:16]} "
                                              rf"\('random-cnn', config.json encoder.sha256\)$"):
        Navigator(policy)


def test_shipping_refuses_an_encoder_that_changed_since_training(tmp_path):
    """The encoder named by the checkpoint is no longer the one it was trained on: nothing ships."""
    ckpt = _checkpoint(tmp_path / "ckpt")
    config = read_config(ckpt)
    config["encoder"]["files"] = {**config["encoder"]["files"], "model.safetensors": "0" * 64}
    write_config(ckpt, config)
    with pytest.raises(CheckpointError) as err:
        ship(ckpt, {"arrival": SIMILARITY}, tmp_path / "policy")
    message = _one_line(err)
    named, _, rest = message.partition(": sha256 ")
    assert Path(named).resolve() == ROOT / "minav_core/assets/sim_encoder/model.safetensors"
    assert "expected 0000000000000000" in rest and f"not the encoder {ckpt} was trained on" in rest
    assert not (tmp_path / "policy").exists()


HUB_SHIP = """
import json, shutil, sys
from pathlib import Path
from minav_core.checkpoint import save_policy
from minav_core.config import EncodeConfig
from minav_core.deploy import Navigator
from minav_core.encoders import load_encoder
from minav_core.policy import Actor, ActorSpec
from minav_core.ship import ship
import numpy as np

encoder = load_encoder(EncodeConfig(model="minav-test/tiny-vit", feature="cls", input_height=32, input_width=32, device="cpu"))
actor = Actor(ActorSpec(feature_dim=encoder.info["dim"], history=2, hidden=16, layers=1, projector=0, layer_norm=False,
                        last_init=0.5))
from tests._artifact_meta import checkpoint_meta
policy = ship(save_policy(Path("ckpt"), actor, checkpoint_meta(encoder=encoder.info)),
              {"arrival": {"rule": "similarity", "distance": 0.5, "heading_deg": 45.0}}, Path("policy"))
shutil.rmtree(sys.argv[1])  # the hub cache is gone: the artifact's own copy must do
frame = np.zeros((32, 32, 3), np.uint8)
nav = Navigator(policy)
nav.act(frame, frame)
print(json.dumps({"revision": encoder.info["revision"], "files": sorted(p.name for p in (policy / "encoder").iterdir()),
                  "loaded_from": nav.runtime.encoder.info["id"]}))
"""


def test_a_hub_encoder_ships_from_the_local_hub_cache(tmp_path):
    """A hub id (in the local cache, offline) is shipped from the cache's snapshot, and the artifact
    then runs with the cache deleted."""
    from transformers import DINOv3ViTConfig, DINOv3ViTModel

    commit = "0123456789abcdef0123456789abcdef01234567"
    repo = tmp_path / "hub/models--minav-test--tiny-vit"
    torch.manual_seed(0)
    DINOv3ViTModel(DINOv3ViTConfig(hidden_size=32, intermediate_size=64, num_hidden_layers=2, num_attention_heads=2,
                                   patch_size=8)).save_pretrained(repo / "snapshots" / commit)
    (repo / "refs").mkdir()
    (repo / "refs/main").write_text(commit)
    out = robot_side(["-c", HUB_SHIP, str(tmp_path / "hub")], cwd=tmp_path, env={"HF_HUB_CACHE": str(tmp_path / "hub")})
    assert out.returncode == 0, out.stderr[-3000:]
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result == {"revision": commit, "files": ["config.json", "model.safetensors"], "loaded_from": "policy/encoder"}
