"""What every direct transcription shares: decision variables tagged with their time, constraints in
stage order, the NLP dictionary, initial guesses and reading a solution back.

A subclass implements ``_transcribe(h)`` (its variables, defects and cost quadrature, stage by stage)
and ``interpolate(trajectory, t)`` (its own continuous representation of the solution).
"""
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..ocp import OCP


@dataclass
class Var:
    """A block of decision variables: kind 'x', 'u' or 'T', at time s·T (s in [0, 1])."""

    kind: str
    s: float
    sym: ca.SX
    lb: np.ndarray
    ub: np.ndarray


class Transcription:
    """An OCP transcribed on N intervals of equal length h = T/N.

    After construction: ``nlp`` = {'x': w, 'p': p, 'f': J, 'g': g} with bounds ``lbw``, ``ubw``, ``lbg``,
    ``ubg`` and per-row ``equality`` flags. p = [x0 (nx); T (1, ignored when T is free); r_0..r_N].
    Variables and constraints are laid out stage by stage (x_0, u_0, ..., x_N), as structure-exploiting
    solvers (fatrop) need.
    """

    name = ''

    def __init__(self, ocp: OCP, N: int):
        if N < 1:
            raise ValueError(f'{self.name}: need at least one interval, got N = {N}')
        self.ocp, self.N = ocp, N
        m = ocp.model
        self._vars, self._g = [], []
        self.p_x0 = ca.SX.sym('x0', m.nx)
        self.p_T = ca.SX.sym('T')
        self.p_r = [ca.SX.sym(f'r{k}', ocp.nr) for k in range(N + 1)]
        self.T = self._new('T', 1.0, 1, ocp.T_bounds[0], ocp.T_bounds[1]) if ocp.free_time else self.p_T
        self.J = 0
        X, U, extras = self._transcribe(self.T / N)
        self.stage(X[N], U[N])
        if ocp.terminal_cost is not None:
            self.J += ocp.terminal_cost(X[N], self.p_r[N])
        start = sum(e[0].numel() for e in self._g)
        if ocp.terminal_constraint:
            self._add_g(X[N], -np.inf, np.inf)
        self.terminal_rows = slice(start, start + (m.nx if ocp.terminal_constraint else 0))

        w = ca.vertcat(*[v.sym for v in self._vars])
        p = ca.vertcat(self.p_x0, self.p_T, *self.p_r)
        g = ca.vertcat(*[e for e, _, _ in self._g]) if self._g else ca.SX(0, 1)
        self.nlp = {'x': w, 'p': p, 'f': self.J, 'g': g}
        self.lbw = np.concatenate([v.lb for v in self._vars])
        self.ubw = np.concatenate([v.ub for v in self._vars])
        self.lbg = np.concatenate([lb for _, lb, _ in self._g]) if self._g else np.zeros(0)
        self.ubg = np.concatenate([ub for _, _, ub in self._g]) if self._g else np.zeros(0)
        self.equality = [bool(a == b) for a, b in zip(self.lbg, self.ubg)]
        self._extra_names = list(extras)
        self._read = ca.Function('read', [w, p], [self.T, ca.horzcat(*X), ca.horzcat(*U), *extras.values()])

    # -- building blocks for subclasses -------------------------------------------------------------
    def _new(self, kind, s, n, lb, ub) -> ca.SX:
        sym = ca.SX.sym(f'{kind}{len(self._vars)}', n)
        self._vars.append(Var(kind, s, sym, np.broadcast_to(lb, (n,)).astype(float),
                              np.broadcast_to(ub, (n,)).astype(float)))
        return sym

    def state(self, s) -> ca.SX:
        """A state variable at time s·T, within the state bounds."""
        return self._new('x', s, self.ocp.model.nx, self.ocp.x_lb, self.ocp.x_ub)

    def control(self, s) -> ca.SX:
        """A control variable at time s·T, within the control bounds."""
        return self._new('u', s, self.ocp.model.nu, self.ocp.u_lb, self.ocp.u_ub)

    def _add_g(self, expr, lb, ub):
        n = expr.numel()
        self._g.append((expr, np.broadcast_to(lb, (n,)).astype(float), np.broadcast_to(ub, (n,)).astype(float)))

    def equal(self, expr):
        """Constraint expr = 0."""
        self._add_g(expr, 0.0, 0.0)

    def initial_state(self, x):
        """x(0) = x0 (the parameter)."""
        self.equal(x - self.p_x0)

    def stage(self, x, u):
        """Constraints at a knot: path constraints, and the state bounds when x is an expression of the
        decision variables (single shooting). Call knot by knot, before the defects leading on."""
        if x is not self.p_x0 and not any(v.sym is x for v in self._vars):
            lo, hi = self.ocp.x_lb, self.ocp.x_ub
            rows = np.flatnonzero(np.isfinite(lo) | np.isfinite(hi))
            if rows.size:
                self._add_g(x[rows.tolist()], lo[rows], hi[rows])
        for c in self.ocp.path:
            self._add_g(ca.vertcat(c.fn(x, u)), c.lb, c.ub)

    def f(self, x, u):
        return self.ocp.model.f(x, u)

    def L(self, x, u, k):
        """Running-cost integrand on interval k."""
        return self.ocp.stage_cost(x, u, self.p_r[k])

    def rhs(self, k):
        """(x, u) -> (x', L) on interval k, for the integrators."""
        return lambda x, u: (self.f(x, u), self.L(x, u, k))

    # -- to be provided by each method ----------------------------------------------------------------
    def _transcribe(self, h):
        """Add variables, defects and cost; return (X, U, extras): knot states (N+1 exprs), knot controls
        (N+1 exprs) and named extra expressions (matrices) that ``interpolate`` needs."""
        raise NotImplementedError

    def interpolate(self, traj, t):
        """States (len(t), nx) and controls (len(t), nu) of ``traj`` at times t [s] in [0, T]."""
        raise NotImplementedError

    # -- using the NLP --------------------------------------------------------------------------------
    def parameters(self, x0, T, reference) -> np.ndarray:
        """p for initial state x0 (nx,), horizon T [s] (ignored when free) and reference (nr,) or (N+1, nr)."""
        r = np.broadcast_to(np.asarray(reference, float).reshape(-1, self.ocp.nr) if self.ocp.nr else
                            np.zeros((1, 0)), (self.N + 1, self.ocp.nr))
        return np.concatenate([np.asarray(x0, float).reshape(-1), [0.0 if T is None else float(T)], r.ravel()])

    def initial_guess(self, t, x, u, T) -> np.ndarray:
        """w interpolated linearly from a trajectory guess: times t (M,), states x (M, nx), controls
        u (M, nu), final time T."""
        t, x, u = np.asarray(t, float), np.atleast_2d(x), np.atleast_2d(u)
        parts = []
        for v in self._vars:
            if v.kind == 'T':
                parts.append([T])
            else:
                data = x if v.kind == 'x' else u
                parts.append([np.interp(v.s * T, t, data[:, i]) for i in range(data.shape[1])])
        w = np.concatenate(parts)
        return np.clip(w, self.lbw, self.ubw)

    def read(self, w, p) -> dict:
        """T, knot states X (N+1, nx), knot controls U (N+1, nu) and the extras, from a primal solution."""
        out = self._read(w, p)
        values = {'T': float(out[0]), 'X': np.array(out[1]).T, 'U': np.array(out[2]).T}
        values.update({n: np.array(v) for n, v in zip(self._extra_names, out[3:])})
        return values
