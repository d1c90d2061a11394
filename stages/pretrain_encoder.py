"""Pretraining of the simulator encoder (its own pipeline: pretrain/dvc.yaml, run once, not in `make repro`).

explore: procedural worlds -> pretrain/data/explore.zarr (the pipeline's collector, other worlds)
main:    pretrain/data/explore.zarr -> pretrain/data/model/ (save_pretrained) + pretrain/metrics/train.json
heldout: pretrain/data/model/ measured on held-out worlds against random encoders
         -> pretrain/metrics/heldout.json, pretrain/plots/heldout.csv, cosine_vs_distance.png
ship:    pretrain/data/model/ -> minav_core/assets/sim_encoder/ (weights + model card with the figures)
Run from the repository root: `python -m stages.pretrain_encoder explore|main|heldout|ship`.
"""

from __future__ import annotations

from pathlib import Path

from stages.common import stage, write_metrics

PARAMS = Path("pretrain/params.yaml")
EXPLORE_OUT = Path("pretrain/data/explore.zarr")
MODEL_OUT = Path("pretrain/data/model")
TRAIN_METRICS = Path("pretrain/metrics/train.json")
TRAIN_CURVE = Path("pretrain/plots/train_curve.csv")
HELDOUT_METRICS = Path("pretrain/metrics/heldout.json")
HELDOUT_TABLE = Path("pretrain/plots/heldout.csv")
HELDOUT_PLOT = Path("pretrain/plots/cosine_vs_distance.png")
SHIPPED = Path("minav_core/assets/sim_encoder")
SHIPPED_STAMP = Path("pretrain/metrics/shipped.json")


@stage
def explore(params: Path = PARAMS) -> None:
    """Explore every pretraining world with pink-noise episodes -> pretrain/data/explore.zarr."""
    import time

    from tqdm import tqdm

    from minav_core.pretrain.config import load_pretrain_params
    from minav_core.pretrain.explore import write_exploration

    p = load_pretrain_params(params)
    total = p.worlds.count * p.explore.steps_per_world
    t0 = time.perf_counter()
    with tqdm(total=total, desc="pretrain explore", unit="frame", leave=False) as bar:
        data = write_exploration(EXPLORE_OUT, p, progress=bar.update)
    minutes = (time.perf_counter() - t0) / 60
    write_metrics(Path("pretrain/metrics/explore.json"),
                  {"frames": int(len(data["frames"])), "worlds": p.worlds.count, "minutes": round(minutes, 2)})
    print(f"pretrain explore: {len(data['frames'])} frames from {p.worlds.count} procedural worlds "
          f"(seeds {p.worlds.first_seed}..{p.worlds.first_seed + p.worlds.count - 1}) -> {EXPLORE_OUT} in {minutes:.1f} min")


