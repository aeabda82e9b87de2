# Cart-pole (the reference robot): ROS 2 parameters for sim_node, planner_node and nmpc_node.
# State order: [slider, hinge, slider_dot, hinge_dot] = [x (m), theta (rad, 0 = hanging down), rates].
/**:
  ros__parameters:
    robot: cartpole
    mjcf: models/cartpole.xml

sim_node:
  ros__parameters:
    real_time_factor: 1.0
    publish_rate: 100.0
    command_timeout: 0.5
    initial_qpos: [0.0, 0.0]
    initial_qvel: [0.0, 0.0]
