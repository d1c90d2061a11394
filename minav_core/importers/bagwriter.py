"""Write a simulated exploration as the ROS 2 bag a real robot would record (rosbags, no ROS).

The recording a camera driver, a base and its wheel odometry make, so the import path can be
checked against the simulator's own shard: camera frames as `sensor_msgs/CompressedImage` JPEG
at the policy ticks, the executed command as `geometry_msgs/Twist` on /cmd_vel every smoothing
tick (smooth_hz), and `nav_msgs/Odometry` on /odom at every tick, its pose the odometer's readings
(`Exploration.odometry`, from minav_core/sim/odometer.py) chained from the origin. Each episode is
followed by `gap_s` of command silence (the robot standing: odometry held), so the importer cuts
the episodes where the simulator did and finds the odometry unbroken across them.
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np
from PIL import Image

from minav_core.config import Params
from minav_core.control import action_to_velocity

NS = 1_000_000_000


def chained_poses(odometry: np.ndarray) -> np.ndarray:
    """Odometry rows [N, 3] (row t: frame t to t + 1, in frame t's axes) -> poses [N + 1, 3] from the origin."""
    pose = np.zeros((len(odometry) + 1, 3))
    for t, (dx, dy, dyaw) in enumerate(np.asarray(odometry, np.float64)):
        x, y, yaw = pose[t]
        c, s = math.cos(yaw), math.sin(yaw)
        pose[t + 1] = (x + c * dx - s * dy, y + s * dx + c * dy, math.atan2(math.sin(yaw + dyaw), math.cos(yaw + dyaw)))
    return pose


def jpeg(rgb: np.ndarray, quality: int) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, format="JPEG", quality=quality)
    return buf.getvalue()


def write_exploration_bag(path: str | Path, data, params: Params, *, start_ns: int = 1_700_000_000 * NS,
                          gap_s: float = 2.0, quality: int = 90) -> Path:
    """`data`: an `Exploration` with frames and odometry -> a ROS 2 bag at `path` (image topic
    params.ingest.image_topic, commands ingest.command_topic, odometry ingest.odometry_topic)."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    r, cfg = params.robot, params.ingest
    period = round(NS / r.control_hz)
    gap = round(gap_s * r.control_hz) * period  # whole periods: the ticks stay on one grid
    ticks = round(r.smooth_hz / r.control_hz)
    velocity = np.column_stack(action_to_velocity(data.actions, r))
    poses = chained_poses(data.odometry)
    ends = np.asarray(data.episode_ends, np.int64)
    times = start_ns + period * np.arange(len(velocity)) + gap * np.searchsorted(ends, np.arange(len(velocity)),
                                                                                   side="right")

    def header(t_ns: int, frame: str):
        return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=t_ns // NS, nanosec=t_ns % NS),
                                        frame_id=frame)

    def vec(x=0.0, y=0.0, z=0.0):
        return T["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=float(z))

    def odometry(t_ns: int, pose):
        p = T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=float(pose[0]), y=float(pose[1]), z=0.0),
            orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(pose[2] / 2), w=math.cos(pose[2] / 2)))
        twist = T["geometry_msgs/msg/Twist"](linear=vec(), angular=vec())
        return T["nav_msgs/msg/Odometry"](header=header(t_ns, "odom"), child_frame_id="base_link",
                                          pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=p, covariance=np.zeros(36)),
                                          twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist,
                                                                                           covariance=np.zeros(36)))

    path = Path(path)
    with Writer(path, version=9) as writer:
        image = writer.add_connection(cfg.image_topic, "sensor_msgs/msg/CompressedImage", typestore=ts)
        command = writer.add_connection(cfg.command_topic, "geometry_msgs/msg/Twist", typestore=ts)
        odom = writer.add_connection(cfg.odometry_topic, "nav_msgs/msg/Odometry", typestore=ts)
        messages = []  # (receive time, connection, message): written in time order, as a recorder does
        inner_ends = set(ends[:-1].tolist())
        for t, t_ns in enumerate(times.tolist()):
            messages.append((t_ns, image, T["sensor_msgs/msg/CompressedImage"](
                header=header(t_ns, "camera"), format="jpeg", data=np.frombuffer(jpeg(data.frames[t], quality), np.uint8))))
            v = velocity[t]
            twist = T["geometry_msgs/msg/Twist"](linear=vec(v[0], v[1]), angular=vec(z=v[2]))
            messages += [(t_ns + k * period // ticks, command, twist) for k in range(ticks)]
            standing = t + 1 in inner_ends  # the gap after an episode: held still
            held = range(t_ns, t_ns + period + (gap if standing else 0), period)
            messages += [(h, odom, odometry(h, poses[t] if h == t_ns else poses[t + 1])) for h in held]
        last = int(times[-1]) + period
        messages.append((last, odom, odometry(last, poses[-1])))  # where the last step ended
        for t_ns, conn, msg in sorted(messages, key=lambda m: m[0]):
            writer.write(conn, t_ns, ts.serialize_cdr(msg, conn.msgtype))
    return path
