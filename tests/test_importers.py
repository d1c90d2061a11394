"""Real-robot logs -> trajectory shards: ROS 2 bags written with `rosbags`, plain folders, and the errors."""

import io
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

from minav_core import store
from minav_core.config import Params
from minav_core.importers import (BadCommandsError, EmptySourceError, IngestError, MissingTopicError, NoOverlapError,
                                  UnreadableImageError, import_source, write_imported_shard)
from minav_core.importers.align import NS, align_streams
from minav_core.importers.images import fit_frame, raw_image_to_rgb
from minav_core.sim.robot import action_to_velocity, velocity_to_action
from tests.pipeline_params import tiny_params

pytest.importorskip("rosbags")
from rosbags.rosbag2 import Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

TS = get_typestore(Stores.ROS2_HUMBLE)
SIZE = 32  # tiny_params camera


def _params(**ingest) -> Params:
    raw = tiny_params()
    raw["ingest"] = {"min_episode_steps": 4, **ingest}
    return Params.model_validate(raw)


def _colour(i: int) -> np.ndarray:
    """A distinct RGB colour per frame index, so the importer's frame choice is checkable."""
    return np.array([(37 * i) % 256, (11 * i + 50) % 256, (5 * i + 200) % 256], dtype=np.uint8)


def _image(i: int, h: int = SIZE, w: int = SIZE) -> np.ndarray:
    return np.broadcast_to(_colour(i), (h, w, 3)).copy()


