"""Pretraining the simulator encoder (pretrain/dvc.yaml): procedural worlds, exploration,
time-contrastive training of a small DINOv3 ViT, held-out measurement, the model card.

Modules: `worlds` (procedural maps, seed ranges), `config` (pretrain/params.yaml), `explore`,
`augment`, `objective` (pair sampling, InfoNCE), `train`, `heldout` (place recognition), `card`.
"""
