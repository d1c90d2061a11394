# Pretraining of the simulator encoder: a pipeline of its own, run once by hand, never by `make repro`:
#   .venv/bin/dvc repro pretrain/dvc.yaml        (see pretrain/README.md for the cost)
# Commands run from the repository root (wdir: ..). The last stage writes the shipped weights into
# minav_core/assets/sim_encoder/ (git-tracked, so a fresh clone runs offline); that directory is
# deliberately not a DVC output here, so the main pipeline's dependency on it never pulls this
# pipeline into `dvc repro` of the main dvc.yaml. Its stamp pretrain/metrics/shipped.json is.
stages:
  explore:
    wdir: ..
    cmd: python -m stages.pretrain_encoder explore
    deps:
      - minav_core/pretrain/worlds.py
      - minav_core/pretrain/explore.py
      - minav_core/collect.py
      - minav_core/noise.py
      - minav_core/sim
      - stages/pretrain_encoder.py
    params:
      - pretrain/params.yaml:
          - worlds
          - camera
          - robot
          - explore
    outs:
      - pretrain/data/explore.zarr
    metrics:
      - pretrain/metrics/explore.json:
          cache: false

  train:
    wdir: ..
    cmd: python -m stages.pretrain_encoder main
    deps:
      - pretrain/data/explore.zarr
      - minav_core/pretrain/train.py
      - minav_core/pretrain/objective.py
      - minav_core/pretrain/augment.py
      - minav_core/encoders
      - stages/pretrain_encoder.py
    params:
      - pretrain/params.yaml:
          - model
          - train
    outs:
      - pretrain/data/model
    metrics:
      - pretrain/metrics/train.json:
          cache: false
    plots:
      - pretrain/plots/train_curve.csv:
          x: step
          y: loss
          cache: false

  heldout:
    wdir: ..
    cmd: python -m stages.pretrain_encoder heldout
    deps:
      - pretrain/data/model
      - minav_core/pretrain/heldout.py
      - minav_core/pretrain/worlds.py
      - minav_core/goals.py
      - minav_core/encoders
      - minav_core/sim
      - stages/pretrain_encoder.py
    params:
      - pretrain/params.yaml:
          - heldout
          - camera
          - robot
    metrics:
      - pretrain/metrics/heldout.json:
          cache: false
    plots:
      - pretrain/plots/heldout.csv:
          cache: false
      - pretrain/plots/cosine_vs_distance.png:
          cache: false

  ship:
    wdir: ..
    cmd: python -m stages.pretrain_encoder ship
    deps:
      - pretrain/data/model
      - pretrain/metrics/train.json
      - pretrain/plots/heldout.csv
      - minav_core/pretrain/card.py
      - stages/pretrain_encoder.py
    outs:
      - pretrain/metrics/shipped.json:
          cache: false
