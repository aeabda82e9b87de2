"""What every direct transcription shares: decision variables tagged with their time, constraints in
stage order, the NLP dictionary, initial guesses and reading a solution back.

A subclass implements ``_transcribe(h)`` (its variables, defects and cost quadrature, stage by stage, each
interval's expressions from one SX Function built once) and ``interpolate(trajectory, t)`` (its own
continuous representation of the solution).
"""
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from ..buffered import Buffered
from ..ocp import OCP, bound_violation


@dataclass
class Var:
    """A block of decision variables: kind 'x', 'u' or 'T', at time s·T (s in [0, 1])."""

    kind: str
    s: float
    sym: ca.SX
    lb: np.ndarray
    ub: np.ndarray


@dataclass
class Con:
    """A block of constraints lb <= expr <= ub belonging to time s·T."""

    expr: ca.SX
    lb: np.ndarray
    ub: np.ndarray
    s: float


def _layout(variables) -> dict:
    """Where each kind of variable sits in w: 'x'/'u' -> (times s (K,), rows (K, n)); 'T' -> rows."""
    starts = np.cumsum([0] + [v.lb.size for v in variables])
    out = {}
    for kind in ('x', 'u'):
        blocks = [(v.s, np.arange(starts[i], starts[i + 1])) for i, v in enumerate(variables) if v.kind == kind]
        out[kind] = (np.array([b[0] for b in blocks]), np.array([b[1] for b in blocks], dtype=int))
    out['T'] = np.array([starts[i] for i, v in enumerate(variables) if v.kind == 'T'], dtype=int)
    return out


def _shift_index(blocks, N) -> np.ndarray:
    """Row permutation moving every block to the block of the same rank one interval later (s + 1/N);
    blocks with no such successor (the last interval, T) keep their own rows."""
    starts = np.cumsum([0] + [b.lb.size for b in blocks])
    at = {}
    for i, b in enumerate(blocks):
        at.setdefault(round(b.s * N * 1e6), []).append(i)
    index = []
    for key, ids in at.items():
        later = at.get(key + 10 ** 6, [])
        for rank, i in enumerate(ids):
            j = later[rank] if rank < len(later) and blocks[later[rank]].lb.size == blocks[i].lb.size else i
            index.append((starts[i], np.arange(starts[j], starts[j + 1])))
    return np.concatenate([rows for _, rows in sorted(index, key=lambda r: r[0])]) if index else np.zeros(0, int)


