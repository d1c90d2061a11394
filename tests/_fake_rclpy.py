"""A stand-in for a sourced ROS 2 (rclpy and the message packages) that `Ros2Connection` imports.

`install(monkeypatch, latched)` puts the modules in sys.modules and returns the `Bus` that
records what the node subscribed to and published. Topics in `latched` ({topic: message},
rosbags message objects) deliver their message the moment a node subscribes, as a latched
topic does; nothing else ever arrives. The spin thread returns at once.

In another process (the ROS 2 bridge, tests/fake_ros/sitecustomize.py) `install_from_env`
does the same from a JSON file: latched messages as `rclpy_message` specs, built as rclpy
builds them (array.array fields), and every record appended to a JSON-lines log. Standard
library only: it runs under the Pythons ROS 2 ships for.
"""

from __future__ import annotations

import base64
import json
import math
import os
import signal
import sys
import types
from array import array
from dataclasses import dataclass, field


@dataclass
class Bus:
    latched: dict = field(default_factory=dict)  # topic -> the message a new subscriber receives
    subscribed: dict = field(default_factory=dict)  # topic -> message type name
    published: list = field(default_factory=list)  # (topic, vx, vy, wz) of every Twist or TwistStamped published
    headers: list = field(default_factory=list)  # (stamp, frame_id) of every TwistStamped published
    publisher_types: dict = field(default_factory=dict)  # topic -> message type name
    events: list = field(default_factory=list)  # ("shutdown",) when rclpy shuts down
    log: str | None = None  # a JSON-lines file each record also goes to (another process's bus)
    crash_after: int | None = None  # publishes after which the process dies of SIGSEGV, as a broken rclpy might

    def note(self, name: str, *item) -> None:
        """Record `item` in list `name` (published, headers) or dict `name` (subscribed, publisher_types)."""
        record = getattr(self, name)
        if isinstance(record, dict):
            record[item[0]] = item[1]
        else:
            record.append(item)
        if self.log:
            with open(self.log, "a") as out:
                out.write(json.dumps({name: item}) + "\n")
        if name == "published" and self.crash_after is not None and len(self.published) > self.crash_after:
            os.kill(os.getpid(), signal.SIGSEGV)


class _Vector:
    x = y = z = 0.0


class Twist:
    def __init__(self):
        self.linear, self.angular = _Vector(), _Vector()


class TwistStamped:
    def __init__(self):
        self.header, self.twist = type("Header", (), {"stamp": None, "frame_id": ""})(), Twist()


class _Clock:
    """A node's clock: now().to_msg() is a builtin_interfaces/Time stand-in counting up."""

    def __init__(self):
        self.calls = 0

    def now(self):
        self.calls += 1
        return types.SimpleNamespace(to_msg=lambda n=self.calls: types.SimpleNamespace(sec=n, nanosec=0))


def _message_types(module: str, *names: str) -> types.ModuleType:
    mod = types.ModuleType(module)
    for name in names:
        setattr(mod, name, type(name, (), {}))
    return mod


def modules(bus: Bus) -> dict:
    """The stand-in modules (name -> module) of a ROS 2 install, on `bus`."""

    class Node:
        def __init__(self, name):
            self.name = name

        def create_publisher(self, msg_type, topic, qos):
            bus.note("publisher_types", topic, msg_type.__name__)

            def publish(msg):
                if not isinstance(msg, msg_type):
                    raise TypeError(f"{topic} publishes {msg_type.__name__}, not {type(msg).__name__}")
                twist = msg.twist if isinstance(msg, TwistStamped) else msg
                if isinstance(msg, TwistStamped):
                    bus.note("headers", msg.header.stamp.sec, msg.header.frame_id)
                bus.note("published", topic, twist.linear.x, twist.linear.y, twist.angular.z)
            return types.SimpleNamespace(publish=publish)

        def get_clock(self):
            return _Clock()

        def create_subscription(self, msg_type, topic, callback, qos):
            bus.note("subscribed", topic, msg_type.__name__)
            if topic in bus.latched:
                callback(bus.latched[topic])

        def destroy_node(self):
            pass

    class Executor:
        def add_node(self, node):
            pass

        def spin(self):
            pass

        def shutdown(self):
            pass

    state = {"ok": False}
    rclpy = types.ModuleType("rclpy")
    rclpy.ok = lambda: state["ok"]
    rclpy.init = lambda: state.update(ok=True)
    rclpy.shutdown = lambda: (state.update(ok=False), bus.note("events", "shutdown"))
    rclpy.create_node = Node
    executors = types.ModuleType("rclpy.executors")
    executors.SingleThreadedExecutor = Executor
    qos = types.ModuleType("rclpy.qos")
    qos.qos_profile_sensor_data = object()
    geometry = types.ModuleType("geometry_msgs.msg")
    geometry.Twist, geometry.TwistStamped = Twist, TwistStamped
    modules = {"rclpy": rclpy, "rclpy.executors": executors, "rclpy.qos": qos,
               "geometry_msgs": types.ModuleType("geometry_msgs"), "geometry_msgs.msg": geometry,
               "sensor_msgs": types.ModuleType("sensor_msgs"),
               "sensor_msgs.msg": _message_types("sensor_msgs.msg", "Image", "CompressedImage", "LaserScan",
                                                 "PointCloud2"),
               "nav_msgs": types.ModuleType("nav_msgs"), "nav_msgs.msg": _message_types("nav_msgs.msg", "Odometry")}
    return modules


def install(monkeypatch, latched: dict | None = None) -> Bus:
    bus = Bus(latched=dict(latched or {}))
    for name, module in modules(bus).items():
        monkeypatch.setitem(sys.modules, name, module)
    return bus


def rclpy_message(mods: dict, spec: dict):
    """A message as rclpy gives it, from a JSON spec: {type: Image, height, width, encoding, step,
    data: base64} | {type: LaserScan, angle_min, angle_increment, range_min, range_max, ranges} |
    {type: Odometry, pose: [x, y, yaw]}."""
    spec = dict(spec)
    kind = spec.pop("type")
    msg = getattr(mods["nav_msgs.msg" if kind == "Odometry" else "sensor_msgs.msg"], kind)()
    ns = types.SimpleNamespace
    if kind == "Image":
        spec["data"] = array("B", base64.b64decode(spec["data"]))
    elif kind == "LaserScan":
        spec["ranges"] = array("f", spec["ranges"])
    elif kind == "Odometry":
        x, y, yaw = spec.pop("pose")
        spec["pose"] = ns(pose=ns(position=ns(x=x, y=y, z=0.0),
                                  orientation=ns(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))))
    msg.__dict__.update(spec)
    return msg


def install_from_env(variable: str = "MINAV_FAKE_ROS") -> None:
    """Put the stand-in in sys.modules of this process, as the JSON file `$variable` describes:
    {latched: {topic: spec}, log: path, crash_after: n or null}."""
    with open(os.environ[variable]) as f:
        setup = json.load(f)
    bus = Bus(log=setup["log"], crash_after=setup.get("crash_after"))
    mods = modules(bus)
    bus.latched = {topic: rclpy_message(mods, spec) for topic, spec in setup["latched"].items()}
    sys.modules.update(mods)
