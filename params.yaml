# MINav pipeline parameters: the single source of truth, validated by minav_core/config.py
# (every key is documented there with its range). A typo or out-of-range value stops the
# stage with one line naming the key, before any output is touched.

world:
  name: standard        # simple | standard | complex | medium | large | custom
  custom_map: []        # rows when name is custom: '#' wall, '.' free, 'o' obstacle
  cell_size: 1.0        # metres per map cell
  wall_height: 2.0      # metres (tall walls keep distant places visible to the low camera)
  texture_seed: 0       # seeds wall/floor colours and textures
  wall_faces: shared    # shared (one material per wall cell: its two sides look alike) | distinct (one per face)

camera:
  width: 128            # egocentric RGB, pixels
  height: 128
  fovy: 90.0            # vertical field of view, degrees
  mount_height: 0.3     # metres above the floor

robot:
  vx_max: 0.5           # m/s at a_x = 1 (a_x = -1 is standstill)
  vy_max: 0.25          # m/s at |a_y| = 1
  w_max: 1.0            # rad/s at |a_z| = 1
  radius: 0.15          # collision radius, metres
  control_hz: 2.0       # policy rate
  smooth_hz: 20.0       # velocity smoothing filter rate
  smooth_tau: 0.25      # smoothing time constant, seconds
  physics_dt: 0.01      # MuJoCo timestep, seconds
  guard_distance: 0.3   # LiDAR-style guard: stop forward motion this close to an obstacle
  guard_fov_deg: 60.0   # guard fan width, degrees
  guard_rays: 7         # rays in the guard fan

odometer:               # the simulated wheel odometry: all the map, localizer and policy learn where they are from
  scale_std: 0.03       # per-robot scale error of dx, dy and dyaw (standard deviation)
  yaw_bias_std_deg_s: 0.5  # slowly wandering yaw-rate bias, deg/s (standard deviation)
  yaw_bias_tau_s: 120.0 # correlation time of that bias, seconds
  relative_noise: 0.05  # per-step noise relative to each component's motion
  translation_noise_m: 0.005  # per-step noise floor of dx and dy, metres
  yaw_noise_rad: 0.01   # per-step noise floor of dyaw, rad
  error_scale: 1.0      # multiplies every error above (0: exact wheel motion)
  seed: 0               # seeds the odometers (with each shard's or episode's own seed)

collect:
  shards:               # one immutable Zarr store each; adding one collects only it (two robot-hours: map mode SR 81.5% vs 67.0% with one, seed 0)
    - {name: s0, seed: 0, minutes: 30}
    - {name: s1, seed: 1, minutes: 30}
    - {name: s2, seed: 2, minutes: 30}
    - {name: s3, seed: 3, minutes: 30}
  episode_steps: 300    # policy steps per episode (a new noise sequence) ...
  episode_start: continue  # ... each driving on from where the last ended, as a robot does (random: a teleport)
  noise: pink_uniform   # pink_uniform | pink_gaussian | white_uniform | white_gaussian | ou
  beta: 1.0             # power-law exponent (1 = pink)
  ou_theta: 0.15        # OU mean reversion per step
  ou_sigma: 0.3         # OU noise scale per step
  frame_chunk: 256      # frames per Zarr chunk

encode:
  model: minav_core/assets/sim_encoder  # the project's pretrained ViT (pretrain/); or random-cnn, thumbnail, a local directory, a hub id
  revision: null        # hub revision for hub ids
  feature: cls          # cls | mean | grid (CLS: best held-out near/far AUC, 192-d, so training runs fast)
  grid: 2               # pooling grid for feature: grid (random-cnn: 2x2 ties 4x4 on place recall at a quarter of the size)
  input_height: 128     # model input, a multiple of the patch size
  input_width: 128
  batch_size: 32        # frames per encoder pass (32: 1.12x the images/s of 128 on a 2-core Xeon, the same features)
  ssd_crop: 0.5         # centre fraction of the patch grid for SSD
  device: auto          # auto | cpu | cuda
  precision: auto       # auto | fp32 | bf16 | fp16
  seed: 0               # seeds built-in random encoders

