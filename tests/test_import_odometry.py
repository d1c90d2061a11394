"""Odometry in imported shards: nav_msgs/Odometry and /tf in ROS bags written with `rosbags`, the
folder's odometry CSV, a log without odometry (the ingest stage's warning: test_importers.py),
and the map stage on an imported shard."""

import json
import math

import numpy as np
import pytest
import torch
import yaml

from minav_core import store
from minav_core.importers import MissingTopicError, import_source, write_imported_shard
from minav_core.importers.align import NS
from minav_core.posegraph import relative_pose

pytest.importorskip("rosbags")
from tests._odometry_msgs import odometry_msg, tf_msg  # noqa: E402
from tests.test_importers import SIZE, _image, _params, _raw_msg, _twist, _write_bag, _write_folder, tiny_params  # noqa: E402


def _pose(t: np.ndarray) -> np.ndarray:
    """A known drive [len(t), 3]: speeding up along x, weaving in y, turning through +-pi."""
    t = np.asarray(t, np.float64)
    yaw = 0.9 * t - 2.0
    return np.column_stack([0.3 * t + 0.02 * t**2, 0.5 * np.sin(0.4 * t), np.arctan2(np.sin(yaw), np.cos(yaw))])


def _expected(a_s, b_s) -> np.ndarray:
    """The true motions from times a to times b in the axes at a (the map's relative_pose)."""
    return relative_pose(torch.from_numpy(_pose(a_s)), torch.from_numpy(_pose(b_s))).numpy()


def _drive_bag(path, more: dict) -> object:
    """10 Hz frames over 0-8 s and 2 Hz commands silent over 2.5-4.5 s (two episodes, ticks at k / 2 s)."""
    frame_s = np.arange(0, 8.0, 0.1)
    cmd_s = np.concatenate([np.arange(0, 2.51, 0.5), np.arange(4.5, 7.51, 0.5)])
    return _write_bag(path, [(round(t * NS), _raw_msg(_image(i), round(t * NS))) for i, t in enumerate(frame_s)],
                      [(round(t * NS), _twist((0.2, 0.0, 0.1))) for t in cmd_s], more=more)


TICKS = np.concatenate([np.arange(0, 2.51, 0.5), np.arange(4.5, 7.51, 0.5)])  # the drive bag's frames
ODOMETRY_S = np.append(0.0, 0.003 + np.arange(0, 8.5, 0.02))  # 50 Hz, between the frames' times, to 8.5 s


def test_odometry_messages_give_the_true_motions_and_one_drive_across_the_command_gap(tmp_path):
    odometry = [(round(t * NS), odometry_msg(p, round(t * NS))) for t, p in zip(ODOMETRY_S, _pose(ODOMETRY_S))]
    params = _params()
    log = import_source(_drive_bag(tmp_path / "run", {"/odom": odometry}), params)
    out = write_imported_shard(tmp_path / "run.zarr", log, params)
    shard = store.open_trajectory_shard(tmp_path / "run.zarr")
    np.testing.assert_array_equal(shard.episode_ends, [6, 13])
    # row t: frame t to frame t + 1, across the silence too (row 5: 2.5 s to 4.5 s); the last row
    # to the tick after it (8.0 s), which the odometry covers
    expected = _expected(TICKS, np.append(TICKS[1:], 8.0))
    np.testing.assert_allclose(shard.odometry, expected, atol=1e-4)
    assert np.abs(shard.odometry[5, :2]).max() > 0.4  # the robot moved on during the silence
    assert shard.attrs["episode_start"] == "continue" and log.continuous and not log.warnings
    assert shard.attrs["source"]["odometry"] == "topic '/odom' (nav_msgs/msg/Odometry)"
    assert shard.attrs["ticks_without_odometry"] == 0 and out["odometry"] == shard.attrs["source"]["odometry"]


def test_a_bag_with_only_tf_gives_the_odom_to_base_link_transforms(tmp_path):
    offset = np.array([0.2, 0.0, 0.0])  # base_link -> laser: a distractor, like map -> odom
    tf = [(round(t * NS), tf_msg([("map", "odom", offset), ("odom", "base_link", p), ("base_link", "laser", offset)],
                                  round(t * NS))) for t, p in zip(ODOMETRY_S, _pose(ODOMETRY_S))]
    log = import_source(_drive_bag(tmp_path / "run", {"/tf": tf}), _params())
    np.testing.assert_allclose(log.odometry, _expected(TICKS, np.append(TICKS[1:], 8.0)), atol=1e-4)
    assert log.source["odometry"] == "/tf odom -> base_link" and log.continuous


