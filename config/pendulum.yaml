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

# NMPC to upright (multiple shooting, RK4, 3 s horizon), and the fallback of `mode: lqr_tree` outside the
# tree's funnels (`nmpc-ros launch --robot pendulum --mode lqr_tree --tree TREE`).
nmpc_node:
  ros__parameters:
    mode: setpoint
    rate: 100.0
    horizon_steps: 60
    dt: 0.05
    setpoint: [3.141592653589793, 0.0]
    Q: [10.0, 1.0]
    R: [0.1]
    Qf: [100.0, 10.0]
    solver: fatrop          # not JIT-compiled: ~5 ms warm on this machine, enough for a fallback
    solver_options:
      fatrop:
        fatrop:
          max_iter: 200
    wrap_angles: [hinge]
    state_timeout: 0.2
    tree_file: ''

# Read by `nmpc-ros launch` only: the summary times when |hinge - goal| < tolerance for good.
nmpc_ros_launch:
  ros__parameters:
    watch: hinge
    tolerance: 0.05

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