filter_goals:
  ssd_threshold: null   # absolute SSD threshold (the paper: 0.02 for DINOv3) ...
  ssd_quantile: 0.1     # ... or reject this lowest fraction
  center: true          # subtract the dataset-mean embedding before cosine similarity
  calibrate: true       # thresholds from the data: near (same episode, few steps) vs far frames
  near_steps: 1         # frames this many steps apart in an episode count as "same place"
  far_steps: 40
  reward_threshold: 0.8   # used when calibrate is false (the paper's delta_done)
  success_threshold: 0.75 # used when calibrate is false (the paper's success proxy)
  calib_near_quantile: 0.25         # calibrated reward threshold: this quantile of near-pair similarity (0.25: 3 in 4 one-step pairs pass; 200 episodes: SR 26.5% vs 7.0% at 0.5) ...
  calib_success_near_quantile: 0.25 # calibrated success threshold: this quantile of near pairs ...
  calib_far_quantile: 0.99          # ... and never below this quantile of far-pair similarity

distance:               # the distance embedding of frames, learned before train (minav_core/distance.py)
  dim: 32               # embedded size per frame (0 = off: train on the encoder's features)
  steps: 40000          # expectile-TD steps
  width: 256            # MLP width; 200 episodes x 3 training seeds: SR 22.5% vs 25.3% at 512 (within the seed spread), 2.28x the steps/s
  batch_size: 256
  lr: 0.0003            # Adam (lr 1e-3 / tau 0.02 / 25,000 steps: the same Spearman, 17.7% vs 22.5% SR over 3 seeds)
  tau: 0.005            # Polyak rate of the target embedding
  expectile: 0.95       # > 0.5: values follow the best recorded futures
  gamma: 0.99           # discount, and p of the geometric future goals
  seed: 0

map:                    # the pose-graph map of the recorded frames and the run-time localizer (train.mode map)
  closure_similarity: 0.93  # loop closure: frame pairs this similar (centred cosine) ...
  closure_verify: 0.85  # ... whose step neighbours stay this similar (standard: 5,341 closures, median 0.13 m apart)
  closure_window: 1     # ... over this many steps on both sides
  closure_min_gap: 20   # frames of one episode closer in time never close
  closure_sigma: 0.3    # closure scale in the robust (Cauchy) loss, metres and rad ...
  closure_sigma_start: 0.3  # ... reached from this scale over factors of about 3 (graduated non-convexity; complex driving on: 30)
  solver: lbfgs         # lbfgs | gauss_newton (sparse normal equations: the same standard map in 18 s instead of 44 s; where long tracks stall L-BFGS it converges)
  iterations: 100       # solver steps at each closure scale (standard: frames a median 0.13 m from the truth, p90 0.28 m)
  top_k: 10             # localizer: similar recorded frames considered per step
  gate: 1.0             # localizer: metres from the odometry prediction a correction may lie
  gain: 0.5             # localizer: share of the difference corrected per step
  max_misses: 4         # localizer: steps without a correction before restarting from retrieval
  goal_candidates: 10   # goal images: the most similar recorded frames re-ranked by embedding + thumbnail cosine (1: the most similar alone; 200 episodes: standard 87.5% vs 84.5%, simple 88.5% vs 78.0%)
  goal_thumbnail_weight: 1.0  # goal images: the thumbnail cosine's weight beside the embedding's
  goal_average_radius: 1.0    # goal images: average the candidates this close (metres) to the best one, weighted by softmax(score / temperature) (0: the best one's pose; 200 episodes, the same artifacts: standard 89.0% vs 87.5%, seed 1 89.0% vs 82.5%, simple 90.0% vs 88.5%)
  goal_average_temperature: 0.05  # goal images: the softmax temperature on the candidates' scores (cosine sums)
  thumbnail_size: 8     # map: pixels per side of the recorded frames' thumbnails (minav_core/thumbnails.py)
  lookahead: 1.0        # waypoints: the policy's goal is the point this far along the map's path to the goal (0: the goal itself; two robot-hours, 200 episodes: SR 84.0% / 86.5% on two task sets vs 81.5% / 78.5% at 1.5 m, 73.0% at 2 m)
  link: 0.3             # waypoints: map frames this close (metres) join the path graph (0.25: 65.0%, 0.4: 58.5% vs 69.5% at lookahead 1)