def test_an_odometry_silence_across_an_episode_end_keeps_the_episodes_apart(tmp_path):
    quiet = (ODOMETRY_S < 2.7) | (ODOMETRY_S > 4.3)  # the odometry stops during the command silence
    odometry = [(round(t * NS), odometry_msg(p, round(t * NS)))
                for t, p in zip(ODOMETRY_S[quiet], _pose(ODOMETRY_S[quiet]))]
    log = import_source(_drive_bag(tmp_path / "run", {"/odom": odometry}), _params())
    assert not log.continuous
    targets = np.append(TICKS[1:], 8.0)
    targets[5] = 3.0  # the tick after episode 0's last: inside the silence, so no motion is known
    expected = _expected(TICKS, targets)
    expected[5] = 0.0
    np.testing.assert_allclose(log.odometry, expected, atol=1e-4)
    params = _params()
    write_imported_shard(tmp_path / "run.zarr", log, params)
    assert store.open_trajectory_shard(tmp_path / "run.zarr").attrs["episode_start"] == "separate"


def test_ticks_outside_the_odometry_are_left_out(tmp_path):
    late = ODOMETRY_S > 0.9  # odometry starts after the first frames
    odometry = [(round(t * NS), odometry_msg(p, round(t * NS))) for t, p in zip(ODOMETRY_S[late], _pose(ODOMETRY_S[late]))]
    log = import_source(_drive_bag(tmp_path / "run", {"/odom": odometry}), _params())
    np.testing.assert_array_equal(log.alignment.tick_ns / NS, TICKS[2:])  # 0.0 and 0.5 s have no odometry
    assert log.alignment.ticks_without_odometry == 2


def test_a_bag_without_odometry_imports_with_one_warning_line(tmp_path):
    bag = _drive_bag(tmp_path / "run", {})
    params = _params()
    log = import_source(bag, params)
    write_imported_shard(tmp_path / "run.zarr", log, params)
    shard = store.open_trajectory_shard(tmp_path / "run.zarr")
    assert shard.odometry is None and len(shard) == 13 and shard.attrs["source"]["odometry"] is None
    assert log.warnings == [f"{bag}: no messages on '/odom' (ingest.odometry_topic) nor odom -> base_link transforms "
                            "on /tf: imported without odometry, so map mode (train.mode: map) cannot use this shard"]


def test_the_odometry_topic_with_another_type_names_the_key(tmp_path):
    bag = _drive_bag(tmp_path / "run", {"/odom": [(0, _twist((0, 0, 0)))]})
    with pytest.raises(MissingTopicError, match=r"topic '/odom' \(ingest.odometry_topic\) carries geometry_msgs/msg/Twist"):
        import_source(bag, _params())


