"""The real-time iteration split into a preparation and a feedback phase (one SQP step per control period).

Preparation, before the state is known: at a linearization point (w, lam_g) and the next step's parameters
p, the Lagrangian Hessian H, the cost gradient, the constraints and their Jacobian J (the functions of the
sqpmethod nlpsol of the same NLP, so the QP is the one its first iteration solves), then condensing: the
linearized equality constraints J_X dX + J_U dU = lbg - g give the state increments dX = d + D Δx0 + M dU,
and the QP in the control increments dU alone is

    min ½ dU' Hc dU + (c + C Δx0)' dU   s.t.  lbu - u <= dU <= ubu - u

with its Hessian factored (made positive definite when it is not). Feedback, when the state x0 arrives:
Δx0 = x0 - the initial state assumed in preparation (x0 enters the NLP only through its initial-state
constraint, checked when built), one dense box-QP solve (block principal pivoting; qpOASES when that does
not converge, as on an ill-conditioned Hc); the command is u_0 + dU_0. ``expand`` then
recovers the whole step (w + dw and the QP's multipliers) for the prediction and the next linearization.

Needs a problem whose constraints are all equalities with one row per state variable (multiple shooting's
initial state and dynamics) and whose states are unbounded (soft state bounds): else ValueError. Condensing
suits short horizons of an unstable model: the cart-pole's state sensitivities grow about e^(6 t/s), and
from N = 60 (3 s) the condensed Hessian is beyond double precision (not positive definite, then overflow:
FloatingPointError, a failed step); N = 40 works. Longer horizons need a stage-wise (Riccati) QP solver.
"""
import ctypes
import io
import os
import sys
from contextlib import contextmanager, redirect_stdout
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.linalg import solve_triangular
from scipy.sparse import csc_matrix

from ..buffered import Buffered

TOL = 1e-10             # box-QP feasibility and sign tolerance (scaled by the data)
REGULARIZATION = 1e-9   # a condensed Hessian that is not positive definite gets this (relative) lowest eigenvalue
_libc = ctypes.CDLL(None)
PIVOTING_ITER = 25      # block principal pivoting iterations before the QP goes to qpOASES


def box_qp(H, c, lo, hi, status=None, max_iter: int = 100):
    """min ½ x'H x + c'x s.t. lo <= x <= hi for a positive definite H (n, n), by block principal pivoting
    (all wrong variables change sides at once; one at a time, the last wrong one, when that stops making
    progress, which ends in finitely many steps). status (n,) in {-1: at lo, 0: free, 1: at hi} is the
    guess of the active set (None: all free). Returns (x (n,), status, iterations); RuntimeError if
    max_iter is reached."""
    n = c.size
    s = np.zeros(n, int) if status is None else np.where(np.isfinite(np.where(status < 0, lo, hi)), status, 0)
    scale = TOL * (1.0 + np.abs(c).max(initial=0.0))
    best, stalled = n + 1, 0
    for it in range(1, max_iter + 1):
        x = np.where(s < 0, lo, np.where(s > 0, hi, 0.0))
        free = s == 0
        if free.any():
            rhs = -(c[free] + H[np.ix_(free, ~free)] @ x[~free])
            x[free] = np.linalg.solve(H[np.ix_(free, free)], rhs)
        grad = H @ x + c
        wrong = (free & ((x < lo - scale) | (x > hi + scale))) | ((s < 0) & (grad < -scale)) | \
                ((s > 0) & (grad > scale))
        count = int(wrong.sum())
        if count == 0:
            return np.clip(x, lo, hi), s, it
        stalled = 0 if count < best else stalled + 1
        best = min(best, count)
        if stalled >= 3:
            wrong = np.arange(n) == np.flatnonzero(wrong)[-1]
        s = np.where(wrong & free, np.where(x < lo, -1, 1), np.where(wrong, 0, s))
    raise RuntimeError(f'box QP: no solution in {max_iter} iterations')


@contextmanager
def _stdout_off():
    """Standard output discarded meanwhile (qpOASES prints its copyright banner when it is created), both
    file descriptor 1 and Python's sys.stdout (where CasADi sends it when sys.stdout is not that descriptor)."""
    sys.stdout.flush()
    saved = os.dup(1)
    with open(os.devnull, 'w') as null:
        os.dup2(null.fileno(), 1)
    try:
        with redirect_stdout(io.StringIO()):
            yield
    finally:
        _libc.fflush(None)  # what C's stdio buffered goes to /dev/null too
        os.dup2(saved, 1)
        os.close(saved)


def qpoases(n: int) -> ca.Function:
    """qpOASES (CasADi's conic) for a dense QP in n variables with bounds only."""
    with _stdout_off():
        return ca.conic('rti_qpoases', 'qpoases', {'h': ca.Sparsity.dense(n, n), 'a': ca.Sparsity(0, n)},
                        {'printLevel': 'none', 'error_on_fail': False})


