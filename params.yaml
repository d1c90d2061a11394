# MINav pipeline parameters: the single source of truth, validated by minav_core/config.py
# (every key is documented there with its range). A typo or out-of-range value stops the
# stage with one line naming the key, before any output is touched.
# Why each default is what it is, with its measured figure: docs/decisions.md.

world:
  name: standard        # simple | standard | complex | medium | large | custom | generated
  custom_map: []        # rows when name is custom: '#' wall, '.' free, 'o' obstacle
  generated:            # the building when name is generated (minav_core/sim/layouts.py)
    seed: 3000000       # fixes its map: sizes, rooms, doors, furniture (benchmark buildings: [3e6, 4e6))
    layout: building    # building (rooms on a corridor, a hall, furniture) | rooms | maze | hall
    area_m2: 120.0      # floor area without walls, met within 10%, m^2
  cell_size: 1.0        # metres per map cell
  wall_height: 2.0      # metres (tall walls keep distant places visible to the low camera)
  texture_seed: 0       # seeds wall/floor colours and textures
  wall_faces: shared    # shared: one material per wall cell | distinct: one per face
  wall_materials: 0     # 0: every wall (face) its own material | n: walls share n look-alike materials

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
  guard_distance: 0.3   # LiDAR-style guard: stop translation this close to an obstacle in its way
  guard_fov_deg: 60.0   # guard fan width, degrees
  guard_rays: 7         # rays in the guard fan

odometer:               # the simulated wheel odometry: what the map, localizer and policy move by
  scale_std: 0.03       # per-robot scale error of dx, dy and dyaw (standard deviation)
  yaw_bias_std_deg_s: 0.5  # slowly wandering yaw-rate bias, deg/s (standard deviation)
  yaw_bias_tau_s: 120.0 # correlation time of that bias, seconds
  relative_noise: 0.05  # per-step noise relative to each component's motion
  translation_noise_m: 0.005  # per-step noise floor of dx and dy, metres
  yaw_noise_rad: 0.01   # per-step noise floor of dyaw, rad
  error_scale: 1.0      # multiplies every error above (0: exact wheel motion)
  seed: 0               # seeds the odometers (with each shard's or episode's own seed)

collect:
  shards:               # name: {seed, minutes}; one Zarr store each (stage collect@<name>)
    s0: {seed: 0, minutes: 30}
    s1: {seed: 1, minutes: 30}
    s2: {seed: 2, minutes: 30}
    s3: {seed: 3, minutes: 30}
  episode_steps: 300    # policy steps per episode (a new noise sequence) ...
  episode_start: continue  # ... driving on from where the last ended (random: a teleport)
  shard_start: continue    # each shard drives on from where the one above it ended (random: a teleport)
  noise: pink_uniform   # pink_uniform | pink_gaussian | white_uniform | white_gaussian | ou
  beta: 1.0             # power-law exponent (1 = pink)
  ou_theta: 0.15        # OU mean reversion per step
  ou_sigma: 0.3         # OU noise scale per step
  frame_chunk: 256      # frames per Zarr chunk

encode:
  model: minav_core/assets/sim_encoder  # project ViT | random-cnn | thumbnail | folder | hub id
  revision: null        # hub revision for hub ids
  feature: cls          # cls | mean | grid
  grid: 2               # pooling grid for feature: grid
  input_height: 128     # model input, a multiple of the patch size
  input_width: 128
  batch_size: 32        # frames per encoder pass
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
  calib_near_quantile: 0.25         # reward threshold: this quantile of near-pair similarity ...
  calib_success_near_quantile: 0.25 # calibrated success threshold: this quantile of near pairs ...
  calib_far_quantile: 0.99          # ... and never below this quantile of far-pair similarity

distance:               # the distance embedding of frames (image mode; minav_core/distance.py)
  dim: 32               # embedded size per frame (0 = off: train on the encoder's features)
  steps: 40000          # expectile-TD steps
  width: 256            # MLP width
  batch_size: 256
  lr: 0.0003            # Adam learning rate
  tau: 0.005            # Polyak rate of the target embedding
  expectile: 0.95       # > 0.5: values follow the best recorded futures
  gamma: 0.99           # discount, and p of the geometric future goals
  seed: 0

