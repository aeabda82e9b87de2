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

# Swing-up (Kelly 2017): move d = 1 m and invert in T = 2 s, |u| <= 20 N (MJCF), |x| <= 2 m, min ∫u² dt.
planner_node:
  ros__parameters:
    method: hermite_simpson
    knots: 50
    horizon: 2.0
    start: [0.0, 0.0, 0.0, 0.0]
    goal: [1.0, 3.141592653589793, 0.0, 0.0]
    state_lower: [-2.0, -.inf, -.inf, -.inf]
    state_upper: [2.0, .inf, .inf, .inf]
    R: [1.0]
    solver: ipopt
    trajectory_samples: 201   # ~/trajectory resampled every 10 ms through the method's interpolation

# NMPC (multiple shooting, RK4): N = 40 steps of 0.05 s, Q on the error to the setpoint, terminal 10 Q.
nmpc_node:
  ros__parameters:
    mode: setpoint
    rate: 50.0
    horizon_steps: 40
    dt: 0.05
    setpoint: [0.0, 3.141592653589793, 0.0, 0.0]
    state_lower: [-2.0, -.inf, -.inf, -.inf]
    state_upper: [2.0, .inf, .inf, .inf]
    Q: [10.0, 10.0, 0.1, 0.1]
    R: [0.01]
    Qf: [100.0, 100.0, 1.0, 1.0]
    # rti_split: one SQP step a period, prepared before the state comes (it waits for one condensed QP, ~0.5 ms):
    # it holds the rate on a busy machine. fatrop (a full solve each period, ~3-10 ms, in a child process) is the
    # converged alternative: --set nmpc_node.solver=fatrop
    solver: rti_split
    solver_options:        # per solver: the CasADi nlpsol options used when that solver is chosen
      fatrop:
        jit: true          # compiled NLP functions, cached (nmpc_ros/solvers.py); `make setup` compiles them
        compiler: shell
        jit_options:
          flags: [-O1]
        fatrop:
          max_iter: 50
      ipopt:
        ipopt:
          max_iter: 100
      rti_split:           # its preparation and recovery functions compiled likewise (control/rti.py)
        jit: true
        compiler: shell
        jit_options:
          flags: [-O1]
      codegen:             # the RTI step generated to C (nmpc_ros/codegen), compiled once and cached
        cflags: [-O2]
    wrap_angles: [hinge]
    state_timeout: 0.2
    tvlqr_Q: [10.0, 10.0, 1.0, 1.0]
    tvlqr_R: [0.1]
    plan_horizon: 2.0

# Read by `nmpc-ros launch` only: settled when |hinge - goal| < 0.05 for good; success if within 5 s and held 3 s.
nmpc_ros_launch:
  ros__parameters:
    watch: [hinge]
    tolerance: [0.05]
    settle_within: 5.0
    hold: 3.0

# Read by `nmpc-ros roa`: the goal LQR at the upright and its simulated checks.
nmpc_ros_verification:
  ros__parameters:
    goal: [0.0, 3.141592653589793, 0.0, 0.0]
    Q: [10.0, 10.0, 1.0, 1.0]
    R: [0.1]
    wrap_angles: [hinge]
    control_dt: 0.005
    settle_time: 6.0
    tolerance: 0.01
