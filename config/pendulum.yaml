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

# NMPC swing-up and balance (multiple shooting, RK4): N = 50 steps of 0.06 s (3 s, long enough to see that
# pumping pays), Q on the error to upright; track and tvlqr follow the planner's 4 s swing-up instead;
# lqr_tree (`--mode lqr_tree --tree TREE`) falls back to this NMPC outside the tree's funnels.
nmpc_node:
  ros__parameters:
    mode: setpoint
    rate: 50.0
    horizon_steps: 50
    dt: 0.06
    setpoint: [3.141592653589793, 0.0]
    Q: [10.0, 0.1]
    R: [0.1]
    Qf: [100.0, 1.0]
    solver: ipopt
    solver_options:
      ipopt:
        ipopt:
          max_iter: 50
    wrap_angles: [hinge]
    state_timeout: 0.2
    tvlqr_Q: [10.0, 1.0]
    tvlqr_R: [0.1]
    plan_horizon: 4.0
    tree_file: ''

# Read by `nmpc-ros launch` only: settled when upright and still; success if within 6 s and held 3 s.
nmpc_ros_launch:
  ros__parameters:
    watch: [hinge, hinge_dot]
    tolerance: [0.05, 0.1]
    settle_within: 6.0
    hold: 3.0

# Read by `nmpc-ros roa` and `nmpc-ros lqr-tree`: the goal LQR, its simulated checks, the tree's box.
nmpc_ros_verification:
  ros__parameters:
    goal: [3.141592653589793, 0.0]
    Q: [10.0, 1.0]
    R: [15.0]
    wrap_angles: [hinge]
    control_dt: 0.005
    settle_time: 4.0
    tolerance: 0.01
    box_lower: [-3.141592653589793, -8.0]
    box_upper: [3.141592653589793, 8.0]
    tree_horizon: 4.0
    tree_knots: 60
