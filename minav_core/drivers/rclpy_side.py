"""The rclpy side of the ROS 2 driver, on the standard library alone: the node, and the bridge.

`Ros2Node` is the ROS 2 wiring of both ways to drive: the image, guard and odometry subscriptions
(callbacks get rclpy's message objects) and the Twist or TwistStamped publisher, spun in a thread.
In-process (`ros2.python: null`) the driver's `Ros2Io` takes the callbacks. With `ros2.python`
set, minav runs this file under that interpreter (ROS 2 Humble's 3.10, Jazzy's 3.12) as the
bridge: it keeps each topic's newest message and answers minav's requests over stdin/stdout.

Wire format, both directions: a frame is struct '>II' (header length, payload length), a JSON
header, the payload bytes. The bridge opens with {op: hello, version}; minav sends {op: open,
version, ros2: Ros2Config fields, hold_s}; then requests {op: latest, role: image|guard|odometry,
since: seq} (-> message with its fields, payload and age in seconds, or same/none), {op: command,
vx, vy, wz}, {op: close}; each reply echoes its request's id. Any failure is {op: error, error:
one line}. The bridge stops the robot
when stdin closes (minav died), on close, and when a non-zero command is older than hold_s.
Python 3.8 syntax: this file runs in the robot's system Python.
"""

from __future__ import annotations

import functools
import json
import os
import select
import struct
import sys
import threading
import time
import types
from array import array

PROTOCOL = 1
_FRAME = struct.Struct(">II")


# ---------------------------------------------------------------- the node (rclpy imported here only)
def fill_twist(msg, vx: float, vy: float, wz: float):
    """Write a robot-frame velocity into a geometry_msgs/Twist (all other components zero); -> msg."""
    msg.linear.x, msg.linear.y, msg.linear.z = float(vx), float(vy), 0.0
    msg.angular.x, msg.angular.y, msg.angular.z = 0.0, 0.0, float(wz)
    return msg


def fill_twist_stamped(msg, vx: float, vy: float, wz: float, stamp, frame_id: str):
    """The same into a geometry_msgs/TwistStamped with its header (stamp: a builtin_interfaces/Time); -> msg."""
    msg.header.stamp, msg.header.frame_id = stamp, frame_id
    fill_twist(msg.twist, vx, vy, wz)
    return msg


class Ros2Node:
    """An rclpy node with the image, guard (and odometry) subscriptions and the velocity publisher,
    spinning in a thread. `cfg` has Ros2Config's attributes; ImportError where rclpy is missing."""

    def __init__(self, cfg, on_image, on_scan, on_odometry):
        import rclpy
        from geometry_msgs.msg import Twist, TwistStamped
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import CompressedImage, Image, LaserScan, PointCloud2
        if cfg.odometry_topic:
            from nav_msgs.msg import Odometry
        if not rclpy.ok():
            rclpy.init()
        self._rclpy = rclpy
        self.node = rclpy.create_node(cfg.node_name)
        if cfg.command_type == "twist_stamped":
            publisher = self.node.create_publisher(TwistStamped, cfg.command_topic, 10)
            clock = self.node.get_clock()
            self.publish = lambda vx, vy, wz: publisher.publish(
                fill_twist_stamped(TwistStamped(), vx, vy, wz, clock.now().to_msg(), cfg.command_frame_id))
        else:
            publisher = self.node.create_publisher(Twist, cfg.command_topic, 10)
            self.publish = lambda vx, vy, wz: publisher.publish(fill_twist(Twist(), vx, vy, wz))
        image_type = Image if cfg.image_type == "raw" else CompressedImage
        self.node.create_subscription(image_type, cfg.image_topic, on_image, qos_profile_sensor_data)
        if cfg.guard_type != "none":
            guard_type = PointCloud2 if cfg.guard_type == "pointcloud2" else LaserScan
            self.node.create_subscription(guard_type, cfg.scan_topic, on_scan, qos_profile_sensor_data)
        if cfg.odometry_topic:
            self.node.create_subscription(Odometry, cfg.odometry_topic, on_odometry, qos_profile_sensor_data)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self.executor.spin, name="minav-ros2", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self.publish(0.0, 0.0, 0.0)
        self.executor.shutdown()
        self.node.destroy_node()
        if self._rclpy.ok():
            self._rclpy.shutdown()


# ---------------------------------------------------------------- wire format
def write_frame(write, header: dict, payload: bytes = b"") -> None:
    data = json.dumps(header).encode()
    write(_FRAME.pack(len(data), len(payload)) + data + payload)


def read_frame(read):
    """-> (header, payload), or None at end of stream (`read(n)`: up to n bytes, b'' at the end)."""
    head = _read_exact(read, _FRAME.size)
    if head is None:
        return None
    n_header, n_payload = _FRAME.unpack(head)
    if n_header > 1 << 20:  # no header is that long: the stream is not this protocol (stray output?)
        raise ValueError(f"not a bridge frame (it starts {head!r})")
    data = _read_exact(read, n_header + n_payload)
    if data is None:
        return None
    return json.loads(data[:n_header].decode()), data[n_header:]


def _read_exact(read, n: int):
    chunks, left = [], n
    while left:
        chunk = read(left)
        if not chunk:
            return None
        chunks.append(chunk)
        left -= len(chunk)
    return b"".join(chunks)


