"""A stand-in for a sourced ROS 2 (rclpy and the message packages) that `Ros2Connection` imports.

`install(monkeypatch, latched)` puts the modules in sys.modules and returns the `Bus` that
records what the node subscribed to and published. Topics in `latched` ({topic: message},
rosbags message objects) deliver their message the moment a node subscribes, as a latched
topic does; nothing else ever arrives. The spin thread returns at once.
"""

from __future__ import annotations

import sys
import types
from dataclasses import dataclass, field


@dataclass
class Bus:
    latched: dict = field(default_factory=dict)  # topic -> the message a new subscriber receives
    subscribed: dict = field(default_factory=dict)  # topic -> message type name
    published: list = field(default_factory=list)  # (topic, vx, vy, wz) of every Twist or TwistStamped published
    headers: list = field(default_factory=list)  # (stamp, frame_id) of every TwistStamped published
    publisher_types: dict = field(default_factory=dict)  # topic -> message type name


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


def install(monkeypatch, latched: dict | None = None) -> Bus:
    bus = Bus(latched=dict(latched or {}))

    class Node:
        def __init__(self, name):
            self.name = name

        def create_publisher(self, msg_type, topic, qos):
            bus.publisher_types[topic] = msg_type.__name__

            def publish(msg):
                if not isinstance(msg, msg_type):
                    raise TypeError(f"{topic} publishes {msg_type.__name__}, not {type(msg).__name__}")
                twist = msg.twist if isinstance(msg, TwistStamped) else msg
                if isinstance(msg, TwistStamped):
                    bus.headers.append((msg.header.stamp.sec, msg.header.frame_id))
                bus.published.append((topic, twist.linear.x, twist.linear.y, twist.angular.z))
            return types.SimpleNamespace(publish=publish)

        def get_clock(self):
            return _Clock()

        def create_subscription(self, msg_type, topic, callback, qos):
            bus.subscribed[topic] = msg_type.__name__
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
    rclpy.shutdown = lambda: state.update(ok=False)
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
    for name, module in modules.items():
        monkeypatch.setitem(sys.modules, name, module)
    return bus