@stage
def main(params: Path = PARAMS, data: Path = EXPLORE_OUT, out: Path = MODEL_OUT) -> None:
    """Time-contrastive pretraining of the ViT on the exploration frames -> a save_pretrained directory."""
    import csv
    import json

    import numpy as np
    from rich.console import Console

    from minav_core import store
    from minav_core.pretrain.config import load_pretrain_params
    from minav_core.pretrain.train import pretrain, save_encoder

    p = load_pretrain_params(params)
    shard = store.open_trajectory_shard(data)
    episode_world = np.asarray(shard.attrs.get("episode_world", []), dtype=np.int64)
    worlds = shard.attrs.get("worlds", [])
    if episode_world.shape != shard.episode_ends.shape or not worlds:
        raise ValueError(f"{data}: attrs.episode_world must give one world index per episode "
                         f"({len(shard.episode_ends)} episodes) and attrs.worlds the worlds (written by the explore stage)")
    frames = store.read_frames(shard, 0, len(shard))
    console = Console(stderr=True)
    result = pretrain(frames, shard.episode_ends, episode_world, p,
                      progress=lambda pt: console.print(f"step {pt['step']:5d}  loss {pt['loss']:.3f}  "
                                                        f"acc {pt['accuracy']:.3f}  motion {pt['motion']:.3f}  "
                                                        f"{pt['seconds'] / 60:.1f} min"),
                      actions=shard.actions)
    with store.atomic_dir(out) as tmp:
        save_encoder(result.model, tmp)
        recipe = {"params": p.model_dump(), "frames": int(len(frames)), "steps": result.steps,
                  "train_minutes": round(result.seconds / 60, 2), "images_per_s": round(result.images_per_s, 1),
                  "precision": result.precision, "worlds": [w["seed"] for w in worlds]}
        (tmp / "pretrain.json").write_text(json.dumps(recipe, indent=2) + "\n")
    TRAIN_CURVE.parent.mkdir(parents=True, exist_ok=True)
    with TRAIN_CURVE.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(result.curve[0]))
        writer.writeheader()
        writer.writerows(result.curve)
    last = result.curve[-1]
    write_metrics(TRAIN_METRICS, {"steps": result.steps, "train_minutes": round(result.seconds / 60, 2),
                                  "images_per_s": round(result.images_per_s, 1), "final_loss": round(last["loss"], 4),
                                  "final_accuracy": round(last["accuracy"], 4)})
    print(f"pretrain: {result.steps} steps on {len(frames)} frames in {result.seconds / 60:.1f} min "
          f"({result.images_per_s:.0f} images/s, {result.precision}); loss {last['loss']:.3f} -> {out}")


@stage
def heldout(params: Path = PARAMS, model: Path = MODEL_OUT) -> None:
    """Place recognition of the trained encoder on held-out worlds, against the random encoders."""
    import json

    import pandas as pd
    import torch

    from minav_core.pretrain.config import load_pretrain_params
    from minav_core.pretrain.heldout import heldout_table, plot_curves

    p = load_pretrain_params(params)
    if not (model / "config.json").is_file():
        raise FileNotFoundError(f"{model}: no config.json (run the pretrain stage first)")
    torch.set_num_threads(p.train.threads)
    rows, curves = heldout_table(str(model), p)
    HELDOUT_TABLE.parent.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_csv(HELDOUT_TABLE, index=False)
    plot_curves(curves, HELDOUT_PLOT)
    flat = {f"{r['encoder']}/{k}": round(float(v), 4) for r in rows for k, v in r.items()
            if k in ("recall_at_1", "auc", "images_per_s", "reward_precision") and v is not None}
    write_metrics(HELDOUT_METRICS, flat)
    print(json.dumps(flat, indent=1))


@stage
def ship(model: Path = MODEL_OUT, out: Path = SHIPPED) -> None:
    """Copy the trained weights into the package with a model card carrying the measured figures."""
    import json
    import shutil

    import pandas as pd

    from minav_core import store
    from minav_core.pretrain.card import model_card

    for need in (model / "config.json", model / "model.safetensors", model / "pretrain.json", HELDOUT_TABLE,
                 TRAIN_METRICS):
        if not need.is_file():
            raise FileNotFoundError(f"{need}: missing (run the earlier pretrain stages first)")
    recipe = json.loads((model / "pretrain.json").read_text())
    card = model_card(recipe, json.loads(TRAIN_METRICS.read_text()), pd.read_csv(HELDOUT_TABLE))
    with store.atomic_dir(out) as tmp:
        for name in ("config.json", "model.safetensors", "pretrain.json"):
            shutil.copyfile(model / name, tmp / name)
        (tmp / "README.md").write_text(card)
    import hashlib

    digest = hashlib.sha256((out / "model.safetensors").read_bytes()).hexdigest()
    write_metrics(SHIPPED_STAMP, {"path": str(out), "weights_sha256": digest,
                                  "weights_bytes": (out / "model.safetensors").stat().st_size})
    print(f"ship: {out} ({(out / 'model.safetensors').stat().st_size / 1e6:.1f} MB weights + model card)")


if __name__ == "__main__":
    import typer

    app = typer.Typer(add_completion=False, no_args_is_help=True)
    app.command("explore")(explore)
    app.command("main")(main)
    app.command("heldout")(heldout)
    app.command("ship")(ship)
    app()
