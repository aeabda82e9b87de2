"""The NMPC with do-mpc (pip do-mpc, bench/requirements.txt), its defaults kept: orthogonal collocation
(Radau, degree 2, one finite element per interval), the objective a sum of lterm at the interval starts
plus mterm, ipopt (MUMPS) on an SX problem (the model's default symvar_type), warm start from its previous
primal and dual solution (unshifted). Set here: the horizon, the bounds on u, lterm/mterm, printing and
warnings off, solver timing on, and rterm = 0 explicitly (its default value; left unset, do-mpc warns and
sleeps 2 s in setup)."""
import contextlib
import io
import warnings

import numpy as np

with warnings.catch_warnings():  # its optional features (ONNX, OPC UA, PyTorch) announce their absence
    warnings.simplefilter('ignore')
    import do_mpc

from .closed_loop import Controller, Tracking, f, stage_cost, terminal_cost

LTERM = {'interval': 'lterm = dt·L, so Σ lterm is the rectangle rule of ∫L dt (the same weight against Φ)',
         'integrand': 'lterm = L itself (do-mpc sums it unscaled: the running cost weighs 1/dt times more)'}


def mpc_for(p: Tracking, lterm: str):
    """A set-up do_mpc MPC of the problem (lterm: a key of LTERM) with its initial guess at p.start."""
    model = do_mpc.model.Model('continuous')
    x = model.set_variable('_x', 'x', shape=(4, 1))
    u = model.set_variable('_u', 'u', shape=(1, 1))
    model.set_rhs('x', f(p, x, u))
    model.setup()
    mpc = do_mpc.controller.MPC(model)
    mpc.settings.n_horizon = p.N
    mpc.settings.t_step = p.dt
    mpc.settings.supress_ipopt_output()
    mpc.settings.nlpsol_opts['record_time'] = True  # for t_wall_total in the solver's stats
    scale = p.dt if lterm == 'interval' else 1.0
    mpc.set_objective(lterm=scale * stage_cost(p, x, u), mterm=terminal_cost(p, x))
    mpc.set_rterm(u=0.0)
    mpc.bounds['lower', '_u', 'u'] = -p.u_max
    mpc.bounds['upper', '_u', 'u'] = p.u_max
    with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
        warnings.simplefilter('ignore')  # its own numpy-on-casadi call (a casadi FutureWarning)
        mpc.setup()
    mpc.x0 = np.reshape(p.start, (4, 1))
    mpc.set_initial_guess()
    return mpc


class DoMPC(Controller):
    name = 'do-mpc'

    def __init__(self, p: Tracking, lterm: str = 'interval'):
        self.p, self.lterm = p, lterm
        self.note = f'do-mpc {do_mpc.__version__} defaults (collocation, ipopt); {LTERM[lterm]}'

    def build(self):
        self.mpc = mpc_for(self.p, self.lterm)

    def control(self, t, x):
        u = self.mpc.make_step(np.reshape(x, (4, 1)))
        stats = self.mpc.solver_stats
        return float(u[0, 0]), bool(stats['success']), stats.get('t_wall_total', np.nan), stats.get('iter_count')
