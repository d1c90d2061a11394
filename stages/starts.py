"""starts: where each shard's drive begins -> data/starts/<shard>.json (collect@<shard> reads its own)."""

from __future__ import annotations

import time
from pathlib import Path

from stages.common import STARTS_DIR, params_of, stage


@stage
def main(params: Path = Path("params.yaml")) -> None:
    """Each shard of collect.shards in PARAMS: its start pose and the shard it drives on from."""
    from minav_core.collect import shard_starts, write_shard_starts
    from minav_core.sim.world import World

    p = params_of(params)
    begin = time.perf_counter()
    starts = shard_starts(World.from_config(p.world), p)
    write_shard_starts(STARTS_DIR, starts)
    chain = " -> ".join(s.shard if s.after else f"| {s.shard}" for s in starts)
    print(f"starts ({p.collect.shard_start}): {chain} -> {STARTS_DIR} in {time.perf_counter() - begin:.1f} s")


if __name__ == "__main__":
    import typer

    typer.run(main)