def dense_index(sparsity: ca.Sparsity) -> tuple:
    """(rows, cols) of a sparsity's nonzeros in order: ``A[index] = nonzeros`` fills a dense array."""
    rows, cols = sparsity.get_triplet()
    return np.array(rows, int), np.array(cols, int)


@dataclass
class Prepared:
    """The condensed QP of one step, around the linearization point w (nw,), lam_g (ng,), for p (np,)."""

    w: np.ndarray
    p: np.ndarray
    x0: np.ndarray        # (nx,) the initial state assumed (that of w)
    Hc: np.ndarray        # (nU, nU), positive definite
    c: np.ndarray         # (nU,)
    C: np.ndarray         # (nU, nx): c + C Δx0
    lo: np.ndarray
    hi: np.ndarray        # (nU,) bounds of dU
    d: np.ndarray         # (nX,) dX = d + D Δx0 + M dU
    D: np.ndarray
    M: np.ndarray
    H: np.ndarray         # (nnz,) the Lagrangian Hessian's nonzeros (RealTimeIteration.hessian)
    grad: np.ndarray      # (nw,) cost gradient
    JX: np.ndarray        # (ng, nX) the constraint Jacobian's state columns
    JU: np.ndarray        # (ng, nU) and its control columns
    regularized: float    # added to Hc's diagonal to make it positive definite (0: none)


