"""The controller's parameters (nmpc_node's section of config/<robot>.yaml): schema, loading, and the
checks that need the robot model (sizes, names)."""
import numpy as np

from .. import config, problems
from ..config import Param, ParameterError, non_negative, one_of, positive, sections
from ..priority import NICE, REALTIME
from ..solvers import SOLVERS
from ..transcription import METHODS

# The iteration limits of each solver (keys under solver_options.<solver>) that can change while it runs.
ITERATION_LIMITS = {'fatrop': ('fatrop.max_iter',), 'ipopt': ('ipopt.max_iter',),
                    'sqpmethod': ('max_iter', 'qpsol_options.max_iter'), 'rti': ('qpsol_options.max_iter',),
                    'ilqr': ('iterations', 'first_iterations')}

MODES = ('setpoint', 'track', 'tvlqr', 'open_loop', 'lqr_tree', 'vhc')

CONTROLLER_SOLVERS = SOLVERS + ('rti', 'rti_split', 'ilqr', 'codegen')

SCHEMA = [p for p in problems.PROBLEM_SCHEMA if p.name not in ('solver', 'solver_options')] + [
    Param('solver', 'str', 'fatrop', 'NMPC solver: ' + ', '.join(CONTROLLER_SOLVERS) +
          ' (rti: one SQP step per period; rti_split: that step prepared before the state comes, control/rti.py; '
          'ilqr: control/ilqr_mpc.py; codegen: the rti step compiled from generated C, nmpc_ros/codegen)',
          one_of(*CONTROLLER_SOLVERS)),
    Param('solver_options', 'dict', {}, 'solver_options.<solver>.<option>: the options used with that solver '
          '(CasADi nlpsol options; rti, rti_split: control/rti.py; ilqr: control/ilqr_mpc.py; codegen: '
          'codegen/library.py)', sections(*CONTROLLER_SOLVERS)),
    Param('mode', 'str', 'setpoint', ' | '.join(MODES), one_of(*MODES)),
    Param('rate', 'float', 50.0, 'control rate [Hz]', positive),
    Param('horizon_steps', 'int', 40, 'NMPC horizon N [intervals]', positive),
    Param('dt', 'float', 0.05, 'NMPC interval [s]', positive),
    Param('method', 'str', 'multiple_shooting', 'NMPC transcription', one_of(*METHODS)),
    Param('state_bound_penalty', 'float', 1e4, 'weight of soft state bounds (0 = hard)', non_negative),
    Param('feasible_tolerance', 'float', 1e-4, 'a solve stopped by its iteration limit is still used when its '
          'constraint violation is below this (0 = only converged solves)', non_negative),
    Param('state_limit', 'float', 1e4, 'a state component beyond +-this is implausible: safe command', positive),
    Param('setpoint', 'floats', None, 'setpoint mode: target state, state order'),
    Param('setpoint_control', 'floats', [], 'setpoint mode: control at the target ([] = 0)'),
    Param('state_timeout', 'float', 0.2, 'a state older than this [s] is stale: safe command', positive),
    Param('startup_grace', 'float', 10.0, 'seconds after start within which waiting for the first state or plan '
          'is a normal start-up (WAIT, logged as INFO), not an ERROR', non_negative),
    Param('safe_command', 'floats', [], 'command without a fresh state or solution ([] = zeros)'),
    Param('wrap_angles', 'strs', [], 'state components (names) that are angles: a full turn is the same state'),
    Param('tvlqr_Q', 'floats', [], 'TVLQR state weight (diagonal); needed in tvlqr mode'),
    Param('tvlqr_R', 'floats', [], 'TVLQR control weight (diagonal); needed in tvlqr mode'),
    Param('tree_file', 'str', '', 'lqr_tree mode: the LQR-tree file (nmpc-ros lqr-tree --out); NMPC to the setpoint '
          'outside its funnels'),
    Param('vhc_coefficients', 'floats', [0.0, 1.0], 'vhc mode: the constraint x = Σ c_k (θ - π)^k [m] '
          '(nmpc_ros/vhc)'),
    Param('vhc_amplitude', 'float', 0.3, 'vhc mode: amplitude of the pole\'s oscillation about upright [rad]',
          positive),
    Param('vhc_Q', 'floats', [10.0, 10.0, 1.0], 'vhc mode: transverse LQR weights on (I, y, ẏ)'),
    Param('vhc_R', 'float', 0.1, 'vhc mode: transverse LQR weight on ÿ', positive),
    Param('plan_service', 'str', 'planner_node/plan_trajectory', 'planner service the plan modes ask for their '
          'plan (at start-up and on ~/replan); a relative name is in the controller\'s namespace'),
    Param('plan_samples', 'int', 201, 'points of the asked plan, resampled through the method\'s interpolation '
          '(0 = the knots)', non_negative),
    Param('plan_start_tolerance', 'float', 0.5, 'a plan handed on ~/plan must start within this distance '
          '(Euclidean, angles wrapped) of the current state', positive),
    Param('plan_method', 'str', '', 'method of the start-up plan ("" = the planner\'s)'),
    Param('plan_knots', 'int', 0, 'knots of the start-up plan (0 = the planner\'s)', non_negative),
    Param('plan_horizon', 'float', 2.0, 'final time of the start-up plan [s] (0 = free)', non_negative),
    Param('plan_goal', 'floats', [], 'goal of the start-up plan ([] = the planner\'s)'),
    Param('plan_retry', 'float', 2.0, 'seconds between start-up plan requests while none arrives', positive),
    Param('plan_timeout', 'float', 20.0, 'a plan request unanswered this long [s] is given up (ERROR) and asked '
          'again', positive),
    Param('diagnostics_rate', 'float', 2.0, '/diagnostics summaries per second', positive),
    Param('autostart', 'bool', True, 'configure and activate at start (false: wait for a lifecycle manager, '
          'e.g. ros2 lifecycle set /nmpc_node configure, then activate)'),
    NICE,
    REALTIME,
    Param('min_subscribers', 'int', 0, 'hold the safe command until /effort_controller/commands has this many '
          'subscribers (e.g. 2: the simulator and a recorder)', non_negative),
]

