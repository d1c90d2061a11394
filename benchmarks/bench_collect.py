"""Collection throughput vs raw render + physics of the same scene, measured side by side.

    python benchmarks/bench_collect.py [--steps 1000] [--repeats 5] [--world standard] [--size 128]

raw:     the same MJCF compiled, one MjData and one Renderer (set-up timed, as the
         pipeline's is), then per control step one mj_step call covering the whole policy
         period (smooth_hz/control_hz * substeps physics steps) and one ego render; random
         velocity targets, random free resets every episode_steps.
loop:    `collect.explore`, the collection loop without storage (noise, guard rays,
         smoothing, physics, rendering, recording into arrays).
collect: `collect_shard` end to end (the loop + the Zarr write through
         `store.write_trajectory_shard`) into a temporary directory.
Repeats alternate raw and collect; the figures are medians. Targets: collect/raw >= 0.8,
real-time factor (collect steps/s over control_hz) >= 100. Each run is timed by the wall
clock and by this process's CPU time (all threads, llvmpipe's included): on a shared
machine the CPU-time figures show the pipeline's own cost, the wall-clock ones what a
user waits.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from minav_core.collect import collect_shard, explore  # noqa: E402
from minav_core.config import Params, ShardConfig  # noqa: E402
from minav_core.sim.robot import step_timing  # noqa: E402
from minav_core.sim.world import World  # noqa: E402


def timed(fn, steps: int) -> tuple[float, float]:
    """(steps per wall-clock second, steps per CPU-second of this process) of fn()."""
    begin, begin_cpu = time.perf_counter(), time.process_time()
    fn()
    return steps / (time.perf_counter() - begin), steps / (time.process_time() - begin_cpu)


def raw_steps_per_s(params: Params, steps: int, seed: int) -> tuple[float, float]:
    import mujoco

    world = World.from_config(params.world)
    ticks, substeps = step_timing(params.robot)
    rng = np.random.default_rng(seed)
    starts = world.sample_free_poses(rng, steps // params.collect.episode_steps + 1, params.robot.radius)
    targets = rng.uniform(-1, 1, size=(steps, 3)) * [params.robot.vx_max, params.robot.vy_max, params.robot.w_max]
    frames = np.empty((steps, params.camera.height, params.camera.width, 3), dtype=np.uint8)

    def run() -> None:
        model = mujoco.MjModel.from_xml_string(world.mjcf(params.robot, params.camera))
        data = mujoco.MjData(model)
        renderer = mujoco.Renderer(model, params.camera.height, params.camera.width)
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        option = mujoco.MjvOption()
        option.geomgroup[3] = 0
        for t in range(steps):
            if t % params.collect.episode_steps == 0:
                mujoco.mj_resetData(model, data)
                data.qpos[:3] = starts[t // params.collect.episode_steps]
                mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera="ego", scene_option=option)
            renderer.render(out=frames[t])
            data.ctrl[:3] = targets[t]
            mujoco.mj_step(model, data, nstep=ticks * substeps)
        renderer.close()

    return timed(run, steps)


def loop_steps_per_s(params: Params, steps: int, seed: int) -> tuple[float, float]:
    world = World.from_config(params.world)
    return timed(lambda: explore(world, params.robot, params.camera, params.collect, seed, steps), steps)


def collect_steps_per_s(params: Params, steps: int, seed: int, workdir: Path) -> tuple[float, float]:
    shard = ShardConfig(name=f"bench{seed}", seed=seed, minutes=steps / params.robot.control_hz / 60.0)
    return timed(lambda: collect_shard(workdir / f"{shard.name}.zarr", params, shard), steps)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--world", default="standard")
    parser.add_argument("--size", type=int, default=128, help="camera width = height, pixels")
    args = parser.parse_args()
    params = Params.model_validate({
        "world": {"name": args.world},
        "camera": {"width": args.size, "height": args.size},
        "collect": {"shards": [{"name": "bench", "seed": 0, "minutes": 1}]},
    })
    names = ("raw render+physics", "collect loop", "collect_shard")
    runs = []  # [repeat][what] -> (wall, cpu) steps/s
    with tempfile.TemporaryDirectory() as tmp:
        raw_steps_per_s(params, 50, 999)  # warm-up: EGL context, caches
        for r in range(args.repeats):
            runs.append([raw_steps_per_s(params, args.steps, r), loop_steps_per_s(params, args.steps, r),
                         collect_steps_per_s(params, args.steps, r, Path(tmp))])
            print(f"repeat {r}: " + "   ".join(f"{n} {w:6.1f}/s ({c:6.1f}/CPU-s)" for n, (w, c) in zip(names, runs[-1])),
                  flush=True)
    runs = np.array(runs)  # [repeats, 3, (wall, cpu)]
    med = np.median(runs, axis=0)
    ratio = np.median(runs / runs[:, :1], axis=0)  # per repeat, against that repeat's raw run
    hz = params.robot.control_hz
    print(f"\nworld {args.world}, camera {args.size}x{args.size}, {args.steps} steps x {args.repeats} repeats; "
          f"medians, wall clock | per CPU-second")
    for i, name in enumerate(names):
        print(f"{name:20s}: {med[i, 0]:7.1f} | {med[i, 1]:7.1f} control steps/s   ratio to raw "
              f"{ratio[i, 0]:.3f} | {ratio[i, 1]:.3f}   real-time factor {med[i, 0] / hz:6.1f}x | {med[i, 1] / hz:6.1f}x")
    print(f"targets: collect_shard/raw >= 0.8, real-time factor vs {hz:g} Hz >= 100x")
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
