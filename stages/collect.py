"""collect@<shard>: explore the simulated building with noise -> data/traj/<shard>.zarr."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Optional

from stages.common import params_of, stage, start_path, traj_path


@stage
def main(shard: str, seed: Optional[int] = None, minutes: Optional[float] = None,
         params: Path = Path("params.yaml")) -> None:
    """Collect one trajectory shard named in collect.shards of PARAMS.

    --seed/--minutes repeat the shard's entry on the command line (dvc.yaml does, so that
    editing one shard reruns only that shard); they must match params."""
    from tqdm import tqdm

    from minav_core.collect import collect_shard, read_shard_start, shard_steps

    p = params_of(params)
    spec = next((s for s in p.collect.shards if s.name == shard), None)
    if spec is None:
        names = ", ".join(s.name for s in p.collect.shards)
        raise ValueError(f"{params}: collect.shards has no shard named {shard!r} (have: {names})")
    for flag, given, expected in (("seed", seed, spec.seed), ("minutes", minutes, spec.minutes)):
        if given is not None and given != expected:
            raise ValueError(f"--{flag} {given:g} does not match collect.shards[{shard}].{flag} = {expected:g} "
                             f"in {params}")
    begin = read_shard_start(start_path(shard), shard)
    n_steps = shard_steps(spec.minutes, p.robot.control_hz)
    out = traj_path(shard)
    start = time.perf_counter()
    with tqdm(total=n_steps, desc=f"collect {shard}", unit="step", mininterval=1.0) as bar:
        data = collect_shard(out, p, spec, begin, progress=bar.update)
    seconds = time.perf_counter() - start
    origin = f"on from {begin.after}" if begin.after else "from a random pose"
    print(f"collect {shard}: {len(data.actions)} frames in {len(data.episode_ends)} episodes "
          f"({spec.minutes:g} robot-min, {origin}, world {p.world.name}, noise {p.collect.noise}, seed {spec.seed}) "
          f"-> {out} in {seconds:.1f} s ({len(data.actions) / seconds:.0f} steps/s)")


if __name__ == "__main__":
    import typer

    typer.run(main)
