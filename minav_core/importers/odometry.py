"""The robot's own odometry: poses from messages, interpolated at frame times, relative motions.

A recorded or live odometry source gives timestamped poses (x, y, yaw) in its odometry frame:
nav_msgs/Odometry messages, odom -> base_link transforms on /tf, or a CSV. A shard's odometry
row t is the motion from frame t to frame t + 1 in frame t's axes (`relative_motion`, the
map's `posegraph.relative_pose`, of the poses interpolated at the two frame times: position
linearly, yaw on the circle).
Message handling is plain Python on message objects (rclpy's or rosbags'), shared by the
importers and the live ROS 2 driver.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from minav_core.importers.align import NS


def quaternion_yaw(q) -> float:
    """Rotation about z of a geometry_msgs/Quaternion (x, y, z, w)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def odometry_message_pose(msg) -> tuple[float, float, float]:
    """nav_msgs/Odometry -> its pose (x, y, yaw) in the odometry frame."""
    pose = msg.pose.pose
    return float(pose.position.x), float(pose.position.y), quaternion_yaw(pose.orientation)


def transform_pose(transform) -> tuple[float, float, float]:
    """geometry_msgs/Transform -> (x, y, yaw) of the child frame in the parent frame."""
    return float(transform.translation.x), float(transform.translation.y), quaternion_yaw(transform.rotation)


def relative_motion(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Poses b [..., 3] in the axes of poses a [..., 3]: posegraph.relative_pose in numpy (the
    importers and drivers neither load torch for it nor depend on the map's module)."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    dx, dy = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    dyaw = b[..., 2] - a[..., 2]
    return np.stack([c * dx + s * dy, -s * dx + c * dy, np.arctan2(np.sin(dyaw), np.cos(dyaw))], -1)


@dataclass
class OdometryTrack:
    t_ns: np.ndarray  # int64 [K] strictly increasing sample times (the frames' clock)
    pose: np.ndarray  # float64 [K, 3] (x, y, yaw) in the odometry frame
    source: str  # where it came from: a topic, the tf frames or a file (the shard's attrs)

    @classmethod
    def from_samples(cls, t_ns, pose, source: str) -> "OdometryTrack":
        """Samples in any order -> a track sorted by time (of repeated times, the last sample)."""
        t = np.asarray(t_ns, np.int64)
        p = np.asarray(pose, np.float64).reshape(-1, 3)
        order = np.argsort(t, kind="stable")
        t, p = t[order], p[order]
        last = np.append(t[1:] != t[:-1], True)
        return cls(t[last], p[last], source)

    def at(self, query_ns: np.ndarray) -> np.ndarray:
        """Poses [len(query), 3] interpolated at the query times (held at the track's ends)."""
        s = (np.asarray(query_ns, np.int64) - self.t_ns[0]) / NS
        ts = (self.t_ns - self.t_ns[0]) / NS
        yaw = np.interp(s, ts, np.unwrap(self.pose[:, 2]))  # the shorter way round between samples
        return np.column_stack([np.interp(s, ts, self.pose[:, 0]), np.interp(s, ts, self.pose[:, 1]),
                                np.arctan2(np.sin(yaw), np.cos(yaw))])

    def spans(self, a_ns: np.ndarray, b_ns: np.ndarray, max_gap_s: float) -> np.ndarray:
        """bool [len(a)]: samples enclose each [a, b] (a <= b) with no silence over max_gap_s between them."""
        a, b = np.asarray(a_ns, np.int64), np.asarray(b_ns, np.int64)
        silent = np.concatenate([[0], np.cumsum(np.diff(self.t_ns) > max_gap_s * NS)])
        before = np.searchsorted(self.t_ns, a, side="right") - 1  # the last sample at or before a
        after = np.searchsorted(self.t_ns, b, side="left")  # the first at or after b
        inside = (before >= 0) & (after < len(self.t_ns))
        return inside & (silent[np.clip(after, 0, len(silent) - 1)] == silent[np.clip(before, 0, None)])


def frame_odometry(track: OdometryTrack, frame_ns: np.ndarray, tick_ns: np.ndarray, episode_ends: np.ndarray,
                   period_s: float, max_gap_s: float) -> tuple[np.ndarray, bool]:
    """-> (float32 [N, 3] row t: the motion from frame t to frame t + 1, continuous).

    continuous: the track runs unbroken across every episode end (one drive: the rows there
    bridge to the next episode's first frame). Otherwise each episode's last row, like the
    shard's last, is the motion to the tick after it (tick_ns + period) where the track covers
    it, else zeros."""
    ends = np.asarray(episode_ends, np.int64)
    last = ends - 1
    continuous = bool(track.spans(frame_ns[last[:-1]], frame_ns[ends[:-1]], max_gap_s).all())
    open_ends = last[-1:] if continuous else last  # rows with no next frame to move to
    target = np.append(frame_ns[1:], 0)
    target[open_ends] = tick_ns[open_ends] + round(period_s * NS)
    rows = relative_motion(track.at(frame_ns), track.at(target))
    rows[open_ends[~track.spans(frame_ns[open_ends], target[open_ends], max_gap_s)]] = 0.0
    return rows.astype(np.float32), continuous


def no_odometry_warning(where: str) -> str:
    """The one line an import without odometry prints."""
    return f"{where}: imported without odometry, so map mode (train.mode: map) cannot use this shard"
