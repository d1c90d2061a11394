# The robot profile: train on nothing but a real robot's imported logs (README "Real robot", step 2).
#
#   minav profile profiles/robot.yaml    # writes these keys into params.yaml (validated; comments kept)
#   dvc repro                            # ingest@<name>, encode-real@<name>, coverage, filter-goals, map, train, ...
#
# List your logs under ingest.shards (name: {source}), and set `robot` to the robot that recorded
# them. Map mode (the default train.mode) needs the logs' odometry (ingest.odometry_topic, or /tf).
collect:
  shards: {}              # no simulated shard: nothing of the simulator trains beside the robot's data
ingest:
  shards:                 # name: {source}: a ROS 2 bag directory, a ROS 1 .bag or a frames folder
    lab0: {source: bags/lab0}
  image_topic: /camera/image_raw/compressed
  command_topic: /cmd_vel
  odometry_topic: /odom
fqe:
  measure_sr: false       # fqe-audit: the simulator's success rate says nothing of a policy trained on another world
# (evaluate, run anyway, writes one line saying why it does not evaluate in the simulator)

# The robot, as the logs were driven (velocity ranges of the commands, the body's radius for the
# guard). A differential drive cannot move sideways: vy_max 0.
#   TurtleBot 4 (diff-drive, round, 0.34 m across):   vx_max 0.3, vy_max 0, w_max 1.0, radius 0.17
#   AgileX Limo (diff-drive, 0.32 x 0.22 m):          vx_max 0.5, vy_max 0, w_max 1.0, radius 0.2
#   Unitree Go2 (legged, 0.70 x 0.31 m, sways):       vx_max 0.5, vy_max 0.3, w_max 1.0, radius 0.4
#     radius: the footprint's circumscribed circle; on the robot its guard reads the LiDAR's
#     PointCloud2 (robot file: ros2.guard_type: pointcloud2, ros2.scan_topic: /utlidar/cloud)
robot:                    # here: a TurtleBot 4
  vx_max: 0.3
  vy_max: 0.0
  w_max: 1.0
  radius: 0.17
