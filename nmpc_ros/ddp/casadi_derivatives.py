"""Derivatives of the discretized OCP from its CasADi model: exact, one call over the whole horizon.

Stage k maps (x_k, u_k) to x_{k+1} = F(x_k, u_k) and its cost l_k, both by the OCP's integrator over
h = T/N (u held constant), exactly as the shooting transcriptions discretize the OCP. Every function
here is a CasADi function mapped over the N stages (``Function.map``/``mapaccum``), so one evaluation is
one call, not a Python loop over knots; the stage derivatives are expressions the backward pass evaluates as
it sweeps (``expand``).
"""
import casadi as ca
import numpy as np

from .. import integrators
from ..ocp import bound_violation
from .compiled import Compiled


def stage_data_size(ocp) -> int:
    """Size of the per-stage data r the DDP functions take: the OCP's reference, then its cost weights
    (``ocp.Weights``, NLP parameters in the transcriptions), so that weights change without a rebuild."""
    return ocp.nr + (ocp.weights.sym.numel() if ocp.weights is not None else 0)


def stage_data(ocp, reference) -> np.ndarray:
    """The (M, stage_data_size) rows for a reference (M, nr): each with the OCP's current weights."""
    reference = np.atleast_2d(reference)
    if ocp.weights is None:
        return reference
    return np.hstack([reference, np.tile(ocp.weights.values, (len(reference), 1))])


def _weighted(ocp, expr, r):
    """``expr`` with the OCP's weight symbols replaced by the tail of the stage data r."""
    return expr if ocp.weights is None else ca.substitute(expr, ocp.weights.sym, r[ocp.nr:])


def running_cost(ocp):
    """(x, u, r) -> L as a CasADi expression builder, with the soft state-bound penalty when the OCP has one;
    r: the stage data (see stage_data_size)."""
    def L(x, u, r):
        value = ocp.stage_cost(x, u, r[:ocp.nr])
        if ocp.state_bound_penalty > 0:
            value += ocp.state_bound_penalty * bound_violation(x, ocp.x_lb, ocp.x_ub)
        return _weighted(ocp, value, r)
    return L


def discrete_stage(ocp, step, steps: int):
    """(x, u, r, h) -> (F, q) as an expression builder: the state after one interval of h [s] with u held and
    the interval's running cost, by the integrator ``step`` (integrators.get) in ``steps`` sub-steps, as the
    shooting transcriptions discretize the OCP; r: the stage data (see stage_data_size)."""
    L, f = running_cost(ocp), ocp.model.f
    return lambda x, u, r, h: step(lambda y, v: (f(y, v), L(y, v, r)), x, u, h, steps)


def terminal_function(ocp) -> ca.Function:
    """(x (nx,), r (stage data)) -> (Φ, ∂Φ/∂x (nx,), ∂²Φ/∂x² (nx, nx)); zeros when the OCP has no terminal
    cost."""
    x, r = ca.SX.sym('x', ocp.model.nx), ca.SX.sym('r', stage_data_size(ocp))
    phi = _weighted(ocp, ocp.terminal_cost(x, r[:ocp.nr]), r) if ocp.terminal_cost is not None else ca.SX(0)
    H, g = ca.hessian(phi, x)
    return ca.Function('terminal', [x, r], [phi, g, H])


