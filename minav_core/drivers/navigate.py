"""Deployment loop over any `Robot`: frame (+ odometry) -> policy -> command, until it arrives.

Per policy step: observe a frame and the robot's odometry of the last step, `Navigator.act`
(encode, localize, stack, policy, arrival rule), then, unless the policy declares arrival,
send the command and `step` the robot
(smoothing and the collision guard happen there, at smooth_hz). The period is kept by the
robot (`DriverRobot` on wall time; the simulator in simulated time). Each step is logged
as one JSON record: step, time, command, similarity, reached, latency (encode + policy:
wall-clock, and the process CPU time, which stays meaningful on a shared machine), and the
executed command, guard hits and pose where the robot reports them. `check_robot` runs before
the first command: the robot must give what the artifact needs (its control rate; frames that
`fit_frame` reaches the policy's input from without enlarging them; odometry for a map-mode policy).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from minav_core.drivers.base import DriverError
from minav_core.importers.images import fit_upscales


@dataclass
class NavigationResult:
    reached: bool  # the policy declared arrival
    steps: int  # policy steps executed (commands sent)
    latency_ms: np.ndarray  # float [steps observed] encode + policy wall-clock time per step
    cpu_ms: np.ndarray  # float [steps observed] process CPU time of the same (all threads)
    records: list[dict] = field(default_factory=list)

    @property
    def median_latency_ms(self) -> float:
        return float(np.median(self.latency_ms)) if self.latency_ms.size else float("nan")


def check_robot(navigator, robot, control_hz: float, rate_key: str) -> None:
    """One line (DriverError) where the robot differs from what the artifact needs: the control rate
    it was trained at (`rate_key` names where the robot's `control_hz` comes from), camera frames
    no smaller than its input where `fit_frame` takes it from them (`robot.frame_size()`: a live
    robot waits for a frame; an enlarged frame is blurred as no training frame was) and, for a
    map-mode policy, odometry (`robot.odometry_missing()`: a live robot waits its sensor timeout)."""
    policy = navigator.runtime.policy_dir
    if abs(navigator.control_hz - control_hz) > 1e-9:
        raise DriverError(f"{policy}: trained at {navigator.control_hz:g} Hz, {rate_key} is {control_hz:g}")
    small = fit_upscales(*robot.frame_size(), *navigator.image_size, navigator.fit)
    if small:
        raise DriverError(f"{policy}: {getattr(robot, 'description', 'the robot')} gives {small} (config.json camera, "
                          f"fit {navigator.fit}): enlarged, they would be unlike any frame the policy was trained on")
    missing = robot.odometry_missing() if navigator.runtime.mode == "map" else None
    if missing:
        raise DriverError(f"{policy}: a map-mode policy localizes by the robot's odometry, and {missing}")


def navigate(robot, navigator, goal_image: np.ndarray, max_steps: int,
             on_step: Callable[[dict], None] | None = None, stream: int = 0) -> NavigationResult:
    """Drive `robot` towards `goal_image` for at most `max_steps` policy steps (`stream`: the
    episode's random stream, as the evaluator's episode of that index has it)."""
    navigator.reset(stream=stream)
    records: list[dict] = []
    reached, sent = False, 0
    start = time.perf_counter()
    try:
        for step in range(max_steps + 1):  # the last observation only checks arrival
            frame = robot.observe()
            odometry = getattr(robot, "odometry", None) if sent else None
            t0, c0 = time.perf_counter(), time.process_time()
            command, reached = navigator.act(frame, goal_image, odometry=odometry)
            latency, cpu = (time.perf_counter() - t0) * 1e3, (time.process_time() - c0) * 1e3
            record = {"step": step, "t_s": round(t0 - start, 4), "command": [round(float(c), 5) for c in command],
                      "similarity": round(float(navigator.last_similarity), 5), "reached": bool(reached),
                      "latency_ms": round(latency, 3), "cpu_ms": round(cpu, 3)}
            pose = robot.pose
            if pose is not None:
                record["pose"] = [round(float(p), 4) for p in pose]
            if reached or step == max_steps:
                records.append(record)
                if on_step is not None:
                    on_step(record)
                break
            robot.send(command)
            robot.step()
            sent += 1
            executed = getattr(robot, "executed", None)
            if executed is not None:
                record["executed"] = [round(float(c), 5) for c in np.asarray(executed).reshape(3)]
            if hasattr(robot, "guard_hits"):
                record["guard_hits"] = int(np.sum(robot.guard_hits))
            if getattr(robot, "stale_steps", 0):
                record["stale_steps"] = int(robot.stale_steps)  # commands too old to execute so far: stopped
            records.append(record)
            if on_step is not None:
                on_step(record)
    finally:
        stop = getattr(robot, "stop", None)
        if callable(stop):
            stop()
    return NavigationResult(reached=bool(reached), steps=sent,
                            latency_ms=np.array([r["latency_ms"] for r in records]),
                            cpu_ms=np.array([r["cpu_ms"] for r in records]), records=records)