MODE_ONLY = {'tree_file': 'lqr_tree', **{q.name: 'vhc' for q in SCHEMA if q.name.startswith('vhc_')}}   # param -> mode


def configured(robot: str, **overrides) -> dict:
    """The validated nmpc_node parameters of config/<robot>.yaml, with ``overrides`` applied: flat names
    (``**{'solver_options.fatrop.jit': False}``) or nested dicts (``solver_options={'fatrop': {...}}``)."""
    values = config.node_values(config.robot_file(robot), 'nmpc_node')
    values.update(config.flatten(overrides))
    return config.validate(SCHEMA, values)


def resolve(model, p: dict) -> dict:
    """The parameters that depend on the model, checked and as arrays: setpoint (nx,), setpoint_control,
    safe_command (nu,), angles (indices), tvlqr_Q (nx,) / tvlqr_R (nu,) or None, and the control limits
    u_lb, u_ub (nu,) (the MJCF ctrlrange, tightened by control_lower/upper). Raises ParameterError, also for
    a parameter of MODE_ONLY set for another mode (it would have no effect)."""
    unknown = [j for j in p['wrap_angles'] if j not in model.state_names]
    if unknown:
        raise ParameterError(f'wrap_angles: no state named {", ".join(unknown)} '
                             f'(states: {", ".join(model.state_names)})')
    out = {'setpoint': problems.vector(p, 'setpoint', model.nx, None),
           'setpoint_control': problems.vector(p, 'setpoint_control', model.nu, 0.0),
           'angles': [model.state_names.index(j) for j in p['wrap_angles']],
           'tvlqr_Q': problems.vector(p, 'tvlqr_Q', model.nx, None),
           'tvlqr_R': problems.vector(p, 'tvlqr_R', model.nu, None)}
    if p['mode'] == 'tvlqr' and (out['tvlqr_Q'] is None or out['tvlqr_R'] is None):
        raise ParameterError('tvlqr mode needs tvlqr_Q and tvlqr_R')
    unused = {}   # mode -> its own parameters set (not to their defaults) for this other mode
    for q in SCHEMA:
        if MODE_ONLY.get(q.name, p['mode']) != p['mode'] and p[q.name] != q.default:
            unused.setdefault(MODE_ONLY[q.name], []).append(q.name)
    if unused:
        raise ParameterError('; '.join(f'{", ".join(names)}: only used in {mode} mode, the mode is {p["mode"]}'
                                       for mode, names in unused.items()))
    ocp = problems.build_ocp(model, p, terminal_constraint=False)
    out['u_lb'], out['u_ub'] = ocp.u_lb, ocp.u_ub
    out['x_lb'], out['x_ub'] = ocp.x_lb, ocp.x_ub
    out['safe_command'] = np.clip(problems.vector(p, 'safe_command', model.nu, 0.0), ocp.u_lb, ocp.u_ub)
    if out['setpoint'] is not None:
        problem = problems.outside_bounds(model, out['setpoint'], ocp.x_lb, ocp.x_ub)
        if problem:
            raise ParameterError(f'setpoint: {problem}')
    return out