map:                    # the pose-graph map of the recorded frames and the run-time localizer
  closure_similarity: 0.9  # loop closure: frame pairs this similar (centred cosine) ...
  closure_verify: 0.8  # ... whose step neighbours stay this similar
  closure_window: 1     # ... over this many steps on both sides
  closure_min_gap: 20   # frames of one episode closer in time never close
  closure_support: 1    # ... confirmed by this many closures nearby whose odometry motion agrees
  closure_support_window: 60  # ... within this many steps
  closure_support_move: 1.0   # ... from views this many metres ...
  closure_support_turn_deg: 90.0  # ... or degrees apart
  closure_support_tolerance: 0.3  # ... agreeing this well (metres and rad)
  closure_sigma: 0.3    # closure scale in the robust (Cauchy) loss, metres and rad ...
  closure_sigma_start: 10  # ... annealed from this scale by factors of about 3
  odometry_sigma_m: 0.02  # odometry residuals' scale per step: metres on dx and dy ...
  odometry_sigma_rad: 0.03  # ... rad on dyaw ...
  odometry_sigma_turn: 0.2  # ... plus this share of the step's turn (wheel odometry spins worst)
  odometry_bias_sigma_rad: 0.005  # the map estimates the odometer's yaw-rate bias: about this size, rad per step ...
  odometry_bias_walk_rad: 0.0  # ... drifting about this much per step (0: no calibration; 0.0004 the spec's) ...
  odometry_turn_scale_sigma: 0.05  # ... and per track a scale error of the turn of about this size
  solver: gauss_newton  # lbfgs | gauss_newton (sparse normal equations)
  iterations: 100       # solver steps at each closure scale
  top_k: 10             # localizer: similar recorded frames considered per step
  gate: 1.0             # localizer: metres from the odometry prediction a correction may lie
  gain: 0.3             # localizer: share of the difference corrected per step ...
  correction_temperature: 0.05  # ... toward the candidates in the gate, averaged by softmax(cosine / this)
  max_misses: 4         # localizer: steps without a correction before restarting from retrieval
  goal_candidates: 10   # goal images: similar frames re-ranked by embedding + thumbnail
  goal_thumbnail_weight: 1.0  # goal images: the thumbnail cosine's weight beside the embedding's
  goal_average_radius: 1.0    # goal images: average candidates this close to the best, m
  goal_average_temperature: 0.05  # goal images: softmax temperature of that average
  thumbnail_size: 8     # pixels per side of the frames' thumbnails
  lookahead: 0.75       # waypoints: the goal this far along the map's path, m (0: off)
  link: 0.3             # waypoints: map frames this close (m) join the path graph

train:
  mode: map             # map (map poses, localized) | image (the paper's) | state (diagnostic)
  reward: map           # map (with mode map) | similarity (image mode) | ground_truth
  history: 8            # stacked frames per state (4 s at 2 Hz)
  reward_history: 4     # similarity reward / success proxy: the newest min(this, history) frames
  steps: 10000          # gradient steps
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
  threads: 1            # torch CPU threads per stage process
  gamma: 0.99
  n_step: 4             # TD targets over this many recorded steps
  tau: 0.02            # Polyak rate of the target networks
  policy_noise: 0.2
  noise_clip: 0.5
  policy_freq: 2
  critics: 2            # Q networks; targets and the choice take their minimum
  actor_loss: raw       # raw: the paper's -Q + bc_lambda BC | normalized: TD3+BC's
  bc_lambda: 0.001
  saturation_penalty: 0.01 # weight of a hinge on the actor's pre-tanh beyond saturation_knee ...
  saturation_knee: 2.0  # ... (tanh(2) = 0.964): keeps the actor where Q still moves it
  alpha: 2.5
  actor_last_init: 0.001
  candidates: 256       # run-time choice among the actor's and this many random actions
  choice_tie_steps: 1.0 # ... the fastest within this many steps of the best (0: argmax)
  choice_tie_break: auto  # forward | toward_goal | auto (toward the goal on pose states)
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
  steps: 1000           # FQE steps per checkpoint, each from a copy of the anchor
  anchor_steps: 2000    # steps of the shared anchor fit to the mixture of all checkpoints
  batch_size: 64
  hidden: 256
  layers: 2
  lr: 0.001
  tau: 0.3              # fast FQE target: values must propagate in few steps
  members: 8           # independent FQE fits side by side, scores averaged
  start_states: 512     # scored start states: episode-start frames
  eval_goals: 64        # scored goals: uniform from the valid goal set
  future_goals: 0.5     # fitting goals: this share from the geometric future
  measure_sr: false     # fqe-audit: evaluate every checkpoint in simulation (Spearman FQE vs SR)
  sr_task_sets: 1       # measure_sr: 200-episode task sets per checkpoint
  seed: 0

