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
    hold_until_command: true   # held at the start until the controller commands (it would fall meanwhile)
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

# TVLQR along the planner's flip (tvlqr, the default: no solve, so CPU load cannot delay it), or NMPC (track:
# N = 25 steps of 0.04 s, Q on the error to the plan, R on the deviation from the plan's thrusts; ~1 ms
# compiled solves, but a solve delayed by 100 ms mid-flip loses it). After the plan, the goal's hover is held.
nmpc_node:
  ros__parameters:
    mode: tvlqr
    rate: 50.0
    horizon_steps: 25
    dt: 0.04
    setpoint: [1.0, 1.0, 6.283185307179586, 0.0, 0.0, 0.0]
    state_lower: [-.inf, 0.2, -.inf, -.inf, -.inf, -.inf]
    Q: [50.0, 50.0, 10.0, 1.0, 1.0, 0.1]
    R: [0.1, 0.1]
    Qf: [100.0, 100.0, 20.0, 2.0, 2.0, 0.2]
    solver: fatrop
    solver_options:        # compiled (JIT, cached): a flip at ~20 rad/s leaves no time for slow solves
      fatrop:
        jit: true
        compiler: shell
        jit_options:
          flags: [-O1]
        fatrop:
          max_iter: 50
      ipopt:
        ipopt:
          max_iter: 50
    wrap_angles: [theta]
    state_timeout: 0.2
    tvlqr_Q: [50.0, 300.0, 10.0, 5.0, 10.0, 1.0]   # z stiff: a 15 % heavier body sags 3 cm, not 7
    tvlqr_R: [1.0, 1.0]      # lower gains than R = 0.1, which chatter at 50 Hz (pitch inertia 2.5e-3 kg m^2)
    plan_horizon: 2.0

# Read by `nmpc-ros launch` only: settled in hover at the goal (position within 5 cm, upright within 0.1 rad);
# success if within 5 s and held 2 s. Also reported: the lowest z and the position error along the flip.
nmpc_ros_launch:
  ros__parameters:
    watch: [x, z, theta]
    tolerance: [0.05, 0.05, 0.1]
    settle_within: 5.0
    hold: 2.0
    track_states: [x, z]
    report_min: [z]
