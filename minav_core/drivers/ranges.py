"""Obstacle points for the collision guard from a LaserScan or a PointCloud2, in the robot's body frame.

Either message becomes `RangePoints`: each return's bearing from the robot's heading and its
distance from the body centre (the sensor sits x_offset ahead of the centre, its zero angle at
yaw_deg from the heading), and the span of bearings the sensor sees (a LaserScan's angle range;
a point cloud: all around). The guard asks for the nearest point in a fan around the direction
of the commanded motion; a fan reaching where the sensor does not look reads as blocked (0 m),
so a front-only scanner never lets the robot move sideways blind. Plain numpy on message objects
(rclpy's or rosbags').
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

TAU = 2 * math.pi


def _wrap(angle):
    return (np.asarray(angle, dtype=np.float64) + math.pi) % TAU - math.pi


@dataclass(frozen=True)
class RangePoints:
    bearing: np.ndarray  # float [n] rad from the heading, in (-pi, pi]
    distance: np.ndarray  # float [n] metres from the body centre
    seen: tuple[float, float] | None = None  # (first bearing, width) the sensor covers, rad; None: all around

    def covers(self, direction: float, fov_deg: float) -> bool:
        """Whether the fan of fov_deg around `direction` (rad from the heading) lies where the sensor looks."""
        if self.seen is None:
            return True
        first, width = self.seen
        start = float((direction - math.radians(fov_deg) / 2 - first) % TAU)
        return start + math.radians(fov_deg) <= width + 1e-6

    def nearest(self, direction: float, fov_deg: float) -> float:
        """Distance to the nearest point within +-fov/2 of `direction` (inf if clear; 0 if the sensor
        does not see the whole fan)."""
        if not self.covers(direction, fov_deg):
            return 0.0
        inside = np.abs(_wrap(self.bearing - direction)) <= math.radians(fov_deg) / 2
        return float(self.distance[inside].min()) if inside.any() else math.inf

    def nearest_any(self) -> float:
        """Distance to the nearest point in any direction (inf if none)."""
        return float(self.distance.min()) if self.distance.size else math.inf


def body_points(x, y, yaw_deg: float = 0.0, x_offset: float = 0.0, seen=None) -> RangePoints:
    """Sensor-frame points (x, y in metres) -> `RangePoints` in the body frame."""
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    bx, by = x_offset + c * x - s * y, s * x + c * y
    return RangePoints(np.arctan2(by, bx), np.hypot(bx, by), seen)


def laserscan_points(msg, yaw_deg: float = 0.0, x_offset: float = 0.0) -> RangePoints:
    """sensor_msgs/LaserScan -> its valid returns (NaN and readings outside [range_min, range_max]
    dropped; +inf means no return) and the bearings it sweeps."""
    r = np.asarray(msg.ranges, dtype=np.float64)
    theta = msg.angle_min + msg.angle_increment * np.arange(r.size)
    valid = np.isfinite(r) & (r >= msg.range_min) & (r <= msg.range_max)
    width = abs(msg.angle_increment) * r.size  # each beam stands for one increment of the sweep
    first = math.radians(yaw_deg) + (msg.angle_min if msg.angle_increment >= 0 else float(theta[-1]))
    seen = None if width >= TAU - 1e-6 else (first - abs(msg.angle_increment) / 2, width)
    return body_points(r[valid] * np.cos(theta[valid]), r[valid] * np.sin(theta[valid]), yaw_deg, x_offset, seen)


# sensor_msgs/PointField datatypes -> numpy
_FIELD_TYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}


def pointcloud2_xyz(msg) -> np.ndarray:
    """sensor_msgs/PointCloud2 -> float [n, 3] x, y, z of its finite points."""
    fields = {f.name: f for f in msg.fields}
    missing = [k for k in "xyz" if k not in fields]
    if missing:
        raise ValueError(f"PointCloud2 without field(s) {', '.join(missing)} (fields: {', '.join(fields)})")
    order = ">" if msg.is_bigendian else "<"
    dtype = np.dtype({"names": list("xyz"), "itemsize": int(msg.point_step),
                      "formats": [order + _FIELD_TYPES[int(fields[k].datatype)] for k in "xyz"],
                      "offsets": [int(fields[k].offset) for k in "xyz"]})
    n = int(msg.width) * int(msg.height)
    data = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    if data.size < n * int(msg.point_step):
        raise ValueError(f"PointCloud2 of {n} points x {msg.point_step} bytes holds {data.size} bytes")
    rows = np.ndarray((n,), dtype=dtype, buffer=data[:n * int(msg.point_step)].tobytes())
    xyz = np.column_stack([rows[k].astype(np.float64) for k in "xyz"])
    return xyz[np.isfinite(xyz).all(axis=1)]


def pointcloud2_points(msg, yaw_deg: float = 0.0, x_offset: float = 0.0, z_min: float = -0.1, z_max: float = 0.5,
                       range_min: float = 0.0) -> RangePoints:
    """sensor_msgs/PointCloud2 -> the points at body height (z_min <= z <= z_max in the sensor frame:
    floor and ceiling dropped) farther than range_min from the sensor (closer: the robot itself)."""
    xyz = pointcloud2_xyz(msg)
    keep = (xyz[:, 2] >= z_min) & (xyz[:, 2] <= z_max) & (np.hypot(xyz[:, 0], xyz[:, 1]) >= range_min)
    return body_points(xyz[keep, 0], xyz[keep, 1], yaw_deg, x_offset)
