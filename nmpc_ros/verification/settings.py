"""The verification tools' parameters: section ``nmpc_ros_verification`` of config/<robot>.yaml."""
import numpy as np

from .. import config, problems
from ..config import Param, ParameterError, positive
from .roa import GoalLQR, goal_lqr

SECTION = 'nmpc_ros_verification'

SCHEMA = problems.MODEL_SCHEMA + [
    Param('goal', 'floats', None, 'equilibrium x* to stabilize, state order'),
    Param('u_goal', 'floats', [], 'control u* holding x* ([] = 0)'),
    Param('Q', 'floats', None, 'diagonal LQR state weight at the goal (and along plans)'),
    Param('R', 'floats', None, 'diagonal LQR control weight'),
    Param('wrap_angles', 'strs', [], 'joints whose angle error is wrapped to (-π, π]'),
    Param('control_dt', 'float', 0.005, 'control period of the simulated closed loops [s] (a multiple of the MuJoCo '
          'timestep)', positive),
    Param('settle_time', 'float', 4.0, 'a simulated start converges when within tolerance of the goal after this '
          'long [s]', positive),
    Param('tolerance', 'float', 0.01, 'convergence: largest |x - x*| component at settle_time', positive),
    Param('box_lower', 'floats', [], 'LQR-tree: lower corner of the box of initial states, state order'),
    Param('box_upper', 'floats', [], 'LQR-tree: upper corner of the box of initial states'),
    Param('tree_horizon', 'float', 4.0, 'LQR-tree: duration of each planned branch [s]', positive),
    Param('tree_knots', 'int', 60, 'LQR-tree: Hermite-Simpson intervals per branch', positive),
]


def configured(robot: str) -> dict:
    """The validated ``nmpc_ros_verification`` parameters of config/<robot>.yaml."""
    path = config.robot_file(robot)
    if not config.has_section(path, SECTION):
        raise ParameterError(f'{robot}: config/{robot}.yaml has no {SECTION} section (goal, Q, R for the ROA tools)')
    return config.validate(SCHEMA, config.node_values(path, SECTION))


def goal_controller(model, p: dict) -> GoalLQR:
    """The saturated goal LQR the parameters ``p`` describe."""
    names = list(model.state_names)
    unknown = [a for a in p['wrap_angles'] if a not in model.joint_names]
    if unknown:
        raise ParameterError(f'wrap_angles: {model.name} has no joint {", ".join(unknown)}')
    for name, n in (('goal', model.nx), ('Q', model.nx), ('R', model.nu)):
        if len(p[name]) != n:
            raise ParameterError(f'{name}: needs {n} values, got {len(p[name])}')
    return goal_lqr(model, p['goal'], p['Q'], p['R'], u_goal=p['u_goal'] or None,
                    angles=tuple(names.index(a) for a in p['wrap_angles']))


def box(model, p: dict):
    """(lower, upper) (nx,) of the LQR-tree's box of initial states."""
    lo, hi = np.asarray(p['box_lower'], float), np.asarray(p['box_upper'], float)
    if lo.size != model.nx or hi.size != model.nx or np.any(lo >= hi) or not np.all(np.isfinite(lo + hi)):
        raise ParameterError(f'box_lower, box_upper: need {model.nx} finite values each with lower < upper')
    return lo, hi