class RealTimeIteration:
    """Prepare/feedback of the RTI step of ``tr`` (a transcription) whose nlpsol is ``solver`` (sqpmethod:
    its nlp_hess_l and nlp_jac_fg are used)."""

    def __init__(self, tr, solver: ca.Function):
        self.G = self.check(tr)                  # (ng, nx): lbg - g moves by G Δx0
        self.tr = tr
        hess, jac = solver.get_function('nlp_hess_l'), solver.get_function('nlp_jac_fg')
        self.hess, self.jac, self.fg = Buffered(hess), Buffered(jac), Buffered(solver.get_function('nlp_fg'))
        (_, xrows), (_, urows) = tr._layout['x'], tr._layout['u']
        self.X, self.U = xrows.ravel(), urows.ravel()
        self.u0 = urows[0]
        self.nx = tr.p_x0.numel()
        self.x0_rows = xrows[0]
        h = hess.sparsity_out(0)
        self._H = csc_matrix((np.zeros(h.nnz()), np.array(h.row()), np.array(h.colind())), shape=h.shape)
        self._J, self._Jshape = dense_index(jac.sparsity_out('jac_g_x')), jac.sparsity_out('jac_g_x').shape
        self.status = None   # the last box QP's active set (warm start of the next)
        self.qp = qpoases(self.U.size)  # when the pivoting does not converge (an ill-conditioned Hc)
        self.solved_by = None  # the last feedback's QP solver: 'pivoting' or 'qpOASES'

    @staticmethod
    def check(tr) -> np.ndarray:
        """ValueError with the reason if the transcription ``tr`` cannot be condensed (before any solver is
        built for it); else -dg/dx0 (ng, nx), constant."""
        nlp, p_x0 = tr.nlp, tr.p_x0
        dgdx0 = ca.jacobian(nlp['g'], p_x0)
        lam = ca.SX.sym('lam', nlp['g'].numel())
        lagrangian = nlp['f'] + ca.dot(lam, nlp['g'])
        if ca.depends_on(ca.gradient(lagrangian, nlp['x']), p_x0) or \
                ca.depends_on(dgdx0, ca.vertcat(nlp['x'], nlp['p'])):
            raise ValueError(f'rti_split: the initial state must enter {tr.name} only through a linear '
                             'initial-state constraint')
        X = tr._layout['x'][1].ravel()
        if not (np.all(tr.lbg == tr.ubg) and tr.lbg.size == X.size):
            raise ValueError('rti_split: condensing needs equality constraints only, one per state variable '
                             f'({tr.lbg.size} constraints, {int(np.sum(tr.lbg != tr.ubg))} inequalities, '
                             f'{X.size} state variables)')
        if np.any(np.isfinite(tr.lbw[X])) or np.any(np.isfinite(tr.ubw[X])):
            raise ValueError('rti_split: hard state bounds cannot be condensed; use soft ones '
                             '(state_bound_penalty > 0)')
        pattern = ca.DM(ca.jacobian_sparsity(nlp['g'], nlp['x']), 1).full()[:, X]
        if np.any(np.triu(pattern, 1)) or not np.all(np.diag(pattern)):
            raise ValueError('rti_split: the constraints must be in stage order (each state defined by its row)')
        return -ca.evalf(dgdx0).full()

    def prepare(self, w, lam_g, p) -> Prepared:
        """The condensed QP around (w, lam_g) for parameters p whose x0 part is ignored (w's own x0 is used)."""
        tr = self.tr
        p = np.array(p, float)
        x0 = w[self.x0_rows]
        p[:self.nx] = x0
        h = self.hess(w, p, 1.0, lam_g)[0]
        H = self.hessian(h)
        _, grad, g, jac = self.jac(w, p)
        J = np.zeros(self._Jshape)
        J[self._J] = jac
        JX, JU = J[:, self.X], J[:, self.U]
        with np.errstate(over='ignore', invalid='ignore'):
            rhs = solve_triangular(JX, np.column_stack([tr.lbg - g, self.G, -JU]), lower=True, check_finite=False)
            d, D, M = rhs[:, 0], rhs[:, 1:1 + self.nx], rhs[:, 1 + self.nx:]
            T = np.zeros((w.size, self.U.size))    # dw = T dU (+ the d and D terms)
            T[self.X], T[self.U] = M, np.eye(self.U.size)
            HT = H @ T
            Hc = M.T @ HT[self.X] + HT[self.U]
            Hc = 0.5 * (Hc + Hc.T)
            s = np.zeros(w.size)
            s[self.X] = d
            r = H @ s + grad
            c, C = M.T @ r[self.X] + r[self.U], HT[self.X].T @ D
        if not (np.all(np.isfinite(Hc)) and np.all(np.isfinite(c)) and np.all(np.isfinite(C))):
            raise FloatingPointError(f'condensing overflowed: the state sensitivities over {tr.N} intervals grow '
                                     'beyond floating point (an unstable model over a long horizon); use fewer '
                                     'intervals or the solver rti')
        regularized = 0.0
        try:
            np.linalg.cholesky(Hc)
        except np.linalg.LinAlgError:  # not positive definite: its lowest eigenvalue lifted to REGULARIZATION
            regularized = REGULARIZATION * max(1.0, np.abs(Hc).max()) - np.linalg.eigvalsh(Hc)[0]
            Hc = Hc + regularized * np.eye(Hc.shape[0])
        return Prepared(w=np.array(w, float), p=p, x0=x0, Hc=Hc, c=c, C=C, lo=tr.lbw[self.U] - w[self.U],
                        hi=tr.ubw[self.U] - w[self.U], d=d, D=D, M=M, H=h, grad=grad, JX=JX, JU=JU,
                        regularized=regularized)

    def hessian(self, nonzeros) -> csc_matrix:
        """The Lagrangian Hessian (nw, nw) with these nonzeros: one matrix, shared (valid until the next call)."""
        self._H.data[:] = nonzeros
        return self._H

    def feedback(self, q: Prepared, x0):
        """(u_0 (nu,), dU (nU,)) for the measured state x0 (nx,): the one QP solve of the step."""
        c = q.c + q.C @ (np.asarray(x0, float) - q.x0)
        try:
            dU, self.status, _ = box_qp(q.Hc, c, q.lo, q.hi, self.status, PIVOTING_ITER)
            self.solved_by = 'pivoting'
        except (RuntimeError, np.linalg.LinAlgError) as e:  # an ill-conditioned Hc: an active-set solver made for it
            out, stats = self.qp(h=q.Hc, g=c, lbx=q.lo, ubx=q.hi), self.qp.stats()
            dU = np.clip(np.array(out['x']).ravel(), q.lo, q.hi)
            if not (stats['success'] and np.all(np.isfinite(dU))):
                raise RuntimeError(f'{e}; qpOASES: {stats["return_status"]}') from None
            scale = TOL * (1.0 + np.abs(c).max(initial=0.0))
            self.status = np.where(dU <= q.lo + scale, -1, np.where(dU >= q.hi - scale, 1, 0))
            self.solved_by = 'qpOASES'
        return q.w[self.u0] + dU[:self.u0.size], dU

    def expand(self, q: Prepared, x0, dU):
        """The whole step of the feedback's solution dU for state x0: (w + dw (nw,), lam_x (nw,), lam_g (ng,), the
        parameters p with x0, the NLP's cost f and constraints g (ng,) there); the multipliers from the QP's
        stationarity H dw + grad + J'lam_g + lam_x = 0 (lam_x nonzero on active bounds only)."""
        dx0 = np.asarray(x0, float) - q.x0
        dw = np.zeros(q.w.size)
        dw[self.X] = q.d + q.D @ dx0 + q.M @ dU
        dw[self.U] = dU
        r = self.hessian(q.H) @ dw + q.grad
        lam_g = -solve_triangular(q.JX, r[self.X], trans='T', lower=True, check_finite=False)
        lam_x = np.zeros(q.w.size)
        lam_x[self.U] = -(r[self.U] + q.JU.T @ lam_g)
        w = q.w + dw
        p = q.p.copy()
        p[:self.nx] = x0
        f, g = self.fg(w, p)
        return w, lam_x, lam_g, p, float(f[0]), g
