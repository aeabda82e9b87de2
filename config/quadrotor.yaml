# Planar quadrotor: ROS 2 parameters for sim_node, planner_node and nmpc_node.
# State order: [x, z, theta, x_dot, z_dot, theta_dot] (m, m, rad; theta tilts thrust towards +x).
/**:
  ros__parameters:
    robot: quadrotor
    mjcf: models/quadrotor.xml

sim_node:
  ros__parameters:
    real_time_factor: 1.0
    publish_rate: 100.0
    command_timeout: 0.5
    initial_qpos: [0.0, 1.0, 0.0]
    initial_qvel: [0.0, 0.0, 0.0]

# Aggressive point-to-point: from hover at (0, 1) to hover at (1, 1) with a full flip (theta 0 -> 2 pi)
# in 2 s, staying above z = 0.2 m; min ∫|u|² dt.
planner_node:
  ros__parameters:
    method: hermite_simpson
    knots: 60
    horizon: 2.0
    start: [0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
    goal: [1.0, 1.0, 6.283185307179586, 0.0, 0.0, 0.0]
    state_lower: [-.inf, 0.2, -.inf, -.inf, -.inf, -.inf]
    R: [1.0, 1.0]