train:
  mode: map             # map (the pose-graph map's poses, localized at run time; 200 episodes: 58.0% SR vs 19.0% for image) | image (the paper's: embeddings) | state (ground-truth poses, diagnostic)
  reward: map           # map (arrival in the map; goes with mode map) | similarity (the paper's, image mode) | ground_truth (diagnostic)
  history: 8            # stacked frames per state (4 s at 2 Hz)
  reward_history: 4     # similarity reward / success proxy: the newest min(this, history) frames
  steps: 10000          # rung 1 (pose + true reward) SR 0.14/0.50/0.72/0.68 at 3k/6k/9k/12k steps
  batch_size: 256
  save_every: 1000
  hidden: 256
  layers: 3
  projector: 0
  layer_norm: true
  lr_actor: 0.0003
  lr_critic: 0.0003
  lr_decay: false
  grad_clip: 10.0
  weight_decay: 0.0     # AdamW decoupled weight decay
  log_every: 50         # steps between logged curve points and NaN/Inf checks
  threads: 1            # torch CPU threads of train, fqe-select, evaluate, encode: small GEMMs gain little from 2, and shared cores make spin-waits collapse
  gamma: 0.99
  n_step: 4             # TD over 4 recorded steps (2 s); 200 episodes: rung 1 SR / STL 77.5 / 66.1% vs 73.0 / 55.7% one-step, images 26.5% vs 20.5% SR over 3 seeds
  tau: 0.02            # faster targets spread the sparse goal reward 4x sooner (measured: SR 0.02 -> 0.32 at 4k steps)
  policy_noise: 0.2
  noise_clip: 0.5
  policy_freq: 2
  critics: 2            # Q networks; targets and the choice take their minimum (200 episodes: 5 / 10 critics SR 5.0% / 8.0% vs 15.5%)
  actor_loss: raw       # the paper's -Q + 0.001 BC: rung 1 SR 0.50/0.36 (2 seeds) vs normalized 0.08/0.24 at 6k steps
  bc_lambda: 0.001
  alpha: 2.5
  actor_last_init: 0.001
  candidates: 256       # run-time choice: the critic picks among the actor's action and 256 random ones (0 = the actor alone, the paper's policy; 200 episodes: SR 20.5% vs 9.0%)
  choice_tie_steps: 1.0 # ... the fastest of those it expects to arrive within one step of the best (0: the argmax) ...
  choice_tie_break: auto  # ... forward | toward_goal (pose states) | auto: toward the goal in map and state modes (harness, training seeds 0-2, 200 episodes: 84.3% / 59.0% against 82.0% / 53.2% for the argmax)
  geom_p: 0.99
  critic_future: 0.5
  critic_uniform: 0.5
  critic_current: 0.0
  gt_distance: 0.5
  gt_heading_deg: 45.0
  device: auto
  precision: auto
  seed: 0

