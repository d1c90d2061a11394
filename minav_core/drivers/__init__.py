"""Live robots: a driver turns a camera, a velocity base and a range sensor into the `Robot` interface.

- `base`: the small protocols a middleware adapter implements (Camera, VelocityBase, RangeSensor, Clock).
- `robot`: `DriverRobot`, the `Robot` protocol with the simulator's smoothing filter and collision guard.
- `collect`: exploration-noise collection through any `Robot` -> a trajectory shard.
- `ros2`: the ROS 2 adapter (rclpy imported only when connecting); `ros2_io`: its pure message
  handling and latest-message state, which the in-process node and the bridge both feed.
- `rclpy_side`: the rclpy node (standard library only) and the bridge process that runs it under
  the robot's Python; `bridge`: minav's end of it (`ros2.python`).
- `navigate`: the deployment loop (frame, policy, command) over any `Robot`.
"""