class Transcription:
    """An OCP transcribed on N intervals of equal length h = T/N.

    After construction: ``nlp`` = {'x': w, 'p': p, 'f': J, 'g': g} with bounds ``lbw``, ``ubw``, ``lbg``,
    ``ubg`` and per-row ``equality`` flags. p = [x0 (nx); T (1, ignored when T is free); r_0..r_N; the
    OCP's cost weights (if it has ocp.Weights)].
    Variables and constraints are laid out stage by stage (x_0, u_0, ..., x_N), as structure-exploiting
    solvers (fatrop) need. ``structure``: fatrop's manual stage structure {'N', 'nx', 'nu', 'ng'} (per
    stage: states, controls, constraint rows after the rows of the dynamics into the next stage) for a
    layout its automatic detection cannot read; None: none, or the detection reads it (multiple shooting).
    """

    name = ''
    structure = None

    def __init__(self, ocp: OCP, N: int):
        if N < 1:
            raise ValueError(f'{self.name}: need at least one interval, got N = {N}')
        self.ocp, self.N = ocp, N
        m = ocp.model
        self._vars, self._g = [], []
        self._var_ids = set()  # id() of each variable's symbol
        self.rows = 0  # constraint rows so far
        self.p_x0 = ca.SX.sym('x0', m.nx)
        self.p_T = ca.SX.sym('T')
        self.p_r = [ca.SX.sym(f'r{k}', ocp.nr) for k in range(N + 1)]
        self.T = self._new('T', 1.0, 1, ocp.T_bounds[0], ocp.T_bounds[1]) if ocp.free_time else self.p_T
        self.J = 0
        self._weights = [ocp.weights.sym] if ocp.weights else []
        self._integrand = self._running_cost()
        X, U, extras = self._transcribe(self.T / N)
        self.stage(X[N], U[N], 1.0)
        if ocp.terminal_cost is not None:
            self.J += ocp.terminal_cost(X[N], self.p_r[N])
        start = self.rows
        if ocp.terminal_constraint:
            self._add_g(X[N], -np.inf, np.inf, 1.0)
        self.terminal_rows = slice(start, start + (m.nx if ocp.terminal_constraint else 0))

        w = ca.vertcat(*[v.sym for v in self._vars])
        p = ca.vertcat(self.p_x0, self.p_T, *self.p_r, *self._weights)
        g = ca.vertcat(*[c.expr for c in self._g]) if self._g else ca.SX(0, 1)
        self.nlp = {'x': w, 'p': p, 'f': self.J, 'g': g}
        self._signature = None
        self.lbw = np.concatenate([v.lb for v in self._vars])
        self.ubw = np.concatenate([v.ub for v in self._vars])
        self.lbg = np.concatenate([c.lb for c in self._g]) if self._g else np.zeros(0)
        self.ubg = np.concatenate([c.ub for c in self._g]) if self._g else np.zeros(0)
        self._shift_w, self._shift_g = _shift_index(self._vars, N), _shift_index(self._g, N)
        self._layout = _layout(self._vars)
        self.equality = [bool(a == b) for a, b in zip(self.lbg, self.ubg)]
        self._extra_names = list(extras)
        self._read = Buffered(ca.Function('read', [w, p], [self.T, ca.horzcat(*X), ca.horzcat(*U), *extras.values()]),
                              dense=True)

    # -- building blocks for subclasses -------------------------------------------------------------
    def _new(self, kind, s, n, lb, ub) -> ca.SX:
        sym = ca.SX.sym(f'{kind}{len(self._vars)}', n)
        self._vars.append(Var(kind, s, sym, np.full(n, lb, dtype=float), np.full(n, ub, dtype=float)))
        self._var_ids.add(id(sym))
        return sym

    def state(self, s) -> ca.SX:
        """A state variable at time s·T, within the state bounds (unless they are soft)."""
        hard = self.ocp.state_bound_penalty == 0
        return self._new('x', s, self.ocp.model.nx, self.ocp.x_lb if hard else -np.inf,
                         self.ocp.x_ub if hard else np.inf)

    def control(self, s) -> ca.SX:
        """A control variable at time s·T, within the control bounds."""
        return self._new('u', s, self.ocp.model.nu, self.ocp.u_lb, self.ocp.u_ub)

    def _add_g(self, expr, lb, ub, s):
        n = expr.numel()
        self._g.append(Con(expr, np.full(n, lb, dtype=float), np.full(n, ub, dtype=float), s))
        self.rows += n

    def equal(self, expr, s):
        """Constraint expr = 0, belonging to time s·T."""
        self._add_g(expr, 0.0, 0.0, s)

    def initial_state(self, x):
        """x(0) = x0 (the parameter). The bounds of x(0) are dropped: x0 is given, not chosen."""
        var = next(v for v in self._vars if v.sym is x)
        var.lb, var.ub = np.full_like(var.lb, -np.inf), np.full_like(var.ub, np.inf)
        self.equal(x - self.p_x0, 0.0)

    def stage(self, x, u, s):
        """Constraints at a knot: path constraints, and the state bounds when x is an expression of the
        decision variables (single shooting). Call knot by knot, before the defects leading on."""
        if x is not self.p_x0 and id(x) not in self._var_ids:
            self.state_bounds(x, s)
        for c in self.ocp.path:
            self._add_g(ca.vertcat(c.fn(x, u)), c.lb, c.ub, s)

    def state_bound_rows(self) -> np.ndarray:
        """The state components with a hard bound (none when the bounds are soft)."""
        if self.ocp.state_bound_penalty > 0:
            return np.zeros(0, int)
        return np.flatnonzero(np.isfinite(self.ocp.x_lb) | np.isfinite(self.ocp.x_ub))

    def state_bounds(self, x, s):
        """The (hard) state bounds on an expression x of the decision variables, as constraint rows."""
        rows = self.state_bound_rows()
        if rows.size:
            self._add_g(x[rows.tolist()], self.ocp.x_lb[rows], self.ocp.x_ub[rows], s)

    def f(self, x, u):
        return self.ocp.model.f(x, u)

    def slopes(self, x, u) -> np.ndarray:
        """Numeric x' at each row of x (M, nx), u (M, nu): shape (M, nx)."""
        return np.array(self.ocp.model.f.map(len(x))(np.asarray(x).T, np.asarray(u).T)).T

    def _running_cost(self) -> ca.Function:
        """(x, u, r[, weights]) -> the running-cost integrand L (with the soft state-bound penalty, if any) as
        one SX Function. The methods build their interval once as an SX Function from it and ``f`` and call
        that at every interval (the call inlines it): the Python arithmetic on SX then runs once, not N times
        (HS, N = 50: 67 -> 16 ms to transcribe; the NLP's expression graph is the same, but for radau's cost,
        summed in another order)."""
        ocp, m = self.ocp, self.ocp.model
        x, u, r = ca.SX.sym('x', m.nx), ca.SX.sym('u', m.nu), ca.SX.sym('r', ocp.nr)
        L = ocp.stage_cost(x, u, r)
        if ocp.state_bound_penalty > 0:
            L += ocp.state_bound_penalty * bound_violation(x, ocp.x_lb, ocp.x_ub)
        return ca.Function('L', [x, u, r, *self._weights], [L])

    # -- to be provided by each method ----------------------------------------------------------------
    def _transcribe(self, h):
        """Add variables, defects and cost; return (X, U, extras): knot states (N+1 exprs), knot controls
        (N+1 exprs) and named extra expressions (matrices) that ``interpolate`` needs."""
        raise NotImplementedError

    def interpolate(self, traj, t):
        """States (len(t), nx) and controls (len(t), nu) of ``traj`` at times t [s] in [0, T]."""
        raise NotImplementedError

    # -- using the NLP --------------------------------------------------------------------------------
    @property
    def signature(self) -> str:
        """What identifies the NLP (the caches' keys): its f and g of (x, p), serialized once (about 10 ms for
        Hermite-Simpson, N = 50)."""
        if self._signature is None:
            nlp = self.nlp
            self._signature = ca.Function('nlp', [nlp['x'], nlp['p']], [nlp['f'], nlp['g']]).serialize()
        return self._signature

    def parameters(self, x0, T, reference, weights=None) -> np.ndarray:
        """p for initial state x0 (nx,), horizon T [s] (ignored when free), reference (nr,) or (N+1, nr)
        and the cost weights (None: the OCP's current ``weights.values``)."""
        r = np.broadcast_to(np.asarray(reference, float).reshape(-1, self.ocp.nr) if self.ocp.nr else
                            np.zeros((1, 0)), (self.N + 1, self.ocp.nr))
        w = self.ocp.weights
        w = np.zeros(0) if w is None else (w.values if weights is None else np.asarray(weights, float))
        return np.concatenate([np.asarray(x0, float).reshape(-1), [0.0 if T is None else float(T)], r.ravel(), w])

    def initial_guess(self, t, x, u, T) -> np.ndarray:
        """w interpolated linearly from a trajectory guess: times t (M,), states x (M, nx), controls
        u (M, nu), final time T."""
        t = np.asarray(t, float)
        w = np.empty(self.lbw.size)
        for kind, data in (('x', np.atleast_2d(x)), ('u', np.atleast_2d(u))):
            s, rows = self._layout[kind]
            if len(s):
                w[rows] = np.stack([np.interp(s * T, t, col) for col in data.T], axis=1)
        w[self._layout['T']] = T
        return np.clip(w, self.lbw, self.ubw)

    def shift(self, traj):
        """A copy of ``traj`` whose primal and dual solution are moved one interval earlier (the last
        interval repeated): the warm start of the next receding-horizon step."""
        return replace(traj, w=traj.w[self._shift_w], lam_x=traj.lam_x[self._shift_w],
                       lam_g=traj.lam_g[self._shift_g])

    def read(self, w, p) -> dict:
        """T, knot states X (N+1, nx), knot controls U (N+1, nu) and the extras, from a primal solution."""
        return self.values(self._read(w, p))

    def values(self, out) -> dict:
        """``read``'s dict from the outputs (dense arrays) of its Function ``reader`` evaluated elsewhere."""
        values = {'T': float(out[0][0, 0]), 'X': out[1].T, 'U': out[2].T}
        values.update(zip(self._extra_names, out[3:]))
        return values

    @property
    def reader(self) -> ca.Function:
        """(w, p) -> (T, X (nx, N+1), U (nu, N+1), extras...): what ``read`` evaluates."""
        return self._read.function
