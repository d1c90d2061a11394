"""Import a ROS bag (ROS 2 directory or ROS 1 .bag) through the pure-Python `rosbags` reader.

One image topic (sensor_msgs/Image or sensor_msgs/CompressedImage), one command topic
(geometry_msgs/Twist or TwistStamped) and the robot's odometry (nav_msgs/Odometry on
`ingest.odometry_topic`, or where the bag has none, the odometry_frame -> base_frame
transforms on /tf), all timed by the bag's receive timestamps. Pass 1 reads the commands,
the odometry and the frame timestamps; only the frames that land on a policy tick are
decoded in pass 2. A bag without odometry imports without it (map mode cannot use it).
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Iterator

import numpy as np

from minav_core.config import Params
from minav_core.importers.align import align_streams
from minav_core.importers.commands import twist_to_velocity
from minav_core.importers.errors import EmptySourceError, IngestError, MissingTopicError, UnreadableImageError
from minav_core.importers.images import image_message_to_rgb
from minav_core.importers.odometry import OdometryTrack, odometry_message_pose, transform_pose
from minav_core.importers.shard import ImportedLog, decode_frames, imported_log

IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
COMMAND_TYPES = ("geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped")
ODOMETRY_TYPES = ("nav_msgs/msg/Odometry",)
TF_TOPIC, TF_TYPES = "/tf", ("tf2_msgs/msg/TFMessage", "tf/msg/tfMessage")


def is_bag(path: Path) -> bool:
    return (path.is_dir() and (path / "metadata.yaml").is_file()) or (path.is_file() and path.suffix == ".bag")


def check_not_unindexed(path: Path) -> None:
    """A directory of ROS 2 bag storage files (.db3, .mcap) without its metadata.yaml: one line saying
    how to restore it (a recording cut short by a crash or a kill leaves one)."""
    if path.is_dir() and not (path / "metadata.yaml").exists():
        storage = sorted(p.name for p in path.iterdir() if p.suffix in (".db3", ".mcap"))
        if storage:
            raise IngestError(f"{path}: a ROS 2 bag without metadata.yaml ({storage[0]}"
                              f"{f' and {len(storage) - 1} more' if len(storage) > 1 else ''}); "
                              f"run `ros2 bag reindex {path}` to write it, then import again")


@contextlib.contextmanager
def open_bag(path: Path) -> Iterator:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    try:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.LATEST))
        reader.open()
    except Exception as exc:  # rosbags raises its own reader errors, sqlite and yaml errors
        raise IngestError(f"{path}: not a readable ROS bag ({type(exc).__name__}: {exc})") from None
    try:
        yield reader
    finally:
        reader.close()


def _connections(reader, path: Path, topic: str, types: tuple[str, ...], key: str) -> list:
    conns = [c for c in reader.connections if c.topic == topic]
    if not conns:
        known = ", ".join(sorted({c.topic for c in reader.connections})) or "none"
        raise MissingTopicError(f"{path}: no topic '{topic}' ({key}); the bag has: {known}")
    wrong = sorted({c.msgtype for c in conns if c.msgtype not in types})
    if wrong:
        raise MissingTopicError(f"{path}: topic '{topic}' ({key}) carries {wrong[0]}, expected {' or '.join(types)}")
    return conns


def _read_commands(reader, conns, path: Path, topic: str) -> tuple[np.ndarray, np.ndarray]:
    times, vels = [], []
    for conn, t, raw in reader.messages(connections=conns):
        times.append(t)
        vels.append(twist_to_velocity(reader.deserialize(raw, conn.msgtype)))
    if not times:
        raise EmptySourceError(f"{path}: topic '{topic}' has no messages")
    return np.asarray(times, np.int64), np.asarray(vels, np.float64)


def _odometry_messages(reader, conns) -> tuple[list[int], list[tuple[float, float, float]]]:
    """Receive times and poses of the nav_msgs/Odometry messages on conns."""
    times, poses = [], []
    for conn, t, raw in reader.messages(connections=conns):
        times.append(t)
        poses.append(odometry_message_pose(reader.deserialize(raw, conn.msgtype)))
    return times, poses


def _tf_messages(reader, conns, parent: str, child: str) -> tuple[list[int], list[tuple[float, float, float]]]:
    """Receive times and poses of the parent -> child transforms on /tf (frame ids without a leading '/')."""
    times, poses = [], []
    for conn, t, raw in reader.messages(connections=conns):
        for tf in reader.deserialize(raw, conn.msgtype).transforms:
            if tf.header.frame_id.lstrip("/") == parent and tf.child_frame_id.lstrip("/") == child:
                times.append(t)
                poses.append(transform_pose(tf.transform))
    return times, poses


def _read_odometry(reader, path: Path, params: Params) -> OdometryTrack | None:
    """The odometry topic's poses, else the /tf fallback's, else None (the bag has neither)."""
    cfg = params.ingest
    if any(c.topic == cfg.odometry_topic for c in reader.connections):
        conns = _connections(reader, path, cfg.odometry_topic, ODOMETRY_TYPES, "ingest.odometry_topic")
        times, poses = _odometry_messages(reader, conns)
        source = f"topic '{cfg.odometry_topic}' ({conns[0].msgtype})"
        if times:
            return OdometryTrack.from_samples(times, poses, source)
    tf = [c for c in reader.connections if c.topic == TF_TOPIC and c.msgtype in TF_TYPES]
    times, poses = _tf_messages(reader, tf, cfg.odometry_frame, cfg.base_frame) if tf else ([], [])
    if times:
        return OdometryTrack.from_samples(times, poses, f"{TF_TOPIC} {cfg.odometry_frame} -> {cfg.base_frame}")
    return None


def _frame_times(reader, conns, path: Path, topic: str) -> np.ndarray:
    times = np.fromiter((t for _, t, _ in reader.messages(connections=conns)), dtype=np.int64)
    if times.size == 0:
        raise EmptySourceError(f"{path}: topic '{topic}' has no messages")
    return times


def _decoder(reader, conn, raw):
    """-> a function decoding one image message to RGB (UnreadableImageError if it cannot)."""
    def decode():
        try:
            return image_message_to_rgb(reader.deserialize(raw, conn.msgtype))
        except UnreadableImageError:
            raise
        except Exception as exc:  # a message that does not deserialize
            raise UnreadableImageError(f"undecodable ({exc})") from None
    return decode


def _images(reader, conns, wanted: np.ndarray, path: Path, topic: str):
    """(where, decode) of the messages at the sorted indices `wanted`, in read order."""
    row = 0
    for i, (conn, t, raw) in enumerate(reader.messages(connections=conns)):
        if row == len(wanted):
            break
        if i == wanted[row]:
            yield f"{path}: topic '{topic}' message at {t} ns", _decoder(reader, conn, raw)
            row += 1


def import_rosbag(path: str | Path, params: Params) -> ImportedLog:
    path = Path(path)
    cfg = params.ingest
    with open_bag(path) as reader:
        if reader.message_count == 0:
            raise EmptySourceError(f"{path}: the bag holds no messages")
        img_conns = _connections(reader, path, cfg.image_topic, IMAGE_TYPES, "ingest.image_topic")
        cmd_conns = _connections(reader, path, cfg.command_topic, COMMAND_TYPES, "ingest.command_topic")
        cmd_ns, cmd_vel = _read_commands(reader, cmd_conns, path, cfg.command_topic)
        odometry = _read_odometry(reader, path, params)
        frame_ns = _frame_times(reader, img_conns, path, cfg.image_topic)
        alignment = align_streams(
            frame_ns, cmd_ns, cmd_vel, rate_hz=params.robot.control_hz, tolerance_s=cfg.match_tolerance,
            max_gap_s=cfg.max_gap, min_steps=cfg.min_episode_steps,
            frames_label=f"{path}: topic '{cfg.image_topic}'", commands_label=f"topic '{cfg.command_topic}'",
            odometry=odometry)
        frames = decode_frames(_images(reader, img_conns, alignment.frame_index, path, cfg.image_topic),
                               len(alignment.frame_index), params, f"decode {cfg.image_topic}")
        source = {"kind": "rosbag", "path": str(path), "image_topic": cfg.image_topic,
                  "image_type": img_conns[0].msgtype, "command_topic": cfg.command_topic,
                  "command_type": cmd_conns[0].msgtype, "time": "bag receive timestamps"}
    where = (f"{path}: no messages on '{cfg.odometry_topic}' (ingest.odometry_topic) nor {cfg.odometry_frame} -> "
             f"{cfg.base_frame} transforms on {TF_TOPIC}")
    return imported_log(frames, alignment, source, odometry, params, where, cmd_vel)
