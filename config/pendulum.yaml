# Torque-limited pendulum: ROS 2 parameters for sim_node, planner_node and nmpc_node.
# State order: [hinge, hinge_dot] = [theta (rad, 0 = hanging down), rate]. |tau| <= 3 N m < m g l: it must pump.
/**:
  ros__parameters:
    robot: pendulum
    mjcf: models/pendulum.xml

sim_node:
  ros__parameters:
    real_time_factor: 1.0
    publish_rate: 100.0
    command_timeout: 0.5
    initial_qpos: [0.0]
    initial_qvel: [0.0]

# Swing-up to upright in 4 s, min ∫tau² dt.
planner_node:
  ros__parameters:
    method: hermite_simpson
    knots: 60
    horizon: 4.0
    start: [0.0, 0.0]
    goal: [3.141592653589793, 0.0]
    R: [1.0]
