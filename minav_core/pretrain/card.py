"""The model card (README.md) shipped beside the pretrained simulator encoder's weights."""

from __future__ import annotations


def _table(heldout) -> str:
    """Markdown table from the held-out rows (a pandas DataFrame)."""
    cols = [("encoder", "encoder"), ("recall_at_1", "recall@1"), ("auc", "AUC near/far"),
            ("reward_precision", "reward precision (standard)"), ("images_per_s", "images/s"), ("dim", "dim")]
    cols = [(k, h) for k, h in cols if k in heldout.columns]
    lines = ["| " + " | ".join(h for _, h in cols) + " |", "|" + "---|" * len(cols)]
    for _, row in heldout.iterrows():
        cells = []
        for k, _ in cols:
            v = row[k]
            cells.append(str(v) if isinstance(v, str) else (f"{v:.0f}" if k in ("images_per_s", "dim") else f"{v:.3f}"))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _best_features(heldout) -> str:
    """Which feature of this encoder measured best on each metric (its own rows only)."""
    own = heldout[heldout.encoder.str.startswith("sim-encoder")]
    names = {"recall_at_1": "recall@1", "auc": "AUC", "reward_precision": "reward precision"}
    parts = []
    for key, name in names.items():
        if key in own.columns and own[key].notna().any():
            row = own.loc[own[key].idxmax()]
            parts.append(f"{name}: `{row.encoder.split()[-1]}` ({row[key]:.3f})")
    return "; ".join(parts)


def model_card(recipe: dict, train_metrics: dict, heldout) -> str:
    p = recipe["params"]
    m, t, w, e = p["model"], p["train"], p["worlds"], p["explore"]
    seeds = recipe["worlds"]
    return f"""# minav-sim-encoder

A small DINOv3 ViT (`transformers` `DINOv3ViTModel`, patch {m['patch_size']}, hidden {m['hidden_size']},
{m['layers']} layers, {m['heads']} heads, {m['registers']} registers) trained from scratch by the MINav
project for its simulator, and frozen in the pipeline exactly as DINOv3 would be:
`encode.model: minav_core/assets/sim_encoder` loads it with `AutoModel.from_pretrained`.

Use: input {m['input_size']} x {m['input_size']} RGB frames of the default egocentric camera (128 x 128,
fovy 90, mount 0.3 m), the encode stage's preprocessing (resize, [0, 1], ImageNet mean/std);
features: the L2-normalized CLS token (`encode.feature: cls`, {m['hidden_size']}-d), the mean patch token
(`mean`), or the {m['input_size'] // m['patch_size']} x {m['input_size'] // m['patch_size']} patch grid pooled to 4 x 4 \
(`grid`, `grid: 4`,
{16 * m['hidden_size']}-d). Best of this encoder's features per metric below: {_best_features(heldout)}.

## Training recipe (regenerate: see pretrain/README.md)

- Data: {recipe['frames']} frames of pink-uniform-noise exploration (`collect.explore`, episodes of
  {e['episode_steps']} steps, {e['steps_per_world']} steps per world) in {w['count']} procedural worlds,
  seeds {seeds[0]}..{seeds[-1]} (inside the pretraining range [1e6, 2e6), disjoint from every
  pipeline world, built-in map and held-out world). No built-in world is ever seen.
- Objective: time-contrastive InfoNCE on the CLS token, positives 1..{t['positive_steps']} steps apart in
  one episode, negatives the other {2 * t['pairs'] - 2} views of the batch ({t['worlds_per_batch']} worlds
  per batch), temperature {t['temperature']}; frames within {t['positive_steps']} steps of the anchor
  in its own episode are masked. No pose anywhere in the loss.
- Augmentation: random resized crop (area >= {t['augment']['crop_scale']}), brightness +-{t['augment']['brightness']},
  contrast +-{t['augment']['contrast']}, per-channel gain +-{t['augment']['color']} (lighting).
- Optimisation: AdamW (lr {t['lr']}, weight decay {t['weight_decay']}, warm-up {t['warmup']}, cosine),
  {recipe['steps']} steps of {2 * t['pairs']} images, {recipe['precision']}, {t['threads']} CPU threads, seed {t['seed']}.
- Cost: {recipe['train_minutes']} min of training on this project's shared 2-core CPU
  ({recipe['images_per_s']} images/s); final loss {train_metrics['final_loss']}, pair accuracy
  {train_metrics['final_accuracy']}.

## Measured on held-out worlds

Built-in `simple`, `standard`, `complex`, `medium` (texture seed 0) and procedural held-out
worlds; recall@1 of a perturbed view (<= 0.25 m, <= 15 deg) against 600 database views per
world, AUC of near (< 0.5 m, < 45 deg) vs far (> 2 m) pairs, embeddings centred on the
database mean as the pipeline does; reward precision: the share of frame pairs of a
pink-noise exploration of `standard` above the calibrated reward threshold that are truly
within 0.5 m and 45 deg. Images/s: encoding 512 views on the shared CPU, median of 3 rounds
interleaved over the encoders.

{_table(heldout)}
"""