fqe:
  steps: 1000           # FQE steps per checkpoint, each from a copy of the anchor (200: Spearman 0.22-0.26 vs true SR on rung 1; 1000: 0.81-0.92)
  anchor_steps: 2000    # steps of the shared anchor fit to the mixture of all checkpoints
  batch_size: 128
  hidden: 256
  layers: 2
  lr: 0.001
  tau: 0.3              # fast FQE target: values must propagate in few steps
  members: 16          # independent FQE fits side by side (own init, batches, target), scores averaged (Spearman vs 600-episode SRs at fqe.seed 0 / 1: training seed 0 0.93 / 0.96, seed 1 0.64 / 0.77, seed 2 0.56 / 0.21, against 0.84 / 0.84, 0.56 / 0.45, 0.22 / - for 8; half the FQE steps/s: benchmarks/bench_fqe.py)
  start_states: 512     # scored start states: episode-start frames
  eval_goals: 64        # scored goals: uniform from the valid goal set
  future_goals: 0.5     # fitting goals: this share from the transition's geometric future (as the trainer's critic), the rest uniform (complex rung 1, 25 episodes per checkpoint: Spearman 0.72 vs -0.33 all uniform; standard, 200: 0.84 vs 0.20)
  measure_sr: false     # also evaluate every checkpoint in simulation (Spearman FQE vs SR)
  sr_task_sets: 1       # measure_sr: task sets per checkpoint (set k: evaluate.seed + 1000 k); one 200-episode set ranks close checkpoints poorly (two sets agree at Spearman 0.54-0.86; three sets, thumbnails: Spearman 0.84 / 0.56 at training seeds 0 / 1, both picks the best)
  seed: 0

arrival:                # how the shipped policy decides it has arrived (written into the artifact)
  rule: map             # map | similarity | map_and_similarity
  distance: 0.5         # metres between its map pose and the goal image's place
  heading_deg: 45.0     # heading difference, degrees

pursuit:                # the learning-free baseline: pure pursuit along the same waypoints
  speed: 1.0            # share of robot.vx_max
  turn_gain: 1.5        # yaw rate per radian of bearing to the waypoint, 1/s
  turn_in_place_deg: 60.0  # turn on the spot when the waypoint lies this far off the heading

evaluate:
  goals: 40             # x starts = 200 episodes: the standard error at 20% SR is 3 points (50 episodes: 6)
  starts: 5
  max_steps: auto       # policy steps per episode (auto: 40 / 60 / 80 in simple / standard / complex)
  compare_steps: 80     # the same episodes also scored at this limit
  min_start_distance: 1.0
  success_distance: 0.5
  success_heading_deg: 45.0
  goal_clearance: 0.35  # goal poses this far from walls and obstacles, metres
  baselines: true
  baseline_episodes: 50 # random and BC run the first 50 of the episodes (10 goals x 5 starts; 0 = all): both near 0% SR, it saves 2 of 3 baseline minutes
  batch: 25
  seed: 1000            # the tuning task set (every default is chosen on it)
  heldout_seed: 424242  # the held-out task set of the headline (never used to choose anything)
  heldout: true

ingest:                 # real-robot logs imported as trajectory shards (see README "Real robot")
  shards: []            # [{name: lab0, source: bags/lab0}, ...]: ROS 1/2 bags or frame folders
  image_topic: /camera/image_raw   # sensor_msgs/Image or CompressedImage
  command_topic: /cmd_vel          # geometry_msgs/Twist or TwistStamped
  match_tolerance: 0.1  # seconds between a policy tick and its frame (< half a period)
  max_gap: 1.0          # seconds of command silence that end an episode
  min_episode_steps: 8  # shorter runs between gaps are dropped
  fit: center_crop      # center_crop | stretch: how frames reach camera width x height
  frames_dir: frames    # folder import: <timestamp_ns>.png/.jpg
  commands_csv: commands.csv  # folder import: t (s) or t_ns, vx, vy, wz

ros2:                   # live ROS 2 topics for collect-robot and navigate --robot ros2
  image_topic: /camera/image_raw
  image_type: raw       # raw | compressed
  command_topic: /cmd_vel
  scan_topic: /scan     # LaserScan for the collision guard (never the policy)
  scan_yaw_deg: 0.0     # scanner zero angle from the robot's forward axis
  scan_x_offset: 0.0    # scanner ahead of the body centre, metres
  sensor_timeout: 1.0   # seconds: older frames or scans stop the robot
  node_name: minav