def test_ros1_bag_odometry_of_an_arc(tmp_path):
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.typesys import Stores, get_typestore

    ts1 = get_typestore(Stores.ROS1_NOETIC)
    types = ts1.types

    def header(t_ns, frame):
        return types["std_msgs/msg/Header"](seq=0, stamp=types["builtin_interfaces/msg/Time"](sec=t_ns // NS,
                                                                                            nanosec=t_ns % NS), frame_id=frame)

    v, w = 0.25, 0.5  # the commanded arc
    vec = types["geometry_msgs/msg/Vector3"]
    with Writer1(tmp_path / "run.bag") as writer:
        images = writer.add_connection("/camera/image_raw", "sensor_msgs/msg/Image", typestore=ts1)
        commands = writer.add_connection("/cmd_vel", "geometry_msgs/msg/Twist", typestore=ts1)
        odom = writer.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=ts1)
        for i in range(121):  # 20 Hz odometry over 0-6 s, frames at every other sample to 5.9 s
            t_ns, t = i * NS // 20, i / 20
            q = types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(w * t / 2), w=math.cos(w * t / 2))
            pose = types["geometry_msgs/msg/Pose"](
                position=types["geometry_msgs/msg/Point"](x=v / w * math.sin(w * t), y=v / w * (1 - math.cos(w * t)), z=0.0),
                orientation=q)
            twist = types["geometry_msgs/msg/Twist"](linear=vec(x=v, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=w))
            msg = types["nav_msgs/msg/Odometry"](
                header=header(t_ns, "odom"), child_frame_id="base_link",
                pose=types["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                twist=types["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)))
            writer.write(odom, t_ns, ts1.serialize_ros1(msg, odom.msgtype))
            if i % 2 == 0 and i < 120:
                rgb = _image(i // 2)
                image = types["sensor_msgs/msg/Image"](header=header(t_ns, "camera"), height=SIZE, width=SIZE,
                                                       encoding="rgb8", is_bigendian=0, step=3 * SIZE, data=rgb.reshape(-1))
                writer.write(images, t_ns, ts1.serialize_ros1(image, images.msgtype))
            if i % 10 == 0 and i < 120:
                writer.write(commands, t_ns, ts1.serialize_ros1(twist, commands.msgtype))
    log = import_source(tmp_path / "run.bag", _params())
    step = [v / w * math.sin(w * 0.5), v / w * (1 - math.cos(w * 0.5)), w * 0.5]  # every 0.5 s, in its own axes
    np.testing.assert_allclose(log.odometry, np.tile(step, (12, 1)), atol=1e-6)


# ---------------------------------------------------------------- folders
def _write_odometry_csv(folder, times_s, time_column="t", origin=1000.0):
    """The known drive from `origin` seconds on, as an odometry CSV of the frames' clock."""
    pose = _pose(np.asarray(times_s) - origin)
    times = times_s if time_column == "t" else np.round(np.asarray(times_s) * NS).astype(np.int64)
    rows = [f"{time_column},x,y,yaw"] + [f"{t},{p[0]},{p[1]},{p[2]}" for t, p in zip(times, pose)]
    (folder / "odometry.csv").write_text("\n".join(rows) + "\n")


@pytest.mark.parametrize("time_column", ["t", "t_ns"])
def test_a_folder_with_its_odometry_csv(tmp_path, time_column):
    frame_s = 1000.0 + np.arange(0, 5.0, 0.25)
    cmd_s = 1000.0 + np.arange(0, 5.0, 0.5)
    folder = _write_folder(tmp_path / "log", frame_s, cmd_s, np.tile([0.2, 0.0, 0.1], (len(cmd_s), 1)))
    _write_odometry_csv(folder, 1000.0 - 0.03 + np.arange(0, 5.25, 0.04), time_column)  # 25 Hz, around the frames
    params = _params()
    write_imported_shard(tmp_path / "log.zarr", import_source(folder, params), params)
    shard = store.open_trajectory_shard(tmp_path / "log.zarr")
    ticks = np.arange(0, 4.51, 0.5)
    np.testing.assert_allclose(shard.odometry, _expected(ticks, ticks + 0.5), atol=1e-4)
    assert shard.attrs["source"]["odometry"] == str(folder / "odometry.csv")


def test_the_odometry_csv_with_a_missing_column_names_it(tmp_path):
    folder = _write_folder(tmp_path / "log", np.arange(0, 5, 0.25), np.arange(0, 5, 0.5), np.zeros((10, 3)))
    (folder / "odometry.csv").write_text("t,x,y\n0,0,0\n")
    with pytest.raises(ValueError, match=r"odometry.csv: expected columns t \(seconds\) or t_ns, and x, y, yaw"):
        import_source(folder, _params())


# ---------------------------------------------------------------- the map stage on an imported shard
def test_the_map_stage_maps_an_imported_shard(tmp_path, monkeypatch):
    from stages import map as map_stage

    frame_s = np.arange(0, 20.0, 0.25)
    cmd_s = np.arange(0, 20.0, 0.5)
    _write_folder(tmp_path / "log", frame_s, cmd_s, np.tile([0.2, 0.0, 0.1], (len(cmd_s), 1)))
    _write_odometry_csv(tmp_path / "log", np.arange(0, 20.2, 0.05), origin=0.0)
    raw = tiny_params()
    raw["collect"]["shards"] = []
    raw["ingest"] = {"min_episode_steps": 4, "shards": [{"name": "lab", "source": "log"}]}
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(raw))
    monkeypatch.chdir(tmp_path)
    params = _params()
    write_imported_shard(tmp_path / "data/traj/lab.zarr", import_source(tmp_path / "log", params), params)
    n = len(store.open_trajectory_shard(tmp_path / "data/traj/lab.zarr"))
    emb = np.random.default_rng(0).standard_normal((n, 8)).astype(np.float32)  # unlike frames: no closures
    store.write_embedding_shard(tmp_path / "data/emb/lab.zarr", emb / np.linalg.norm(emb, axis=1, keepdims=True),
                                np.ones(n, np.float32), {"id": "random", "dim": 8})
    (tmp_path / "data/goals").mkdir(parents=True)
    np.savez(tmp_path / "data/goals/goals.npz", goal_index=np.arange(n), center=np.zeros(8, np.float32))
    (tmp_path / "data/goals/stats.json").write_text(json.dumps({"reward_threshold": 0.9, "success_threshold": 0.9}))
    map_stage.main(tmp_path / "params.yaml")
    assert not (tmp_path / "data/map/off.json").exists()
    with np.load(tmp_path / "data/map/map.npz") as z:
        poses, mapped = z["poses"], z["mapped"]
    assert poses.shape == (n, 3) and mapped.all() and n == 40
    # one episode, no closures: the map is the odometry chain, the drive up to a rigid motion
    ticks = np.arange(0, 19.51, 0.5)
    np.testing.assert_allclose(relative_pose(torch.from_numpy(poses[:-1]).double(), torch.from_numpy(poses[1:]).double()),
                               _expected(ticks[:-1], ticks[1:]), atol=1e-3)
