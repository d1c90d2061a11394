"""Encode stage throughput against the bare backbone forward on the same batches, same run.

Run by hand from the repo root:

    MUJOCO_GL=egl .venv/bin/python benchmarks/bench_encode.py [--threads 1 --repeats 3]

For every encoder and precision (fp32, bf16):
- stage: the encode stage's work (`minav_core.encode_shard`, as `stages/encode.py` runs it) end
  to end on a trajectory shard of simulator frames (model loaded, frames read from Zarr,
  preprocessing, autocast forward, feature pooling, SSD, the embedding shard written
  atomically), images/s = frames / wall time of the call.
- bare: `encoder.backbone(x)` alone under the same autocast and inference mode, on the very
  same batches already preprocessed in memory (the model's own cost, nothing around it).
The ratio stage/bare is the share of the model's speed that the stage keeps (target >= 0.9).
Runs alternate stage and bare `--repeats` times; the best of each is reported, which keeps
other load on a shared machine out of the ratio as far as possible. Both wall-clock and
process CPU time (all threads) are reported: the stage prepares the next batch in a second
thread, so on an idle multi-core machine its wall-clock ratio is the one a user sees, while
the CPU-time ratio says how much extra work the stage does besides the model.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def make_shard(root: Path, frames_n: int) -> None:
    """A trajectory shard of pink-uniform exploration in the medium maze (the collect code itself)."""
    from minav_core import store
    from minav_core.collect import explore
    from minav_core.config import CameraConfig, CollectConfig, RobotConfig, ShardConfig, WorldConfig
    from minav_core.sim.world import World

    world = World.from_config(WorldConfig(name="medium"))
    collect = CollectConfig(shards=[ShardConfig(name="bench", seed=0, minutes=1)], episode_steps=300)
    data = explore(world, RobotConfig(), CameraConfig(), collect, 0, frames_n)
    store.write_trajectory_shard(root / "data/traj/bench.zarr", data.frames, data.actions, data.episode_ends,
                                 data.pose, {"world": "medium"}, chunk_rows=collect.frame_chunk)


def random_vit(root: Path) -> Path:
    import torch
    from transformers import DINOv3ViTConfig, DINOv3ViTModel

    path = root / "dinov3-small-random"
    torch.manual_seed(0)
    DINOv3ViTModel(DINOv3ViTConfig(hidden_size=384, intermediate_size=1536, num_attention_heads=6,
                                   num_hidden_layers=12, patch_size=16, num_register_tokens=4)).save_pretrained(path)
    return path


def time_stage(root: Path, encode: dict, n: int) -> tuple[float, float]:
    """The encode stage's work end to end (minav_core.encode_shard, which stages/encode.py runs):
    the model loaded, the shard opened, read, preprocessed and encoded, the embedding shard written."""
    from minav_core import store
    from minav_core.config import EncodeConfig
    from minav_core.encode_shard import encode_shard
    from minav_core.encoders import load_encoder

    t, c = time.perf_counter(), time.process_time()
    cfg = EncodeConfig(**encode)
    encoder = load_encoder(cfg)
    traj = store.open_trajectory_shard(root / "data/traj/bench.zarr")
    encode_shard(traj, encoder, root / "data/emb/bench.zarr", "bench", cfg.batch_size)
    return n / (time.perf_counter() - t), n / (time.process_time() - c)


def time_bare(encoder, batches) -> tuple[float, float]:
    """The backbone alone (inference mode, autocast entered per batch) on preprocessed batches."""
    n = sum(len(x) for x in batches)
    t, c = time.perf_counter(), time.process_time()
    for x in batches:
        encoder.backbone_output(x)
    return n / (time.perf_counter() - t), n / (time.process_time() - c)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cnn-frames", type=int, default=2048)
    ap.add_argument("--vit-frames", type=int, default=512)
    ap.add_argument("--input", type=int, default=128)
    args = ap.parse_args()

    import torch

    from minav_core import store
    from minav_core.config import EncodeConfig
    from minav_core.encoders import load_encoder

    torch.set_num_threads(args.threads)
    rows = ["| encoder | precision | frames | stage img/s | bare forward img/s | ratio (wall) | ratio (CPU time) |",
            "|---|---|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        make_shard(root, max(args.cnn_frames, args.vit_frames))
        all_frames = store.open_trajectory_shard(root / "data/traj/bench.zarr").frames[...]
        vit = str(random_vit(root))
        specs = [("random-cnn 4x4", dict(model="random-cnn", feature="grid", grid=4), args.cnn_frames),
                 ("DINOv3-S random, CLS", dict(model=vit, feature="cls"), args.vit_frames)]
        for label, kw, n in specs:
            # the stage encodes the whole shard: cut it to n frames for this encoder
            frames = all_frames[:n]
            store.write_trajectory_shard(root / "data/traj/bench.zarr", frames, np.zeros((n, 3), np.float32),
                                         np.array([n]), None, {}, chunk_rows=256)
            for precision in ("fp32", "bf16"):
                encode = {**kw, "precision": precision, "device": "cpu", "batch_size": 128,
                          "input_height": args.input, "input_width": args.input}
                encoder = load_encoder(EncodeConfig(**encode))
                batches = [encoder.preprocess(frames[s:s + 128]) for s in range(0, n, 128)]
                time_bare(encoder, batches[:1])  # warm-up
                stage, bare = np.zeros(2), np.zeros(2)  # best (wall, cpu) images/s
                for _ in range(args.repeats):
                    stage = np.maximum(stage, time_stage(root, encode, n))
                    bare = np.maximum(bare, time_bare(encoder, batches))
                rows.append(f"| {label} | {precision} | {n} | {stage[0]:.1f} | {bare[0]:.1f} | "
                            f"{stage[0] / bare[0]:.3f} | {stage[1] / bare[1]:.3f} |")
                print(rows[-1], flush=True)
    print(f"\ntorch threads {args.threads}, input {args.input}x{args.input}, batch 128, best of {args.repeats}\n")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
