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

# NMPC tracking the planner's swing-up (multiple shooting, RK4): N = 20 steps of 0.05 s (1 s ahead: the plan
# carries the global swing, the NMPC corrects locally), Q on the error to the plan, terminal 10 Q; after
# the plan's 3 s it holds the upright. Chosen by measurement (core: test/test_robot_control.py; over DDS:
# `nmpc-ros launch --robot acrobot`, loads 2-5 on 2 cores), each nominal, links 0.9x / 1.1x, and a push:
# - track, fatrop + JIT, N = 20: all succeed in the core and over DDS (median solve 3.4-8 ms, p95 7-20 ms);
#   N = 15: settles too, but 0.9x takes 4.5 s and a push 2-3 s to recover (N = 20: 3.0 s, 1.1-1.6 s).
# - tvlqr (the former mode): nominal and 1.1x; 0.9x (core and DDS), 0.85x or a 3 N push on link2 while
#   balancing lose it (the plan saturates the elbow, |u| = 6 N m; a plan bounded to 5 N m loses even nominal).
# - rti (one SQP step per period; codegen runs the same step compiled): track with N = 10, 15, 20 and two
#   weightings passes at most one of nominal / 0.9x / 1.1x each (diverging iterates; N = 20 with 3 SQP
#   iterations and 1000 QP iterations: none), setpoint N = 60 none. rti_split (the same step, split) fails
#   track N = 20 nominal over DDS likewise: its iterates diverge until condensing overflows (every step
#   then keeps the previous solution, within the torque limit), and the acrobot does not settle.
# - setpoint (NMPC to upright, no plan) needs N = 60 to see the swing (60 x 0.05 s); over DDS its fatrop
#   solves (18-22 ms median, 166-200 ms p95, 17-19 Hz at load 2.6-4.8) miss 50 Hz; it does not settle.
#   With this file's N = 20 it does not swing up even in the core.
# The fatrop solve runs in a child process and is abandoned after state_timeout (solver_process.py).
nmpc_node:
  ros__parameters:
    mode: track
    rate: 50.0
    horizon_steps: 20
    dt: 0.05
    setpoint: [3.141592653589793, 0.0, 0.0, 0.0]
    Q: [10.0, 10.0, 0.1, 0.1]
    R: [0.01]
    Qf: [100.0, 100.0, 1.0, 1.0]
    solver: fatrop
    solver_options:        # JIT, cached: `make run ROBOT=acrobot` compiles it first (18 s once, load 2)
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