arrival:                # how the shipped policy decides it has arrived (written into the artifact)
  rule: map_and_similarity  # map | similarity | map_and_similarity
  distance: 0.5         # metres between its map pose and the goal image's place
  heading_deg: 45.0     # heading difference, degrees

unblock:                # a held robot slides along the obstacle (written into the artifact)
  enabled: true         # when its odometry shows the commanded forward motion did not happen
  progress: 0.3         # held: less than this share of the commanded forward step

pursuit:                # the learning-free baseline: pure pursuit along the same waypoints
  speed: 1.0            # share of robot.vx_max
  turn_gain: 1.5        # yaw rate per radian of bearing to the waypoint, 1/s
  turn_in_place_deg: 60.0  # turn on the spot when the waypoint lies this far off the heading

evaluate:
  goals: 40             # goal poses; x starts = 200 episodes
  starts: 5
  max_steps: auto       # steps per episode (auto: 40 / 60 / 80 in simple / standard / complex)
  compare_steps: 80     # the same episodes also scored at this limit
  min_start_distance: 1.0
  success_distance: 0.5
  success_heading_deg: 45.0
  goal_clearance: 0.35  # goal poses this far from walls and obstacles, metres
  baselines: true
  baseline_episodes: 50 # random and BC run the first this many episodes (0: all)
  batch: 25
  seed: 1000            # the tuning task set (every default is chosen on it)
  heldout_seed: 424242  # the held-out task set of the headline (never used to choose anything)
  heldout: true

ingest:                 # real-robot logs imported as trajectory shards (see README "Real robot")
  shards: {}            # name: {source}: ROS 1/2 bags or frame folders (stage ingest@<name>)
  image_topic: /camera/image_raw   # sensor_msgs/Image or CompressedImage
  command_topic: /cmd_vel          # geometry_msgs/Twist or TwistStamped
  match_tolerance: 0.1  # seconds between a policy tick and its frame (< half a period)
  max_gap: 1.0          # seconds of command silence that end an episode
  min_episode_steps: 8  # shorter runs between gaps are dropped
  fit: center_crop      # center_crop | stretch: how frames reach camera width x height
  bad_frames: skip      # skip | stop: an undecodable frame is dropped and counted (its tick ends the episode), or stops
  frames_dir: frames    # folder import: <timestamp_ns>.png/.jpg
  commands_csv: commands.csv  # folder import: t (s) or t_ns, vx, vy, wz
  odometry_topic: /odom # nav_msgs/Odometry; a bag without it: /tf transforms ...
  odometry_frame: odom  # ... from this frame ...
  base_frame: base_link # ... to this one
  odometry_csv: odometry.csv  # folder import, optional: t (s) or t_ns, x, y (m), yaw (rad)

ros2:                   # live ROS 2 topics for collect-robot and navigate --robot ros2
  image_topic: /camera/image_raw
  image_type: raw       # raw | compressed
  command_topic: /cmd_vel
  command_type: twist   # twist | twist_stamped (Jazzy's diff_drive_controller)
  command_frame_id: base_link  # twist_stamped: header.frame_id
  guard_type: laserscan # laserscan | pointcloud2 | none (unguarded: only when you mean it; warns)
  scan_topic: /scan     # the guard's LaserScan or PointCloud2 (never the policy)
  scan_yaw_deg: 0.0     # scanner zero angle from the robot's forward axis
  scan_x_offset: 0.0    # scanner ahead of the body centre, metres
  cloud_z_min: -0.1     # pointcloud2: obstacle points between these heights in the sensor frame, metres
  cloud_z_max: 0.5
  cloud_range_min: 0.0  # pointcloud2: closer points are the robot's own body, metres
  sensor_timeout: 1.0   # seconds: older frames or scans stop the robot
  odometry_topic: /odom # nav_msgs/Odometry (null: none; map-mode policies need it)
  node_name: minav
  python: null          # the ROS 2 Python (Humble 3.10, Jazzy 3.12): rclpy in a bridge process; null: in-process
