# Encoder pretraining parameters (validated by minav_core/pretrain/config.py, where every key is
# documented). This pipeline is separate from the main one: `.venv/bin/dvc repro pretrain/dvc.yaml` (see pretrain/README.md).

worlds:
  first_seed: 1000000   # procedural world seeds [first_seed, first_seed + count): inside [1e6, 2e6), never a pipeline world
  count: 256

camera:                 # the pipeline's default egocentric camera
  width: 128
  height: 128
  fovy: 90.0
  mount_height: 0.3

robot:                  # the pipeline's default robot (speeds, 2 Hz control, smoothing, collision guard)
  vx_max: 0.5
  vy_max: 0.25
  w_max: 1.0
  radius: 0.15
  control_hz: 2.0
  smooth_hz: 20.0
  smooth_tau: 0.25
  physics_dt: 0.01
  guard_distance: 0.3
  guard_fov_deg: 60.0
  guard_rays: 7

explore:
  steps_per_world: 256  # policy steps per world (2 Hz)
  episode_steps: 64     # steps per episode, then a reset to a random free pose
  noise: pink_uniform
  frame_chunk: 256

model:                  # a small DINOv3 ViT from transformers, trained from scratch
  patch_size: 16
  hidden_size: 192
  layers: 4
  heads: 3
  mlp_ratio: 4
  registers: 0
  input_size: 128

train:
  steps: 2400
  pairs: 64             # 128 images per step
  worlds_per_batch: 2   # 32 anchors from each of 2 worlds: most negatives are other places of the same world
  positive_steps: 3     # positives 1..3 steps (<= 1.5 s, median 0.17-0.25 m) apart in one episode
  temperature: 0.1
  motion_pairs: 0       # off; (t, t+1) pairs whose embeddings must tell the commanded action (objective.py): 32 at weight 4 measured worse (README)
  motion_weight: 1.0    # beside InfoNCE; the loss is 1 - R^2 of the action on the batch
  lr: 0.001
  weight_decay: 0.05
  warmup: 0.05
  grad_clip: 1.0
  precision: fp32       # bf16 autocast measured slower under load (17 vs 22 images/s), faster idle (176 vs 129)
  threads: 2
  log_every: 25
  seed: 0
  augment:
    crop_scale: 0.7
    brightness: 0.4
    contrast: 0.3
    color: 0.1

heldout:                # measuring the encoder: built-in worlds + these procedural held-out worlds
  seeds: [2000000, 2000001]   # in [2e6, 3e6): never trained on
  n_db: 600             # database views per world
  n_query: 200          # perturbed queries per world
  offset: 0.25          # query perturbation, metres
  yaw_deg: 15.0         # and degrees
  explore_steps: 1200   # pink-noise steps in standard for the reward precision
