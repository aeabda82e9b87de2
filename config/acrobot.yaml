# Acrobot (Spong's two-link, elbow actuated): ROS 2 parameters for sim_node, planner_node and nmpc_node.
# State order: [shoulder, elbow, shoulder_dot, elbow_dot] (rad; shoulder 0 = hanging down, elbow 0 = in line).
/**:
  ros__parameters:
    robot: acrobot
    mjcf: models/acrobot.xml

sim_node:
  ros__parameters:
    real_time_factor: 1.0
    publish_rate: 100.0
    command_timeout: 0.5
    initial_qpos: [0.0, 0.0]
    initial_qvel: [0.0, 0.0]

# Swing-up from hanging at rest to upright (shoulder pi, elbow 0) in 3 s, min ∫tau² dt.
planner_node:
  ros__parameters:
    method: hermite_simpson
    knots: 60
    horizon: 3.0
    start: [0.0, 0.0, 0.0, 0.0]
    goal: [3.141592653589793, 0.0, 0.0, 0.0]
    R: [1.0]

# NMPC swing-up and balance (multiple shooting, RK4): N = 60 steps of 0.05 s (3 s: a whole swing-up fits
# in the horizon), Q on the error to upright, terminal 10 Q. track and tvlqr follow the planner's swing-up.
nmpc_node:
  ros__parameters:
    mode: tvlqr             # NMPC (--mode setpoint) swings it up in the core, but its 60-knot solves (~16-20 ms here) miss 50 Hz over DDS
    rate: 50.0
    horizon_steps: 60
    dt: 0.05
    setpoint: [3.141592653589793, 0.0, 0.0, 0.0]
    Q: [10.0, 10.0, 0.1, 0.1]
    R: [0.01]
    Qf: [100.0, 100.0, 1.0, 1.0]
    solver: fatrop
    solver_options:        # compiled (JIT, cached; `make run ROBOT=acrobot` compiles it first, ~30 s once)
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
    wrap_angles: [shoulder, elbow]
    state_timeout: 0.2
    tvlqr_Q: [10.0, 10.0, 1.0, 1.0]
    tvlqr_R: [1.0]          # R = 0.1: gains that saturate the elbow and lose the swing
    plan_horizon: 3.0

# Read by `nmpc-ros launch` only: settled when both links are upright within 0.05 rad; success if within
# 6 s and held 3 s.
nmpc_ros_launch:
  ros__parameters:
    watch: [shoulder, elbow]
    tolerance: [0.05, 0.05]
    settle_within: 6.0
    hold: 3.0
