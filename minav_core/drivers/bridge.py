"""minav's end of the ROS 2 bridge: rclpy_side.py as a child process under `ros2.python`.

`BridgeConnection` starts the bridge (in its own session: Ctrl-C reaches minav, which stops the
robot and closes the bridge), checks its protocol version and opens the node. Its `io` is the
driver's `Ros2Io`, fed by asking the bridge for each role's newest message when the driver reads
it (the message's age on the bridge's clock keeps the stale-sensor rule), and publishing through
the bridge. A bridge error or exit is one DriverError line naming the bridge and what failed.
"""

from __future__ import annotations

import collections
import subprocess
import sys
import threading
from pathlib import Path

from minav_core.config import Ros2Config, RobotConfig
from minav_core.drivers import rclpy_side as wire
from minav_core.drivers.base import DriverError
from minav_core.drivers.ros2_io import Ros2Io


class BridgeIo(Ros2Io):
    """`Ros2Io` whose messages come from the bridge when read."""

    def __init__(self, cfg: Ros2Config, robot_cfg: RobotConfig, connection: "BridgeConnection"):
        super().__init__(cfg, robot_cfg, connection.command)
        self.connection = connection
        self._seq: dict[str, int] = {}

    def _fetch(self, role: str, store) -> None:
        header, payload = self.connection.request({"op": "latest", "role": role, "since": self._seq.get(role)})
        if header["op"] == "message":
            self._seq[role] = header["seq"]
            store(wire.unpack_message(header["type"], header["fields"], payload), age=float(header["age"]))

    def latest_frame(self):
        self._fetch("image", self.on_image)
        return super().latest_frame()

    def latest_ranges(self):
        self._fetch("guard", self.on_scan)
        return super().latest_ranges()

    def latest_pose(self):
        self._fetch("odometry", self.on_odometry)
        return super().latest_pose()


class BridgeConnection:
    def __init__(self, cfg: Ros2Config, robot_cfg: RobotConfig):
        self.name = f"ros2 bridge ({cfg.python})"
        command = [cfg.python, str(Path(wire.__file__).resolve())]
        try:
            self.proc = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                         bufsize=0, start_new_session=True)
        except OSError as exc:
            raise DriverError(f"ros2.python {cfg.python}: cannot run it ({exc.strerror})") from None
        self._last_err: collections.deque[str] = collections.deque(maxlen=1)
        self._sent = 0  # requests sent: each one's id
        self._relay = threading.Thread(target=self._relay_stderr, name="minav-bridge-stderr", daemon=True)
        self._relay.start()
        try:
            hello = self._receive()[0]
            if hello.get("version") != wire.PROTOCOL:
                raise DriverError(f"{self.name}: it speaks bridge protocol {hello.get('version')}, this minav "
                                  f"{wire.PROTOCOL} (run the bridge of this minav installation)")
            self.io = BridgeIo(cfg, robot_cfg, self)
            self.request({"op": "open", "version": wire.PROTOCOL, "ros2": cfg.model_dump(),
                          "hold_s": 1.0 / robot_cfg.control_hz})  # no command runs longer than one control period
        except DriverError:
            self._end()
            raise

    def _relay_stderr(self) -> None:
        """The bridge's stderr (rclpy's log, a traceback) on minav's, its last line kept for the error."""
        for line in iter(self.proc.stderr.readline, b""):
            text = line.decode(errors="replace").rstrip()
            sys.stderr.write(f"{self.name}: {text}\n")
            if text:
                self._last_err.append(text)

    def _receive(self, request_id=None):
        """The next reply to request `request_id` (replies to earlier ones, whose wait a Ctrl-C cut
        short, are dropped; the open's replies carry no id)."""
        try:
            frame = wire.read_frame(self.proc.stdout.read)
            while frame is not None and frame[0].get("id") not in (request_id, None):
                frame = wire.read_frame(self.proc.stdout.read)
        except ValueError as exc:  # a garbled stream: say so rather than wait on it
            self.proc.kill()
            raise DriverError(f"{self.name}: {exc}") from None
        if frame is None:
            code = self.proc.wait(timeout=10)
            how = f"killed by signal {-code}" if code < 0 else f"exit code {code}"
            self._relay.join(timeout=2)  # its last stderr lines
            last = f": {self._last_err[0]}" if self._last_err else ""
            raise DriverError(f"{self.name} stopped ({how}){last}")
        if frame[0]["op"] == "error":
            raise DriverError(f"{self.name}: {frame[0]['error']}")
        return frame

    def request(self, header: dict):
        """Send one request -> the bridge's (header, payload); DriverError on its error or exit."""
        self._sent += 1
        try:
            wire.write_frame(self.proc.stdin.write, {**header, "id": self._sent})
        except (BrokenPipeError, ValueError):
            pass  # it has exited: _receive says how
        return self._receive(self._sent)

    def command(self, vx: float, vy: float, wz: float) -> None:
        self.request({"op": "command", "vx": vx, "vy": vy, "wz": wz})

    def close(self) -> None:
        """Stop the robot and end the bridge (it publishes standstill as it shuts rclpy down)."""
        try:
            if self.proc.poll() is None:
                self.request({"op": "close"})
        finally:
            self._end()

    def _end(self) -> None:
        try:
            self.proc.stdin.close()
            self.proc.wait(timeout=10)
        except (OSError, subprocess.TimeoutExpired):
            self.proc.kill()
            self.proc.wait()