class CasadiDerivatives:
    """The discretized OCP and its derivatives from the CasADi model.

    second_order: also provide F's second derivatives (DDP); iLQR needs only the first.
    jit: compile the horizon functions to machine code (cached; see ``compiled``).
    """

    def __init__(self, ocp, N: int, integrator: str = 'rk4', steps: int = 1, second_order: bool = False,
                 jit: bool = True):
        m = ocp.model
        nx, nu, nr = m.nx, m.nu, stage_data_size(ocp)
        self.N, self.nx, self.second_order = N, nx, second_order
        x, u, r, h = ca.SX.sym('x', nx), ca.SX.sym('u', nu), ca.SX.sym('r', nr), ca.SX.sym('h')
        step = integrators.get(integrator)
        self._discrete = discrete_stage(ocp, step, steps)  # (x, u, r, h) -> (F, q): the stage's transition and cost
        F, q = self._discrete(x, u, r, h)
        flow, _ = step(lambda x_, u_: (m.f(x_, u_), 0), x, u, h, steps)
        self._flow = Compiled(ca.Function('flow', [x, u, h], [flow]).map(N + 1), jit)  # N + 1 points a call
        Xs, Us, Rs, hs = ca.MX.sym('X', nx, N + 1), ca.MX.sym('U', nu, N), ca.MX.sym('R', nr, N + 1), ca.MX.sym('h')
        terminal = terminal_function(ocp)
        _, g, H = terminal(Xs[:, N], Rs[:, N])
        # The backward pass takes the nominal states and stage data, and differentiates each stage itself.
        self.horizon = [Xs, Rs, hs], ca.vertcat(Xs[:, :N], Rs[:, :N], ca.repmat(hs, 1, N)), ca.vertcat(g, ca.vec(H))
        # One stage of the forward pass: the feedback law, clipped to the bounds, then the integrator.
        X, U, kff, K = ca.SX.sym('X', nx), ca.SX.sym('U', nu), ca.SX.sym('k', nu), ca.SX.sym('K', nu, nx)
        alpha, lo, hi = ca.SX.sym('alpha'), ca.SX.sym('lo', nu), ca.SX.sym('hi', nu)
        u_new = ca.fmin(ca.fmax(U + alpha * kff + K @ (x - X), lo), hi)
        F_new, q_new = ca.substitute([F, q], [u], [u_new])
        closed = ca.Function('stage', [x, X, U, kff, ca.reshape(K, nu * nx, 1), r, alpha, h, lo, hi],
                             [F_new, u_new, q_new])
        accumulated = closed.mapaccum('stages', N)
        x0, ks, Ks = ca.MX.sym('x0', nx), ca.MX.sym('k', nu, N), ca.MX.sym('K', nu * nx, N)
        a, lo_, hi_ = ca.MX.sym('alpha'), ca.MX.sym('lo', nu), ca.MX.sym('hi', nu)
        rep = lambda v: ca.repmat(v, 1, N)  # noqa: E731
        Xn, Un, qn = accumulated(x0, Xs[:, :N], Us, ks, Ks, Rs[:, :N], rep(a), rep(hs), rep(lo_), rep(hi_))
        q_all = ca.horzcat(qn, terminal(Xn[:, -1], Rs[:, N])[0])
        self._rollout = Compiled(ca.Function('rollout', [x0, Xs, Us, ks, Ks, Rs, a, hs, lo_, hi_],
                                             [ca.horzcat(x0, Xn), Un, q_all]), jit)

    def rollout(self, x0, X, U, k, K, alpha, R, h, u_lb, u_ub):
        """Stage by stage u_k = clip(U_k + α k_k + K_k (x_k - X_k)), x_{k+1} = F(x_k, u_k).

        x0 (nx,); X (N+1, nx), U (N, nu) the nominal; k (N, nu), K (N, nu, nx); R (N+1, ·) stage data.
        Returns states (N+1, nx), controls (N, nu) and costs (N+1,): the N stage costs, then the terminal one.
        """
        Ks = K.transpose(0, 2, 1).reshape(self.N, -1).T  # (nu·nx, N): each K_k column-major
        Xs, Us, q = self._rollout(x0, X.T, U.T, k.T, Ks, R.T, alpha, h, u_lb, u_ub)
        return Xs.T.copy(), Us.T.copy(), q[0].copy()

    def expand(self, s, u, Vx):
        """Stage derivatives for BackwardPass (see there) from the stage's data s = [x; r; h] (SX): exact, and
        with second_order DDP's term, the Hessian of Vx'F in z = [x; u]."""
        nx = self.nx
        x, r, h = s[:nx], s[nx:-1], s[-1]
        F, q = self._discrete(x, u, r, h)
        z = ca.vertcat(x, u)
        qzz, qz = ca.hessian(q, z)
        Fz = ca.jacobian(F, z)
        d = {'fx': Fz[:, :nx], 'fu': Fz[:, nx:], 'lx': qz[:nx], 'lu': qz[nx:], 'lxx': qzz[:nx, :nx],
             'luu': qzz[nx:, nx:], 'lux': qzz[nx:, :nx]}
        return d, ca.hessian(ca.dot(Vx, F), z)[0] if self.second_order else None

    def nominal(self, X, U, R, h):
        """The arrays of ``horizon``'s inputs for the nominal X (N+1, nx), U (N, nu) with stage data R (N+1, ·)."""
        return X.T, R.T, h

    def flow(self, x, u, tau):
        """States reached from x (M, nx) under u (M, nu) held for tau (M,) [s]: (M, nx). One compiled call
        per N + 1 points (the last call's points padded with copies of the last one)."""
        M, n = len(tau), self.N + 1
        points = np.minimum(np.arange(-(-M // n) * n), M - 1)  # M rounded up to whole calls
        x, u, tau = (np.asarray(a, float)[points] for a in (x, u, tau))
        return np.vstack([self._flow(x[i:i + n].T, u[i:i + n].T, tau[i:i + n])[0].T.copy()
                          for i in range(0, len(tau), n)])[:M]
