# Differential-drive base (unicycle model): ROS 2 parameters for sim_node, planner_node and nmpc_node.
# State order: [x, y, theta] (m, m, rad; theta continuous), control [v, omega] (m/s, rad/s).
/**:
  ros__parameters:
    robot: diffdrive
    mjcf: models/diffdrive.xml

sim_node:
  ros__parameters:
    real_time_factor: 1.0
    publish_rate: 100.0
    command_timeout: 0.5
    initial_pose: [0.0, 0.0, 0.7853981633974483]   # facing the figure-eight's first direction

# A figure-eight 2 m x 1 m in 20 s by differential flatness, |v| <= 0.5 m/s, |omega| <= 2.5 rad/s.
planner_node:
  ros__parameters:
    method: flatness
    path: figure_eight
    path_size: [2.0, 1.0]
    knots: 200
    horizon: 20.0
    start: [0.0, 0.0, 0.7853981633974483]
    goal: [0.0, 0.0, 0.7853981633974483]   # a goal state, for the optimizing methods
    control_lower: [-0.5, -2.5]
    control_upper: [0.5, 2.5]
    R: [1.0, 1.0]
    trajectory_samples: 2001   # ~/trajectory every 10 ms

# NMPC along the plan: N = 20 steps of 0.1 s, Q on the pose error, R on the deviation from the plan's v, omega.
nmpc_node:
  ros__parameters:
    mode: track
    rate: 20.0
    horizon_steps: 20
    dt: 0.1
    setpoint: [0.0, 0.0, 0.7853981633974483]
    Q: [200.0, 200.0, 20.0]
    R: [0.1, 0.1]
    Qf: [200.0, 200.0, 20.0]
    solver: ipopt
    solver_options:
      ipopt:
        ipopt:
          max_iter: 50
    wrap_angles: [theta]
    state_timeout: 0.2
    plan_horizon: 20.0

# Read by `nmpc-ros launch` only: the summary times when |x - goal| < tolerance for good (the figure-eight
# ends where it starts) and, for this robot, adds the tracking errors and draws the x-y path.
nmpc_ros_launch:
  ros__parameters:
    watch: [x]
    tolerance: [0.05]