def pack_message(kind: str, msg):
    """An rclpy message of `kind` (Image, CompressedImage, LaserScan, PointCloud2, Odometry) -> (fields, payload)."""
    if kind == "Image":
        return {k: getattr(msg, k) for k in ("height", "width", "encoding", "step")}, bytes(msg.data)
    if kind == "CompressedImage":
        return {"format": msg.format}, bytes(msg.data)
    if kind == "LaserScan":
        fields = {k: float(getattr(msg, k)) for k in ("angle_min", "angle_increment", "range_min", "range_max")}
        return fields, array("f", msg.ranges).tobytes()
    if kind == "PointCloud2":
        points = [{k: getattr(f, k) for k in ("name", "offset", "datatype", "count")} for f in msg.fields]
        fields = {"fields": points, **{k: getattr(msg, k) for k in ("is_bigendian", "point_step", "width", "height")}}
        return fields, bytes(msg.data)
    pose = msg.pose.pose
    return {"position": [pose.position.x, pose.position.y, pose.position.z],
            "orientation": [getattr(pose.orientation, k) for k in "xyzw"]}, b""


def unpack_message(kind: str, fields: dict, payload: bytes):
    """(fields, payload) -> a message object with the fields minav's message handling reads."""
    ns = types.SimpleNamespace
    if kind in ("Image", "CompressedImage", "PointCloud2"):
        if kind == "PointCloud2":
            fields = {**fields, "fields": [ns(**f) for f in fields["fields"]]}
        return ns(**fields, data=payload)
    if kind == "LaserScan":
        ranges = array("f")
        ranges.frombytes(payload)
        return ns(**fields, ranges=ranges)
    position, orientation = (ns(**dict(zip(axes, fields[k]))) for k, axes in (("position", "xyz"), ("orientation", "xyzw")))
    return ns(pose=ns(pose=ns(position=position, orientation=orientation)))


# ---------------------------------------------------------------- the bridge process
class _Latest:
    """Each role's newest message (seq, arrival on the monotonic clock, type name, message)."""

    def __init__(self):
        self.lock, self.entries, self.seq = threading.Lock(), {}, 0

    def callback(self, role: str):
        def store(msg):
            with self.lock:
                self.seq += 1
                self.entries[role] = (self.seq, time.monotonic(), type(msg).__name__, msg)
        return store

    def reply(self, role: str, since):
        with self.lock:
            entry = self.entries.get(role)
        if entry is None:
            return {"op": "none"}, b""
        seq, arrived, kind, msg = entry
        age = time.monotonic() - arrived
        if seq == since:
            return {"op": "same", "seq": seq, "age": age}, b""
        fields, payload = pack_message(kind, msg)
        return {"op": "message", "seq": seq, "age": age, "type": kind, "fields": fields}, payload


def serve(fd_in: int, write) -> int:
    """Answer minav's requests on fd_in until close or end of input; the robot stands still after."""
    read = functools.partial(os.read, fd_in)
    write_frame(write, {"op": "hello", "version": PROTOCOL, "python": sys.version.split()[0]})
    request = read_frame(read)
    if request is None:
        return 0
    header = request[0]
    if header.get("op") != "open" or header.get("version") != PROTOCOL:
        write_frame(write, {"op": "error", "error": f"the bridge speaks protocol {PROTOCOL}, minav sent "
                                                    f"{header.get('op')} of protocol {header.get('version')}"})
        return 1
    latest = _Latest()
    try:
        node = Ros2Node(types.SimpleNamespace(**header["ros2"]), latest.callback("image"), latest.callback("guard"),
                        latest.callback("odometry"))
    except ImportError as exc:
        write_frame(write, {"op": "error", "error": f"{sys.executable} cannot import rclpy ({exc}): source the "
                                                    "ROS 2 setup (e.g. /opt/ros/jazzy/setup.bash) before minav"})
        return 1
    except Exception as exc:  # rclpy's own start-up failures
        write_frame(write, {"op": "error", "error": f"rclpy under {sys.executable}: {type(exc).__name__}: {exc}"})
        return 1
    hold = float(header["hold_s"])
    moving_since = None  # when the last non-zero command was published
    closed = False
    try:
        write_frame(write, {"op": "ready"})
        while not closed:
            timeout = None if moving_since is None else max(0.0, moving_since + hold - time.monotonic())
            if not select.select([fd_in], [], [], timeout)[0]:
                node.publish(0.0, 0.0, 0.0)  # no newer command within hold_s: never run one longer
                moving_since = None
                continue
            request = read_frame(read)
            if request is None:  # minav is gone
                break
            header, closed = request[0], request[0].get("op") == "close"
            echo = {"id": header.get("id")}  # minav matches replies to requests by it
            try:
                if header["op"] == "latest":
                    reply, payload = latest.reply(header["role"], header.get("since"))
                    write_frame(write, {**reply, **echo}, payload)
                elif header["op"] == "command":
                    v = (float(header["vx"]), float(header["vy"]), float(header["wz"]))
                    node.publish(*v)
                    moving_since = time.monotonic() if any(v) else None
                    write_frame(write, {"op": "ok", **echo})
                elif not closed:
                    raise ValueError(f"unknown request {header['op']!r}")
            except Exception as exc:  # one line back to minav; the bridge serves on
                write_frame(write, {"op": "error", "error": f"{type(exc).__name__}: {exc}", **echo})
    finally:
        node.close()  # publishes standstill
    if closed:
        write_frame(write, {"op": "closed", **echo})
    return 0


def main() -> int:
    del sys.path[0]  # this file's folder: its neighbours' names must not shadow ROS 2 modules
    out = os.dup(1)
    os.dup2(2, 1)  # anything printed goes to stderr; stdout carries the protocol only

    def write(data: bytes) -> None:
        while data:
            data = data[os.write(out, data):]
    return serve(0, write)


if __name__ == "__main__":
    sys.exit(main())
