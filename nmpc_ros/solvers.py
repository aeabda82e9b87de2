"""NLP solvers behind one call: build a CasADi nlpsol for a transcription once, solve it many times.

Backends: ipopt (interior point, default), fatrop (structure-exploiting interior point; multiple
shooting only) and sqpmethod (SQP with the qrqp QP solver; one iteration per solve gives a
real-time-iteration scheme). Options come from configuration and are merged over quiet defaults.
"""
import copy
import time

import casadi as ca
import numpy as np

from .trajectory import Trajectory
from .transcription import MultipleShooting

DEFAULTS = {
    'ipopt': {'print_time': False, 'ipopt': {'print_level': 0, 'sb': 'yes', 'max_iter': 1000}},
    'fatrop': {'print_time': False, 'structure_detection': 'auto', 'fatrop': {'print_level': 0}},
    'sqpmethod': {'print_time': False, 'print_header': False, 'print_iteration': False, 'print_status': False,
                  'qpsol': 'qrqp', 'qpsol_options': {'print_iter': False, 'print_header': False,
                                                     'error_on_fail': False},
                  'max_iter': 50, 'error_on_fail': False},
}
SOLVERS = tuple(DEFAULTS)


def merge(base: dict, over: dict) -> dict:
    """``base`` with ``over`` merged in, recursively for nested dicts."""
    out = copy.deepcopy(base)
    for k, v in over.items():
        out[k] = merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def build(transcription, solver: str = 'ipopt', options: dict = None) -> ca.Function:
    """A CasADi nlpsol for ``transcription.nlp`` with ``options`` over the backend's defaults."""
    if solver not in DEFAULTS:
        raise ValueError(f'unknown solver {solver!r}; known: {", ".join(SOLVERS)}')
    if solver == 'fatrop' and not (isinstance(transcription, MultipleShooting) and not transcription.ocp.free_time):
        raise ValueError('fatrop needs the stage structure of multiple_shooting with a fixed final time')
    opts = merge(DEFAULTS[solver], options or {})
    if solver == 'fatrop':
        opts['equality'] = transcription.equality
    return ca.nlpsol(f'{transcription.name}_{solver}', solver, transcription.nlp, opts)


class OCPSolver:
    """A transcription with its built solver: ``solve`` takes the per-solve data and returns a Trajectory."""

    def __init__(self, transcription, solver: str = 'ipopt', options: dict = None):
        self.transcription = transcription
        self.solver_name = solver
        self.solver = build(transcription, solver, options)

    def solve(self, x0, T=None, goal_lb=None, goal_ub=None, reference=None, guess=None, warm=None) -> Trajectory:
        """Solve from initial state x0 (nx,).

        T: horizon [s] when fixed (ignored when free). goal_lb/goal_ub (nx,): bounds on x(T) when the OCP
        has a terminal constraint (+-inf frees a component). reference: (nr,) or (N+1, nr).
        guess: (t, x, u, T) to interpolate the initial point from; warm: a previous Trajectory whose
        primal and dual solution start this one (same transcription), taking precedence over guess.
        """
        tr = self.transcription
        ocp = tr.ocp
        p = tr.parameters(x0, T, np.zeros(ocp.nr) if reference is None else reference)
        lbg, ubg = tr.lbg.copy(), tr.ubg.copy()
        if ocp.terminal_constraint:
            lbg[tr.terminal_rows] = -np.inf if goal_lb is None else goal_lb
            ubg[tr.terminal_rows] = np.inf if goal_ub is None else goal_ub
        args = dict(p=p, lbx=tr.lbw, ubx=tr.ubw, lbg=lbg, ubg=ubg)
        if warm is not None:
            args.update(x0=warm.w, lam_x0=warm.lam_x, lam_g0=warm.lam_g)
        elif guess is not None:
            args['x0'] = tr.initial_guess(*guess)
        start = time.perf_counter()
        sol = self.solver(**args)
        elapsed = time.perf_counter() - start
        stats = self.solver.stats()
        w = np.array(sol['x']).ravel()
        v = tr.read(w, p)
        t = np.linspace(0.0, v['T'], tr.N + 1)
        return Trajectory(t=t, x=v['X'], u=v['U'], cost=float(sol['f']), success=bool(stats.get('success')),
                          status=str(stats.get('return_status', '')), iterations=int(stats.get('iter_count', 0)),
                          solve_time=elapsed, transcription=tr,
                          raw={k: val for k, val in v.items() if k not in ('T', 'X', 'U')},
                          w=w, lam_x=np.array(sol['lam_x']).ravel(), lam_g=np.array(sol['lam_g']).ravel())