def _stamp(t_ns: int):
    return TS.types["builtin_interfaces/msg/Time"](sec=t_ns // NS, nanosec=t_ns % NS)


def _raw_msg(rgb: np.ndarray, t_ns: int):
    bgr = np.ascontiguousarray(rgb[..., ::-1])
    header = TS.types["std_msgs/msg/Header"](stamp=_stamp(t_ns), frame_id="camera")
    return TS.types["sensor_msgs/msg/Image"](header=header, height=bgr.shape[0], width=bgr.shape[1], encoding="bgr8",
                                             is_bigendian=0, step=bgr.shape[1] * 3, data=bgr.reshape(-1))


def _compressed_msg(data: bytes, t_ns: int):
    header = TS.types["std_msgs/msg/Header"](stamp=_stamp(t_ns), frame_id="camera")
    return TS.types["sensor_msgs/msg/CompressedImage"](header=header, format="png",
                                                       data=np.frombuffer(data, dtype=np.uint8))


def _png(rgb: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, format="PNG")
    return buf.getvalue()


def _twist(v, stamped: bool = False, t_ns: int = 0):
    vec = TS.types["geometry_msgs/msg/Vector3"]
    twist = TS.types["geometry_msgs/msg/Twist"](linear=vec(x=float(v[0]), y=float(v[1]), z=0.0),
                                                angular=vec(x=0.0, y=0.0, z=float(v[2])))
    if not stamped:
        return twist
    header = TS.types["std_msgs/msg/Header"](stamp=_stamp(t_ns), frame_id="base_link")
    return TS.types["geometry_msgs/msg/TwistStamped"](header=header, twist=twist)


def _write_bag(path: Path, images: list[tuple[int, object]], commands: list[tuple[int, object]],
               image_topic="/camera/image_raw", command_topic="/cmd_vel",
               more: dict[str, list[tuple[int, object]]] | None = None) -> Path:
    """A ROS 2 bag of the image and command messages [(receive time ns, message)], and `more` topics."""
    with Writer(path, version=9) as writer:
        streams = []
        for topic, msgs in ((image_topic, images), (command_topic, commands), *(more or {}).items()):
            msgtype = msgs[0][1].__msgtype__ if msgs else "sensor_msgs/msg/Image"
            streams.append((writer.add_connection(topic, msgtype, typestore=TS), msgs))
        for conn, msgs in streams:
            for t, msg in msgs:
                writer.write(conn, t, TS.serialize_cdr(msg, conn.msgtype))
    return path


def _commands(times_s: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Random velocities inside the robot's ranges (vx >= 0)."""
    p = _params().robot
    return np.column_stack([rng.uniform(0, p.vx_max, len(times_s)), rng.uniform(-p.vy_max, p.vy_max, len(times_s)),
                            rng.uniform(-p.w_max, p.w_max, len(times_s))])


# ---------------------------------------------------------------- ROS 2 bags
def test_raw_bag_round_trips_into_a_shard_with_an_episode_split_at_the_command_gap(tmp_path):
    base = 1_700_000_000 * NS
    frame_s = np.arange(0, 8.0, 0.1)  # 10 Hz camera
    cmd_s = np.concatenate([np.arange(0, 2.51, 0.5), np.arange(4.5, 7.51, 0.5)])  # 2 Hz, silent 2.5-4.5 s
    vel = _commands(cmd_s, np.random.default_rng(0))
    bag = _write_bag(tmp_path / "run1",
                     [(base + round(t * NS), _raw_msg(_image(i), base + round(t * NS))) for i, t in enumerate(frame_s)],
                     [(base + round(t * NS), _twist(v)) for t, v in zip(cmd_s, vel)])
    params = _params()
    out = tmp_path / "traj" / "run1.zarr"
    summary = write_imported_shard(out, import_source(bag, params), params)
    shard = store.open_trajectory_shard(out)

    # ticks every 0.5 s; each command holds one command interval (0.5 s), so: 0..2.5 s (6), the
    # silence from 3.0 to 4.5 s, then 4.5..7.5 s (7)
    ticks = np.concatenate([np.arange(0, 2.51, 0.5), np.arange(4.5, 7.51, 0.5)])
    cmd_of_tick = np.searchsorted(cmd_s, ticks + 1e-9) - 1
    expected_frames = np.stack([_image(int(round(t * 10))) for t in ticks])
    expected_actions = velocity_to_action(*vel[cmd_of_tick].T, params.robot)
    np.testing.assert_array_equal(shard.episode_ends, [6, 13])
    np.testing.assert_array_equal(shard.frames[...], expected_frames)  # bgr8 came back as RGB
    np.testing.assert_allclose(shard.actions, expected_actions, atol=1e-6)
    np.testing.assert_allclose(np.column_stack(action_to_velocity(shard.actions, params.robot)), vel[cmd_of_tick],
                               atol=1e-6)
    assert shard.pose is None
    assert shard.attrs["source"]["image_topic"] == "/camera/image_raw" and shard.attrs["control_hz"] == 2.0
    assert shard.attrs["robot"]["vx_max"] == params.robot.vx_max and shard.attrs["image_size"] == [SIZE, SIZE]
    assert summary["frames"] == 13 and summary["episodes"] == 2 and summary["clipped_fraction"] == 0.0


def test_compressed_bag_with_stamped_fast_commands_is_cropped_and_time_averaged(tmp_path):
    frame_s = np.arange(0, 6.0, 1 / 30)  # 30 Hz camera, 64x48 PNG frames
    cmd_s = np.arange(0, 6.0, 0.05)  # 20 Hz smoothed command stream
    vel = np.column_stack([0.1 + 0.05 * cmd_s, np.zeros_like(cmd_s), -0.2 * np.ones_like(cmd_s)])
    vel[::7, 0] = 0.9  # some bursts above vx_max = 0.5: clipped
    images = [(round(t * NS), _compressed_msg(_png(_image(i, 48, 64)), round(t * NS))) for i, t in enumerate(frame_s)]
    commands = [(round(t * NS), _twist(v, stamped=True, t_ns=round(t * NS))) for t, v in zip(cmd_s, vel)]
    bag = _write_bag(tmp_path / "run2", images, commands, image_topic="/cam/compressed")
    params = _params(image_topic="/cam/compressed", match_tolerance=0.02)
    log = import_source(bag, params)

    ticks = np.arange(0, 5.51, 0.5)  # the last tick's period ends with the last command's 50 ms
    assert log.frames.shape == (len(ticks), SIZE, SIZE, 3) and len(ticks) == 12
    np.testing.assert_array_equal(log.frames, np.stack([_image(int(round(t * 30))) for t in ticks]))
    # each tick's velocity is the mean of the ten 20 Hz commands held over its period
    expected = vel[: 10 * len(ticks)].reshape(len(ticks), 10, 3).mean(axis=1)
    np.testing.assert_allclose(log.alignment.velocity, expected, atol=1e-9)
    assert log.source["command_type"] == "geometry_msgs/msg/TwistStamped"
    # clipped: counted on the recorded messages (every 7th over vx_max), not on the tick averages
    assert log.raw_clipped_fraction == pytest.approx(np.mean(vel[:, 0] > 0.5))
    write_imported_shard(tmp_path / "run2.zarr", log, params)
    shard = store.open_trajectory_shard(tmp_path / "run2.zarr")
    assert shard.attrs["clipped_fraction"] == pytest.approx(np.mean(vel[:, 0] > 0.5)) and np.mean(vel[:, 0] > 0.5) > 0.1
    assert shard.attrs["clipped_tick_fraction"] == 0.0  # 0.9 bursts average out below vx_max within a tick
    assert shard.attrs["source_image_size"] == [48, 64] and shard.attrs["source"]["image_sizes"] == [[48, 64]]
    assert shard.attrs["frames_unreadable"] == 0


def test_ros1_bag_imports_too(tmp_path):
    from rosbags.rosbag1 import Writer as Writer1

    ts1 = get_typestore(Stores.ROS1_NOETIC)
    header = ts1.types["std_msgs/msg/Header"](seq=0, stamp=ts1.types["builtin_interfaces/msg/Time"](sec=0, nanosec=0),
                                              frame_id="camera")
    vec = ts1.types["geometry_msgs/msg/Vector3"]
    with Writer1(tmp_path / "run.bag") as writer:
        images = writer.add_connection("/camera/image_raw", "sensor_msgs/msg/Image", typestore=ts1)
        commands = writer.add_connection("/cmd_vel", "geometry_msgs/msg/Twist", typestore=ts1)
        for i in range(60):  # 10 Hz frames, 0-5.9 s
            rgb = _image(i)
            msg = ts1.types["sensor_msgs/msg/Image"](header=header, height=SIZE, width=SIZE, encoding="rgb8",
                                                     is_bigendian=0, step=3 * SIZE, data=rgb.reshape(-1))
            writer.write(images, i * NS // 10, ts1.serialize_ros1(msg, images.msgtype))
        for i in range(12):  # 2 Hz commands
            twist = ts1.types["geometry_msgs/msg/Twist"](linear=vec(x=0.25, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=0.5))
            writer.write(commands, i * NS // 2, ts1.serialize_ros1(twist, commands.msgtype))
    log = import_source(tmp_path / "run.bag", _params())
    np.testing.assert_array_equal(log.frames, np.stack([_image(5 * k) for k in range(12)]))
    np.testing.assert_allclose(log.alignment.velocity, np.tile([0.25, 0.0, 0.5], (12, 1)))


def test_missing_topic_names_it_and_lists_the_bag_topics(tmp_path):
    bag = _write_bag(tmp_path / "bag", [(i * NS // 10, _raw_msg(_image(i), 0)) for i in range(40)],
                     [(i * NS // 2, _twist((0.1, 0, 0))) for i in range(8)])
    with pytest.raises(MissingTopicError, match=r"no topic '/camera/color'.*ingest.image_topic.*/camera/image_raw"):
        import_source(bag, _params(image_topic="/camera/color"))


def test_wrong_message_type_on_the_command_topic(tmp_path):
    bag = _write_bag(tmp_path / "bag", [(i * NS // 10, _raw_msg(_image(i), 0)) for i in range(40)],
                     [(i * NS // 10, _raw_msg(_image(i), 0)) for i in range(40)], command_topic="/cmd_vel")
    with pytest.raises(MissingTopicError, match=r"'/cmd_vel'.*sensor_msgs/msg/Image, expected geometry_msgs/msg/Twist"):
        import_source(bag, _params())


def test_misaligned_topics_have_no_overlap_in_time(tmp_path):
    bag = _write_bag(tmp_path / "bag", [(i * NS // 10, _raw_msg(_image(i), 0)) for i in range(50)],  # 0-5 s
                     [(100 * NS + i * NS // 2, _twist((0.1, 0, 0))) for i in range(10)])  # 100-105 s
    with pytest.raises(NoOverlapError, match="no overlap in time"):
        import_source(bag, _params())


def test_frames_never_near_a_tick_are_reported(tmp_path):
    # a 1 Hz camera against 2 Hz ticks: every other tick has no frame within tolerance
    bag = _write_bag(tmp_path / "bag", [(i * NS, _raw_msg(_image(i), 0)) for i in range(12)],
                     [(i * NS // 2, _twist((0.1, 0, 0))) for i in range(24)])
    with pytest.raises(NoOverlapError, match=r"no 4 consecutive policy ticks.*48% of 23 ticks lack a frame"):
        import_source(bag, _params())


def test_empty_bag_and_empty_topic(tmp_path):
    empty = _write_bag(tmp_path / "empty", [], [])
    with pytest.raises(EmptySourceError, match="holds no messages"):
        import_source(empty, _params())
    no_frames = tmp_path / "noframes"
    with Writer(no_frames, version=9) as writer:
        writer.add_connection("/camera/image_raw", "sensor_msgs/msg/Image", typestore=TS)
        conn = writer.add_connection("/cmd_vel", "geometry_msgs/msg/Twist", typestore=TS)
        writer.write(conn, 0, TS.serialize_cdr(_twist((0.1, 0, 0)), conn.msgtype))
    with pytest.raises(EmptySourceError, match="topic '/camera/image_raw' has no messages"):
        import_source(no_frames, _params())


def test_unreadable_compressed_frame_stops_naming_topic_and_time_or_is_skipped_and_counted(tmp_path):
    images = [(i * NS // 10, _compressed_msg(_png(_image(i)), 0)) for i in range(60)]
    images[20] = (2 * NS, _compressed_msg(b"not a png at all", 0))  # the frame of the tick at 2.0 s
    bag = _write_bag(tmp_path / "bag", images, [(i * NS // 2, _twist((0.1, 0, 0))) for i in range(12)],
                     image_topic="/cam")
    with pytest.raises(UnreadableImageError, match=r"topic '/cam' message at 2000000000 ns: not a decodable .*"
                                                   r"\(ingest.bad_frames: skip imports without it\)$"):
        import_source(bag, _params(image_topic="/cam", bad_frames="stop"))
    log = import_source(bag, _params(image_topic="/cam"))  # skip: the default
    assert log.frames_unreadable == 1 and np.asarray(log.alignment.episode_ends).tolist() == [4, 11]
    assert 2 * NS not in log.alignment.tick_ns.tolist()  # the tick at 2.0 s ends the first episode
    np.testing.assert_array_equal(log.frames, np.stack([_image(i) for i in range(0, 60, 5) if i != 20]))
    assert log.warnings[0].startswith("skipped 1 unreadable frame(s), their ticks end episodes")
    assert "message at 2000000000 ns" in log.warnings[0]


def test_a_bag_without_metadata_says_to_reindex(tmp_path):
    bag = _write_bag(tmp_path / "crashed", [(0, _raw_msg(_image(0), 0))], [(0, _twist((0.1, 0, 0)))])
    (bag / "metadata.yaml").unlink()  # a recording killed before it closed
    with pytest.raises(IngestError) as info:
        import_source(bag, _params())
    assert str(info.value) == (f"{bag}: a ROS 2 bag without metadata.yaml (crashed.db3); run "
                               f"`ros2 bag reindex {bag}` to write it, then import again")


def test_not_a_bag_nor_a_folder(tmp_path):
    (tmp_path / "stuff").mkdir()
    with pytest.raises(IngestError, match="neither a ROS bag"):
        import_source(tmp_path / "stuff", _params())
    with pytest.raises(IngestError, match="not found"):
        import_source(tmp_path / "nothing", _params())


# ---------------------------------------------------------------- folders
def _write_folder(root: Path, frame_s, cmd_s, vel, time_column="t") -> Path:
    (root / "frames").mkdir(parents=True)
    for i, t in enumerate(frame_s):
        suffix = ".png" if i % 2 else ".jpg"
        Image.fromarray(_image(i, 40, 40)).save(root / "frames" / f"{round(t * NS)}{suffix}", quality=95)
    times = cmd_s if time_column == "t" else np.round(cmd_s * NS).astype(np.int64)
    lines = [f"{time_column},vx,vy,wz"] + [f"{t},{v[0]},{v[1]},{v[2]}" for t, v in zip(times, vel)]
    (root / "commands.csv").write_text("\n".join(lines) + "\n")
    return root


@pytest.mark.parametrize("time_column", ["t", "t_ns"])
def test_folder_round_trips_into_a_shard(tmp_path, time_column):
    frame_s = 1000.0 + np.arange(0, 5.0, 0.25)  # 4 Hz frames
    cmd_s = 1000.0 + np.arange(0, 5.0, 0.5)
    vel = _commands(cmd_s, np.random.default_rng(1))
    vel[3, 0] = -0.2  # reversing: clipped to standstill
    folder = _write_folder(tmp_path / "log", frame_s, cmd_s, vel, time_column)
    params = _params(fit="stretch")
    out = tmp_path / "log.zarr"
    summary = write_imported_shard(out, import_source(folder, params), params)
    shard = store.open_trajectory_shard(out)
    n = 10  # ticks 0..4.5 s
    np.testing.assert_array_equal(shard.episode_ends, [n])
    frames = shard.frames[...]
    assert frames.shape == (n, SIZE, SIZE, 3)
    colours = np.stack([_colour(2 * k) for k in range(n)]).astype(int)
    assert np.abs(frames.reshape(n, -1, 3).mean(axis=1) - colours).max() < 3  # JPEG frames: near, not exact
    np.testing.assert_allclose(shard.actions, velocity_to_action(*vel[:n].T, params.robot), atol=1e-6)
    assert shard.actions[3, 0] == -1.0 and summary["clipped_fraction"] == pytest.approx(1 / n)
    assert shard.attrs["source"]["kind"] == "folder" and shard.pose is None


def test_folder_with_bad_columns_or_values(tmp_path):
    folder = _write_folder(tmp_path / "log", np.arange(0, 5, 0.25), np.arange(0, 5, 0.5), np.zeros((10, 3)))
    (folder / "commands.csv").write_text("time,vx,vy,omega\n0,0,0,0\n")
    with pytest.raises(BadCommandsError, match=r"commands.csv: expected columns t \(seconds\) or t_ns, and vx, vy, wz"):
        import_source(folder, _params())
    (folder / "commands.csv").write_text("t,vx,vy,wz\n0,0,0,0\n0.5,fast,0,0\n")
    with pytest.raises(BadCommandsError, match="row 3 has a missing or non-numeric value"):
        import_source(folder, _params())


def test_folder_with_unreadable_frame_names_the_file(tmp_path):
    folder = _write_folder(tmp_path / "log", np.arange(0, 5, 0.25), np.arange(0, 5, 0.5), np.zeros((10, 3)))
    broken = sorted((folder / "frames").iterdir(), key=lambda p: int(p.stem))[4]  # the frame of the tick at 1.0 s
    broken.write_bytes(b"\x00garbage")
    with pytest.raises(UnreadableImageError, match=rf"{broken.name}: not a decodable PNG/JPEG image"):
        import_source(folder, _params(bad_frames="stop"))
    log = import_source(folder, _params(min_episode_steps=2))
    assert log.frames_unreadable == 1 and np.asarray(log.alignment.episode_ends).tolist() == [2, 9]
    assert log.source["image_sizes"] == [[40, 40]]


def test_a_t_column_in_nanoseconds_is_named_in_one_line(tmp_path):
    cmd_s = 1000.0 + np.arange(0, 5, 0.5)
    folder = _write_folder(tmp_path / "log", 1000.0 + np.arange(0, 5, 0.25), cmd_s, np.zeros((10, 3)))
    rows = ["t,vx,vy,wz"] + [f"{round(t * NS)},0,0,0" for t in cmd_s]  # nanoseconds under the seconds' name
    (folder / "commands.csv").write_text("\n".join(rows) + "\n")
    with pytest.raises(BadCommandsError) as info:
        import_source(folder, _params())
    assert str(info.value) == (f"{folder / 'commands.csv'}: column t looks like nanoseconds (up to 1.004e+12, rows "
                               "5e+08 apart); name it t_ns (t is in seconds)")


# ---------------------------------------------------------------- alignment and frames
def test_tolerance_must_stay_below_half_a_period():
    t = np.arange(0, 10 * NS, NS // 10, dtype=np.int64)
    with pytest.raises(NoOverlapError, match=r"ingest.match_tolerance=0.3 s must be below half the policy period"):
        align_streams(t, t, np.zeros((len(t), 3)), rate_hz=2.0, tolerance_s=0.3, max_gap_s=1.0, min_steps=2,
                      frames_label="f", commands_label="c")


def test_short_runs_between_gaps_are_dropped():
    frames = np.arange(0, 20 * NS, NS // 10, dtype=np.int64)
    cmd_s = np.concatenate([np.arange(0, 1.01, 0.5), np.arange(5, 19.01, 0.5)])  # a 1 s run, then a long one
    a = align_streams(frames, np.round(cmd_s * NS).astype(np.int64), np.ones((len(cmd_s), 3)), rate_hz=2.0,
                      tolerance_s=0.05, max_gap_s=1.0, min_steps=4, frames_label="f", commands_label="c")
    np.testing.assert_array_equal(a.episode_ends, [29])  # ticks 5.0 .. 19.0 s
    assert a.tick_ns[0] == 5 * NS and a.ticks_stale_command == 7 and a.ticks_total == 39  # 1.5 .. 4.5 s stale; 0..1.0 s too short


def test_fit_frame_center_crop_keeps_the_middle():
    wide = np.zeros((40, 80, 3), dtype=np.uint8)
    wide[:, 20:60] = 255  # the central square is white, the sides black
    np.testing.assert_array_equal(fit_frame(wide, 20, 20, "center_crop"), np.full((20, 20, 3), 255, np.uint8))
    assert fit_frame(wide, 20, 20, "stretch")[:, 0].max() == 0


def test_raw_rows_with_padding_and_mono():
    data = np.arange(2 * 8, dtype=np.uint8)  # 2 rows of 3 mono pixels, padded to step 8
    img = raw_image_to_rgb(2, 3, "mono8", 8, data)
    np.testing.assert_array_equal(img[..., 0], [[0, 1, 2], [8, 9, 10]])
    assert img.shape == (2, 3, 3)
    with pytest.raises(UnreadableImageError, match="unsupported image encoding 'yuv422'"):
        raw_image_to_rgb(2, 3, "yuv422", 8, data)


# ---------------------------------------------------------------- the stage
def test_ingest_stage_writes_the_shard_and_fails_in_one_line_keeping_the_old_one(tmp_path, monkeypatch, capsys):
    from stages.ingest import main

    raw = tiny_params()
    raw["ingest"] = {"min_episode_steps": 4}
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(raw))
    _write_folder(tmp_path / "logs" / "kitchen", np.arange(0, 5, 0.25), np.arange(0, 5, 0.5), np.zeros((10, 3)))
    monkeypatch.chdir(tmp_path)
    main("logs/kitchen")
    captured = capsys.readouterr()
    assert "ingest kitchen: 10 frames in 1 episodes" in captured.out and "no odometry) -> data/traj" in captured.out
    warnings = [line for line in captured.err.splitlines() if line.startswith("warning:")]  # beside tqdm's bar
    assert warnings == ["warning: logs/kitchen/odometry.csv: not found (ingest.odometry_csv): imported without "
                        "odometry, so map mode (train.mode: map) cannot use this shard"]
    shard = tmp_path / "data" / "traj" / "kitchen.zarr"
    assert len(store.open_trajectory_shard(shard)) == 10

    (tmp_path / "logs" / "kitchen" / "commands.csv").write_text("t,vx\n0,0\n")
    with pytest.raises(SystemExit) as exit_info:
        main("logs/kitchen")
    err = capsys.readouterr().err
    assert exit_info.value.code == 1 and err.count("\n") == 1 and "expected columns t (seconds) or t_ns" in err
    assert len(store.open_trajectory_shard(shard)) == 10  # the earlier shard is untouched
    assert not (tmp_path / "data" / "traj" / "kitchen.zarr.tmp").exists()


def test_a_simulator_shard_exported_as_a_recorded_log_imports_back(tmp_path):
    """Simulator frames and executed commands written as a robot would log them (frames at the
    policy ticks, velocities at 20 Hz) come back as the same shard, minus the pose."""
    from minav_core.collect import explore
    from minav_core.sim.world import World

    params = _params()
    world = World.from_config(params.world)
    sim = explore(world, params.robot, params.camera, params.collect, seed=2, n_steps=30)
    (tmp_path / "log" / "frames").mkdir(parents=True)
    rows, start = ["t_ns,vx,vy,wz"], 0
    for e, end in enumerate(sim.episode_ends):  # each episode a separate recording, 30 s apart
        for i in range(start, end):
            t_ns = (30 * e + (i - start) // 2) * NS + (i - start) % 2 * NS // 2
            Image.fromarray(sim.frames[i]).save(tmp_path / "log" / "frames" / f"{t_ns}.png")
            v = np.column_stack(action_to_velocity(sim.actions[i][None], params.robot))[0]
            rows += [f"{t_ns + k * NS // 20},{v[0]},{v[1]},{v[2]}" for k in range(10)]
        start = end
    (tmp_path / "log" / "commands.csv").write_text("\n".join(rows) + "\n")
    log = import_source(tmp_path / "log", params)
    np.testing.assert_array_equal(log.alignment.episode_ends, sim.episode_ends)
    np.testing.assert_array_equal(log.frames, sim.frames)
    actions = velocity_to_action(*log.alignment.velocity.T, params.robot)
    np.testing.assert_allclose(actions, sim.actions, atol=1e-5)
