# Planar lunar lander: ROS 2 parameters for sim_node, planner_node and nmpc_node.
# State order: [x, z, theta, x_dot, z_dot, theta_dot]; controls [main thrust (N), attitude torque (N m)].
/**:
  ros__parameters:
    robot: lander
    mjcf: models/lander.xml

sim_node:
  ros__parameters:
    real_time_factor: 1.0
    publish_rate: 100.0
    command_timeout: 0.5
    hold_until_command: true   # held at the start until the controller commands (it would fall meanwhile)
    initial_qpos: [-5.0, 10.0, 0.0]
    initial_qvel: [1.0, -0.5, 0.0]

# Minimum-fuel soft landing on the pad at x = 0 with a free final time: touch down upright at rest,
# never below the ground. Fuel = ∫ main thrust dt (plus a small torque penalty for a unique attitude plan).
planner_node:
  ros__parameters:
    method: hermite_simpson
    knots: 60
    free_final_time: true      # T is optimized within time_bounds (initial guess: their middle)
    horizon: 10.0              # used by requests with free_final_time: false
    time_bounds: [2.0, 40.0]
    start: [-5.0, 10.0, 0.0, 1.0, -0.5, 0.0]
    goal: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    state_lower: [-.inf, 0.0, -1.0, -.inf, -.inf, -.inf]
    state_upper: [.inf, .inf, 1.0, .inf, .inf, .inf]
    fuel: [1.0, 0.0]
    R: [0.0, 0.1]
    control_upper: [2.7, 0.45]   # 90 % of the engines: the closed loop keeps a margin to correct with

# TVLQR along the minimum-fuel landing planned with a free final time (plan_horizon 0), or NMPC tracking
# (track: N = 25 steps of 0.1 s); after touchdown the pad's hover thrust is held (the ground has no contact).
nmpc_node:
  ros__parameters:
    mode: tvlqr
    rate: 50.0
    horizon_steps: 25
    dt: 0.1
    setpoint: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    Q: [10.0, 300.0, 100.0, 1.0, 50.0, 10.0]
    R: [0.1, 0.1]
    Qf: [20.0, 600.0, 200.0, 2.0, 100.0, 20.0]
    solver: ipopt
    solver_options:
      ipopt:
        ipopt:
          max_iter: 50
    wrap_angles: [theta]
    state_timeout: 0.2
    tvlqr_Q: [10.0, 300.0, 100.0, 1.0, 50.0, 10.0]   # height, sink rate and attitude first: a soft upright touchdown
    tvlqr_R: [0.1, 0.1]
    plan_horizon: 0.0

# Read by `nmpc-ros launch` only: judged at touchdown (the body's centre within 1 cm of the pad's height):
# landed if within 0.2 m of the pad, within 0.1 rad of upright and slower than 0.3 m/s vertically.
# Fuel: ∫ main thrust dt of the closed loop until touchdown against the plan's optimum.
nmpc_ros_launch:
  ros__parameters:
    watch: [x, theta, z_dot]
    tolerance: [0.2, 0.1, 0.3]
    touchdown: z
    touchdown_height: 0.01
    fuel: [1.0, 0.0]
    track_states: [x, z]
