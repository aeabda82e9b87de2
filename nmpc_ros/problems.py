"""From a robot's configuration to a model and an OCP: the parameters planner and controller share."""
import numpy as np

from . import models
from .config import Param, ParameterError, one_of, positive, resolve, sections, unflatten
from .integrators import INTEGRATORS
from .ocp import OCP, Weights, quadratic_cost, quadratic_terminal
from .solvers import SOLVERS

MODEL_SCHEMA = [
    Param('robot', 'str', None, 'model kind: ' + ', '.join(models.FROM_MJCF), one_of(*models.FROM_MJCF)),
    Param('mjcf', 'str', None, 'MJCF file with the physics, absolute or relative to the config folder'),
]

PROBLEM_SCHEMA = MODEL_SCHEMA + [
    Param('state_lower', 'floats', [], 'lower state bounds, state order ([] = none; -.inf per entry)'),
    Param('state_upper', 'floats', [], 'upper state bounds, state order ([] = none; .inf per entry)'),
    Param('control_lower', 'floats', [], 'lower control bounds, tighter than the MJCF ctrlrange ([] = ctrlrange)'),
    Param('control_upper', 'floats', [], 'upper control bounds ([] = ctrlrange)'),
    Param('Q', 'floats', [], 'diagonal state weight of the running cost ([] = 0)'),
    Param('R', 'floats', [], 'diagonal control weight of the running cost ([] = 0)'),
    Param('fuel', 'floats', [], 'linear control weight of the running cost, e.g. thrust for fuel ([] = 0)'),
    Param('Qf', 'floats', [], 'diagonal terminal state weight ([] = no terminal cost)'),
    Param('solver', 'str', 'ipopt', 'NLP solver: ' + ', '.join(SOLVERS), one_of(*SOLVERS)),
    Param('solver_options', 'dict', {}, 'solver_options.<solver>.<option>: CasADi nlpsol options used with that '
          'solver, e.g. solver_options.ipopt.ipopt.max_iter', sections(*SOLVERS)),
    Param('integrator', 'str', 'rk4', 'shooting integrator: ' + ', '.join(INTEGRATORS), one_of(*INTEGRATORS)),
    Param('integrator_steps', 'int', 1, 'integrator steps per shooting interval', positive),
    Param('radau_degree', 'int', 3, 'collocation degree of the radau method', positive),
]


def vector(p: dict, name: str, n: int, empty) -> np.ndarray:
    """Parameter ``name`` as an (n,) array, ``empty`` (a fill value, or None = absent) when not given."""
    v = p.get(name) or []
    if not v:
        return None if empty is None else np.full(n, float(empty))
    if len(v) != n:
        raise ParameterError(f'{name}: needs {n} values, got {len(v)}')
    return np.asarray(v, dtype=float)


def model_of(p: dict) -> models.Model:
    """The CasADi model named by the ``robot`` and ``mjcf`` parameters."""
    return models.load(p['robot'], resolve(p['mjcf']))


def build_ocp(model, p: dict, terminal_constraint: bool, free_time: bool = False, T_bounds=(0.0, np.inf),
              state_bound_penalty: float = 0.0) -> OCP:
    """The OCP the parameters describe; its reference is r = [x_ref; u_ref] (nx + nu), its weights the
    NLP parameters Q, R, fuel (and Qf when a terminal cost is configured), see ocp.Weights."""
    nx, nu = model.nx, model.nu
    Q, R, fuel = vector(p, 'Q', nx, 0.0), vector(p, 'R', nu, 0.0), vector(p, 'fuel', nu, 0.0)
    Qf = vector(p, 'Qf', nx, None)
    for name, w in (('Q', Q), ('R', R), ('fuel', fuel), ('Qf', Qf)):
        if w is not None and np.any(w < 0):
            raise ParameterError(f'{name}: weights must be >= 0')
    sizes, values = {'Q': nx, 'R': nu, 'fuel': nu}, {'Q': Q, 'R': R, 'fuel': fuel}
    if Qf is not None:
        sizes['Qf'], values['Qf'] = nx, Qf
    w = Weights(sizes, values)
    return OCP(model, quadratic_cost(w['Q'], w['R'], w['fuel']), None if Qf is None else quadratic_terminal(w['Qf']),
               nr=nx + nu, weights=w,
               x_lb=vector(p, 'state_lower', nx, -np.inf), x_ub=vector(p, 'state_upper', nx, np.inf),
               u_lb=vector(p, 'control_lower', nu, -np.inf), u_ub=vector(p, 'control_upper', nu, np.inf),
               terminal_constraint=terminal_constraint, free_time=free_time, T_bounds=tuple(T_bounds),
               state_bound_penalty=state_bound_penalty)


def outside_bounds(model, x, lb, ub) -> str:
    """Why the state x (nx,) lies outside the bounds [lb, ub] (a controller cannot hold it, a plan cannot end there), or ''."""
    bad = [f'{n} {v:.4g} not in [{lo:.4g}, {hi:.4g}]' for n, v, lo, hi in zip(model.state_names, x, lb, ub)
           if not lo <= v <= hi]
    return ('outside the state bounds (state_lower/state_upper): ' + ', '.join(bad)) if bad else ''


def solver_options(p: dict) -> dict:
    """The nested CasADi options the ``solver_options.<solver>.*`` group gives the configured solver."""
    return unflatten(p.get('solver_options', {})).get(p['solver'], {})
