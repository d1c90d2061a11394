# MINav pipeline. `dvc repro` runs it on params.yaml; `dvc exp run -S key=value` compares.
# Commands run Python through stages/python: the interpreter of the dvc that runs them.
stages:
  check-params:
    # the whole params.yaml (every section and key) validated before anything else runs: every
    # stage depends on its output, so a typo stops `dvc repro` with one line and DVC deletes no
    # stage's outputs; the output is the same while the params validate, so it reruns nothing
    cmd: stages/python -m stages.cli check-params
    deps:
      - params.yaml
      - minav_core/config.py
      - minav_core/sim/maps.py
      - minav_core/sim/layouts.py
      - minav_core/sim/cells.py
      - stages/check_params.py
    outs:
      - data/params_valid.json:
          cache: false
          persist: true  # a failed check leaves it (and so everything downstream) as it was

  starts:
    # each shard's start pose (the drive replayed without frames, seconds): a shard reruns only
    # where its own start file changes, so adding a shard leaves the others as they are
    cmd: stages/python -m stages.cli starts
    deps:
      - data/params_valid.json
      - minav_core/sim
      - minav_core/noise.py
      - minav_core/collect.py
      - stages/starts.py
    params:
      - world
      - robot
      - collect
    outs:
      - data/starts

  collect:
    foreach: ${collect.shards}  # a mapping name -> {seed, minutes}: the stages are collect@<name>
    do:
      # seed and minutes in the command: changing one shard's entry reruns only that shard
      cmd: stages/python -m stages.cli collect ${key} --seed ${item.seed} --minutes ${item.minutes}
      deps:
        - data/params_valid.json
        - data/starts/${key}.json
        - minav_core/sim
        - minav_core/noise.py
        - minav_core/collect.py
        - minav_core/store.py
        - minav_core/shard_check.py
        - stages/collect.py
      params:
        - world
        - camera
        - robot
        - odometer
        - collect.episode_steps
        - collect.episode_start
        - collect.noise
        - collect.beta
        - collect.ou_theta
        - collect.ou_sigma
        - collect.frame_chunk
      outs:
        - data/traj/${key}.zarr

  ingest:
    # real-robot logs (ROS bags or frame folders) -> the same trajectory shards, without pose
    foreach: ${ingest.shards}  # name -> {source}: ingest@<name>
    do:
      cmd: stages/python -m stages.cli ingest ${item.source} --name ${key}
      deps:
        - data/params_valid.json
        - ${item.source}
        - minav_core/importers
        - minav_core/store.py
        - minav_core/shard_check.py
        - stages/ingest.py
      params:
        - camera.width
        - camera.height
        - robot.vx_max
        - robot.vy_max
        - robot.w_max
        - robot.control_hz
        - collect.frame_chunk
        - ingest.image_topic
        - ingest.command_topic
        - ingest.match_tolerance
        - ingest.max_gap
        - ingest.min_episode_steps
        - ingest.fit
        - ingest.bad_frames
        - ingest.frames_dir
        - ingest.commands_csv
        - ingest.odometry_topic
        - ingest.odometry_frame
        - ingest.base_frame
        - ingest.odometry_csv
      outs:
        - data/traj/${key}.zarr:
            persist: true  # written atomically by the importer: a failed re-import keeps the last shard

  coverage:
    cmd: stages/python -m stages.cli coverage
    deps:
      - data/params_valid.json
      - data/traj
      - minav_core/coverage.py
      - minav_core/sim/draw.py
      - minav_core/figures.py
      - stages/coverage.py
    params:
      - collect.shards
      - ingest.shards
      - world
    metrics:
      - metrics/collect.json:
          cache: false
    plots:
      - plots/collect_trajectories.png:
          cache: false

  encode:
    foreach: ${collect.shards}
    do:
      cmd: stages/python -m stages.cli encode ${key}
      deps:
        - data/params_valid.json
        - data/traj/${key}.zarr
        - minav_core/encoders
        - minav_core/device.py
        - minav_core/assets/sim_encoder  # the shipped encoder: new weights re-encode
        - minav_core/store.py
        - minav_core/shard_check.py
        - minav_core/encode_shard.py
        - stages/encode.py
      params:
        - encode
      outs:
        - data/emb/${key}.zarr

  encode-real:
    # the encode stage for imported shards (DVC cannot iterate over two lists in one stage)
    foreach: ${ingest.shards}
    do:
      cmd: stages/python -m stages.cli encode ${key}
      deps:
        - data/params_valid.json
        - data/traj/${key}.zarr
        - minav_core/encoders
        - minav_core/device.py
        - minav_core/assets/sim_encoder  # the shipped encoder: new weights re-encode
        - minav_core/store.py
        - minav_core/shard_check.py
        - minav_core/encode_shard.py
        - stages/encode.py
      params:
        - encode
      outs:
        - data/emb/${key}.zarr

  filter-goals:
    cmd: stages/python -m stages.cli filter-goals
    deps:
      - data/params_valid.json
      - data/emb
      - data/traj
      - minav_core/goals.py
      - minav_core/shard_dims.py
      - stages/filter_goals.py
    params:
      - collect.shards
      - ingest.shards
      - filter_goals
      - evaluate.success_distance
      - evaluate.success_heading_deg
    outs:
      - data/goals
    metrics:
      - metrics/goals.json:
          cache: false
    plots:
      - plots/ssd_hist.png:
          cache: false
      - plots/ssd_extremes.png:
          cache: false

  distance:
    # the distance embedding of frames (label-free): train reads features through it
    cmd: stages/python -m stages.cli distance
    deps:
      - data/params_valid.json
      - data/emb
      - data/traj
      - data/goals
      - minav_core/dataset.py
      - minav_core/distance.py
      - minav_core/device.py
      - minav_core/policy.py
      - stages/distance.py
    params:
      - collect.shards
      - ingest.shards
      - distance
      - train.mode
      - train.reward
      - train.gt_distance
      - train.gt_heading_deg
      - train.device
      - train.precision
      - train.threads
    outs:
      - data/distance
    metrics:
      - metrics/distance.json:
          cache: false

  map:
    # the pose-graph map of the recorded frames (odometry + visual loop closures): train.mode map
    cmd: stages/python -m stages.cli map
    deps:
      - data/params_valid.json
      - data/emb
      - data/traj
      - data/goals
      - minav_core/dataset.py
      - minav_core/posegraph.py
      - minav_core/thumbnails.py
      - stages/map.py
    params:
      - collect.shards
      - ingest.shards
      - map.closure_similarity
      - map.closure_verify
      - map.closure_window
      - map.closure_min_gap
      - map.closure_sigma
      - map.closure_support
      - map.closure_support_window
      - map.closure_support_move
      - map.closure_support_turn_deg
      - map.closure_support_tolerance
      - map.closure_sigma_start
      - map.odometry_sigma_m
      - map.odometry_sigma_rad
      - map.odometry_sigma_turn
      - map.odometry_bias_sigma_rad
      - map.odometry_bias_walk_rad
      - map.odometry_turn_scale_sigma
      - map.solver
      - map.iterations
      - map.thumbnail_size
    outs:
      - data/map
    metrics:
      - metrics/map.json:
          cache: false

  train:
    # the policy, and beside it (a process of its own) the behaviour-cloning baseline of the
    # evaluation table: same data, actor and goals, RL term off
    cmd: stages/python -m stages.cli train --with-bc
    deps:
      - data/params_valid.json
      - data/emb
      - data/traj
      - data/goals
      - data/distance
      - data/map
      - minav_core/dataset.py
      - minav_core/relabel.py
      - minav_core/td3bc.py
      - minav_core/policy.py
      - minav_core/distance.py
      - minav_core/checkpoint.py
      - minav_core/artifact_config.py
      - minav_core/critic.py
      - minav_core/choice.py
      - minav_core/device.py
      - minav_core/checkpoint_set.py
      - stages/train.py
    params:
      - collect.shards
      - ingest.shards
      - train
      - robot               # the artifact carries the robot, the camera and the frame fit it runs with
      - camera
      - ingest.fit
    outs:
      - data/train/checkpoints
      - data/train_bc/checkpoints
    metrics:
      - metrics/train.json:
          cache: false
      - metrics/train_bc.json:
          cache: false
    plots:
      - dvclive/train/plots/metrics:
          x: step
          cache: false

  fqe-select:
    # scores the checkpoints on the offline data and chooses one; nothing here runs the simulator
    cmd: stages/python -m stages.cli fqe-select
    deps:
      - data/params_valid.json
      - data/train/checkpoints
      - data/emb
      - data/traj
      - data/goals
      - data/map
      - minav_core/fqe.py
      - minav_core/device.py
      - minav_core/checkpoint_set.py
      - minav_core/distance.py
      - minav_core/dataset.py
      - minav_core/relabel.py
      - minav_core/td3bc.py
      - minav_core/checkpoint.py
      - minav_core/artifact_config.py
      - minav_core/critic.py
      - minav_core/choice.py
      - minav_core/policy.py
      - minav_core/eval_runner.py  # FQE over the cores
      - minav_core/ship.py  # the choice's file
      - minav_core/figures.py
      - stages/fqe_select.py
    params:
      - collect.shards
      - ingest.shards
      - fqe.steps
      - fqe.anchor_steps
      - fqe.batch_size
      - fqe.hidden
      - fqe.layers
      - fqe.lr
      - fqe.tau
      - fqe.members
      - fqe.start_states
      - fqe.eval_goals
      - fqe.future_goals
      - fqe.seed
      - train
    outs:
      - data/select/choice.json
    metrics:
      - metrics/fqe.json:
          cache: false
    plots:
      - plots/fqe_scores.csv:
          x: step
          y: fqe_score
          cache: false
      - plots/fqe_scores.png:
          cache: false

  ship:
    # the chosen checkpoint -> the artifact, with the run-time settings (arrival, unblock, localizer, waypoints):
    # changing one re-ships (and re-evaluates) without retraining or re-running FQE
    cmd: stages/python -m stages.cli ship
    deps:
      - data/params_valid.json
      - data/select/choice.json
      - data/train/checkpoints
      - minav_core/ship.py
      - minav_core/checkpoint.py
      - minav_core/artifact_config.py
      - minav_core/checkpoint_set.py
      - minav_core/artifact.py
      - minav_core/atomic.py
      - minav_core/encoders
      - minav_core/assets/sim_encoder  # shipped inside the artifact (encoder/) when encode.model names it
      - stages/ship.py
    params:
      - arrival
      - unblock
      - map.top_k
      - map.gate
      - map.gain
      - map.correction_temperature
      - map.max_misses
      - map.lookahead
      - map.link
      - map.goal_candidates
      - map.goal_thumbnail_weight
      - map.goal_average_radius
      - map.goal_average_temperature
      - map.thumbnail_size
    outs:
      - data/select/policy

  fqe-audit:
    # with fqe.measure_sr, every checkpoint's success rate in the simulator against its FQE score
    # (a diagnostic nothing downstream reads); without, it measures nothing and says so
    cmd: stages/python -m stages.cli fqe-audit
    deps:
      - data/params_valid.json
      - data/select/choice.json
      - data/train/checkpoints
      - data/goals
      - minav_core/audit.py
      - minav_core/ship.py
      - minav_core/evaluate.py
      - minav_core/deploy.py
      - minav_core/unblock.py
      - minav_core/localize.py
      - minav_core/thumbnails.py
      - minav_core/waypoints.py
      - minav_core/posegraph.py
      - minav_core/navmetrics.py
      - minav_core/policy.py
      - minav_core/checkpoint.py
      - minav_core/artifact_config.py
      - minav_core/critic.py
      - minav_core/choice.py
      - minav_core/encoders
      - minav_core/artifact.py
      - minav_core/goals.py
      - minav_core/relabel.py
      - minav_core/arrival.py
      - minav_core/controllers.py
      - minav_core/sim
      - minav_core/eval_runner.py
      - minav_core/checkpoint_set.py
      - minav_core/figures.py
      - stages/fqe_audit.py
    params:
      - fqe.measure_sr
      - fqe.sr_task_sets
      - arrival
      - map
      - world
      - camera
      - robot
      - evaluate
      - odometer
      - encode.device
      - encode.batch_size
    metrics:
      - metrics/fqe_audit.json:
          cache: false
    plots:
      - plots/fqe_audit.csv:
          x: step
          y: success_rate
          cache: false
      - plots/fqe_vs_sr.png:
          cache: false

  evaluate:
    cmd: stages/python -m stages.cli evaluate
    deps:
      - data/params_valid.json
      - data/select/policy
      - data/train_bc/checkpoints
      - data/goals
      - minav_core/evaluate.py
      - minav_core/deploy.py
      - minav_core/unblock.py
      - minav_core/localize.py
      - minav_core/thumbnails.py
      - minav_core/waypoints.py
      - minav_core/posegraph.py
      - minav_core/navmetrics.py
      - minav_core/policy.py
      - minav_core/checkpoint.py
      - minav_core/artifact_config.py
      - minav_core/critic.py
      - minav_core/choice.py
      - minav_core/encoders
      - minav_core/artifact.py
      - minav_core/goals.py
      - minav_core/relabel.py
      - minav_core/arrival.py
      - minav_core/controllers.py
      - minav_core/sim
      - minav_core/eval_runner.py  # the policies' chunks over the cores
      - minav_core/checkpoint_set.py  # the BC baseline's last checkpoint
      - minav_core/figures.py
      - stages/evaluate.py
    params:
      - world
      - camera
      - robot
      - evaluate
      - pursuit
      - odometer
      - encode.device
      - encode.batch_size
    metrics:
      - metrics/eval.json:
          cache: false
    plots:
      - plots/eval_episodes.csv:
          cache: false
      - plots/eval_trajectories.png:
          cache: false

artifacts:
  minav-policy:
    path: data/select/policy
    type: model
    desc: FQE-selected MINav navigation policy (config.json + model.safetensors, its encoder in encoder/), shipped by `ship`
    labels:
      - image-goal-navigation
      - td3bc
    meta:
      format: minav-policy/1
      framework: pytorch
