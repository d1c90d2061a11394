"""`minav navigate`: run a shipped policy on a robot until it declares arrival.

    minav navigate --policy robot_policy --goal goal.png --robot ros2 --robot-config robot.yaml --max-steps 80
    minav navigate --policy data/select/policy --robot sim --eval-task 0     # the evaluation's task 0

With --robot ros2 nothing of the pipeline is read: the robot (velocity ranges, rate, smoothing,
guard), the camera image size and the frame fit come from the artifact's config.json, the
topics and any guard change from the robot file (minav_core/drivers/settings.py). Before the
first command the robot is checked against what the artifact needs (`check_robot`: its control
rate, frames no smaller than its input, and for a map-mode policy odometry on `ros2.odometry_topic`
within `ros2.sensor_timeout`). With `ros2.python` in the robot file, rclpy runs in a bridge process
under that Python (minav_core/drivers/bridge.py).

With --robot sim the simulator of params.yaml stands in for the robot: it starts at --start
"x,y,yaw" or at task --eval-task's start of task set --task-set (tasks as `minav evaluate`
draws them), with that episode's wheel odometer and random stream, so it repeats the
evaluator's episode step for step; without --goal the goal image is rendered at that task's
goal pose, and once the policy declares arrival the ground truth says whether it is there.
Every step goes to --log as one JSON line; the summary gives the per-step latency (encode +
policy) on this machine.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from minav_core.drivers.kinds import RobotKind
from minav_core.machine import cpu_model
from stages.common import params_of, stage


class NavigateError(ValueError):
    """Bad command-line input to navigate: a missing goal, a malformed pose, an unknown task."""


def _parse_pose(text: str) -> list[float]:
    try:
        pose = [float(v) for v in text.split(",")]
    except ValueError:
        pose = []
    if len(pose) != 3:
        raise NavigateError(f"--start '{text}': expected x,y,yaw (metres, metres, radians)")
    return pose


def _load_goal(path: Path, camera, fit: str) -> "np.ndarray":  # noqa: F821
    """The goal image file, fitted to the camera image the policy was trained on."""
    from minav_core.importers.images import encoded_image_to_rgb, fit_frame

    if not path.is_file():
        raise NavigateError(f"--goal {path}: image not found")
    try:
        rgb = encoded_image_to_rgb(path.read_bytes())
    except ValueError as exc:
        raise NavigateError(f"--goal {path}: {exc}") from None
    return fit_frame(rgb, camera.width, camera.height, fit)


def _sim(params: Path, policy: Path, navigator, goal: Path | None, start: str, eval_task: int, task_set: str):
    """The simulator of params.yaml as the robot, with the wheel odometer and random stream of
    task set `task_set`'s episode `eval_task` -> (params, robot, close, where, goal image, goal
    pose or None, stream)."""
    import numpy as np

    from minav_core.evaluate import make_tasks
    from minav_core.sim.robot import SimRobot
    from minav_core.sim.world import World

    p = params_of(params)
    seeds = {"heldout": p.evaluate.heldout_seed, "tuning": p.evaluate.seed}
    if task_set not in seeds:
        raise NavigateError(f"--task-set {task_set!r}: expected heldout or tuning")
    world = World.from_config(p.world)
    tasks = make_tasks(world, p, seeds[task_set])
    if eval_task >= len(tasks):
        raise NavigateError(f"--eval-task {eval_task}: the evaluation has {len(tasks)} tasks (evaluate.goals x starts)")
    bot = SimRobot(world, p.robot, p.camera, odometer=p.odometer, odometer_seed=[p.odometer.seed, tasks.seed, eval_task])
    bot.reset(np.asarray(_parse_pose(start)) if start else tasks.start_pose[eval_task])
    goal_pose = None
    if goal is None:
        goal_pose = tasks.goal_pose[eval_task]
        goal_image = bot.batch.render_at(goal_pose[None])[0]
    else:
        goal_image = _load_goal(goal, p.camera, p.ingest.fit)
    where = f"sim {p.world.name}, start {np.round(bot.pose, 2).tolist()}"
    return p, bot, bot.close, where, goal_image, goal_pose, int(tasks.streams([eval_task])[0])


def _ros2(policy: Path, navigator, goal: Path | None, robot_config: Path | None):
    """The live robot on ROS 2: robot, camera and fit from the artifact, topics and guard from the
    robot file (no params.yaml) -> (robot, close, where, goal image). Odometry is read for a
    map-mode policy only (an image-mode one runs on a robot without it)."""
    from minav_core.drivers.ros2 import connect_ros2
    from minav_core.drivers.settings import RobotFile, artifact_robot, load_robot_file

    if goal is None:
        raise NavigateError("--goal is required with --robot ros2")
    drive = RobotFile() if robot_config is None else load_robot_file(robot_config)
    map_mode = navigator.runtime.mode == "map"
    if map_mode and not drive.ros2.odometry_topic:
        raise NavigateError(f"{robot_config}: ros2.odometry_topic is null, but {policy} is a map-mode policy, "
                            "which localizes by the robot's odometry (name its nav_msgs/Odometry topic)")
    run = artifact_robot(policy, navigator.runtime.meta, drive.guard)
    goal_image = _load_goal(goal, run.camera, run.fit)
    topics = drive.ros2 if map_mode else drive.ros2.model_copy(update={"odometry_topic": None})
    bot, connection = connect_ros2(topics, run.robot, run.camera, run.fit)
    return bot, connection.close, bot.description, goal_image


@stage
def main(policy: Annotated[Path, typer.Option(help="policy artifact directory (config.json + model.safetensors)")],
         goal: Annotated[Path | None, typer.Option(help="goal image (PNG/JPEG); sim: default the task's goal view")] = None,
         robot: Annotated[RobotKind, typer.Option(help="sim: the simulator of params.yaml; ros2: live topics (--robot-config)")] = RobotKind.sim,
         max_steps: Annotated[int, typer.Option(min=1, help="policy steps before giving up")] = 80,
         start: Annotated[str, typer.Option(help="sim: start pose x,y,yaw (default: the task's start)")] = "",
         eval_task: Annotated[int, typer.Option(min=0, help="sim: index into the evaluation's tasks (goal x start)")] = 0,
         task_set: Annotated[str, typer.Option(help="sim: heldout (evaluate.heldout_seed) or tuning (evaluate.seed)")] = "heldout",
         log: Annotated[Path, typer.Option(help="JSON lines, one per step")] = Path("logs/navigate.jsonl"),
         device: Annotated[str, typer.Option(help="torch device for encoder and actor")] = "cpu",
         threads: Annotated[int, typer.Option(min=0, help="torch CPU threads (0: torch's default)")] = 0,
         robot_config: Annotated[Path | None, typer.Option(help="ros2: robot file (YAML: ros2 topics, guard; "
                                                                 "minav_core/drivers/settings.py); default: "
                                                                 "the default topics and the artifact's guard")] = None,
         params: Annotated[Path, typer.Option(help="sim: the pipeline's params (world, tasks); ros2 reads none")] = Path("params.yaml")) -> None:
    import numpy as np
    import torch

    from minav_core.deploy import Navigator
    from minav_core.drivers.navigate import check_robot, navigate

    if threads:
        torch.set_num_threads(threads)
    navigator = Navigator(policy, device=device)
    hz = navigator.control_hz
    goal_pose, stream = None, 0
    if robot is RobotKind.sim:
        p, bot, close, where, goal_image, goal_pose, stream = _sim(params, policy, navigator, goal, start, eval_task,
                                                                   task_set)
        rate = (p.robot.control_hz, "robot.control_hz")
    else:
        bot, close, where, goal_image = _ros2(policy, navigator, goal, robot_config)
        rate = (bot.robot_cfg.control_hz, f"the robot's control_hz ({policy / 'config.json'})")

    try:
        check_robot(navigator, bot, *rate)  # before the first command
        log.parent.mkdir(parents=True, exist_ok=True)
        print(f"navigate: {policy} on {where}, up to {max_steps} steps at {hz:g} Hz -> {log}")
        with log.open("w") as out:
            def on_step(record: dict) -> None:
                out.write(json.dumps(record) + "\n")
                out.flush()
                print(f"  step {record['step']:3d}  command {record['command']}  similarity {record['similarity']:+.3f}"
                      f"  {record['latency_ms']:6.1f} ms{'  reached' if record['reached'] else ''}")

            result = navigate(bot, navigator, goal_image, max_steps, on_step=on_step, stream=stream)
    finally:
        close()

    outcome = f"declared arrival after {result.steps} steps" if result.reached else f"no arrival declared in {result.steps} steps"
    if goal_pose is not None:
        from minav_core.relabel import pose_reached

        final = torch.as_tensor(np.asarray(result.records[-1]["pose"]), dtype=torch.float64)
        there = bool(pose_reached(final, torch.as_tensor(goal_pose, dtype=torch.float64),
                                  p.evaluate.success_distance, p.evaluate.success_heading_deg))
        gt = result.reached and there  # success: it declared arrival where it truly was
        dist = float(np.hypot(*(final[:2].numpy() - goal_pose[:2])))
        outcome += f"; ground truth: {'success' if gt else 'failure'}, {dist:.2f} m from the goal pose"
    lat, cpu = result.latency_ms, result.cpu_ms
    print(f"navigate: {outcome}. Latency per step (encode + policy): median {np.median(lat):.1f} ms, "
          f"p90 {np.percentile(lat, 90):.1f} ms wall-clock, median {np.median(cpu):.1f} ms CPU time, over {lat.size} "
          f"steps on {cpu_model()} ({device}, {torch.get_num_threads()} threads); period {1e3 / hz:.0f} ms")


if __name__ == "__main__":
    typer.run(main)
