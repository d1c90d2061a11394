"""Held-out place recognition of the shipped simulator encoder against random encoders (run by hand).

    MUJOCO_GL=egl .venv/bin/python benchmarks/encoder_heldout.py [--model DIR] [--out bench_out/encoder_heldout]

Worlds: the built-in `simple`, `standard`, `complex`, `medium` (texture seed 0, as the pipeline
builds them) and the procedural held-out worlds of pretrain/params.yaml (`heldout_seeds`); none of
them is a pretraining world. Encoders, all through `load_encoder` (the encode stage's path): the
encoder under test with each feature (cls, mean, grid 4x4), a randomly initialised DINOv3 of the
same configuration, `random-cnn` and `thumbnail`. Per encoder: recall@1 of a perturbed view
(<= 0.25 m, <= 15 deg) against a database of 600 views per world, AUC of near (< 0.5 m, < 45 deg)
vs far (> 2 m) pairs, images/s (median of 3 interleaved rounds over 512 views), and on a pink-noise
exploration of `standard` (seed 0: the first steps of the pipeline's shard s0) the precision of
the similarity-reward threshold that `calibrate_thresholds` derives without pose.
Writes <out>/heldout.csv, heldout.json and cosine_vs_distance.png.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import torch  # noqa: E402

from minav_core.pretrain.config import load_pretrain_params  # noqa: E402
from minav_core.pretrain.heldout import heldout_table, plot_curves  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="minav_core/assets/sim_encoder", help="save_pretrained directory under test")
    ap.add_argument("--params", default="pretrain/params.yaml")
    ap.add_argument("--out", default="bench_out/encoder_heldout")
    ap.add_argument("--n-db", type=int, help="database views per world (default: heldout.n_db of --params)")
    ap.add_argument("--n-query", type=int, help="queries per world (default: heldout.n_query)")
    ap.add_argument("--explore-steps", type=int,
                    help="steps of the standard exploration, 0 = skip (default: heldout.explore_steps)")
    ap.add_argument("--only", default="", help="comma-separated encoder labels (default: all)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--speed-rounds", type=int, default=3, help="interleaved timing rounds per encoder")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    labels = [s.strip() for s in args.only.split(",") if s.strip()] or None
    p = load_pretrain_params(args.params)
    sizes = {k: v for k, v in (("n_db", args.n_db), ("n_query", args.n_query), ("explore_steps", args.explore_steps))
             if v is not None}
    p = p.model_copy(update={"heldout": p.heldout.model_copy(update=sizes)})
    rows, curves = heldout_table(args.model, p, labels, speed_rounds=args.speed_rounds)

    import pandas as pd

    table = pd.DataFrame(rows)
    table.to_csv(out / "heldout.csv", index=False)
    (out / "heldout.json").write_text(json.dumps(rows, indent=2) + "\n")
    plot_curves(curves, out / "cosine_vs_distance.png")
    cols = [c for c in ("encoder", "recall_at_1", "auc", "reward_precision", "images_per_s", "dim") if c in table]
    print(table[cols].to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    if "random-cnn grid4" in set(table.encoder):
        base = table.set_index("encoder").loc["random-cnn grid4"]
        for _, r in table.iterrows():
            print(f"{r.encoder:26s} vs random-cnn grid4: recall@1 x{r.recall_at_1 / base.recall_at_1:.2f}, "
                  f"1-AUC x{(1 - r.auc) / (1 - base.auc):.2f}, images/s x{r.images_per_s / base.images_per_s:.2f}")
    print(f"wrote {out}/heldout.csv, heldout.json, cosine_vs_distance.png in {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
