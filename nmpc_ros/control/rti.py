"""The real-time iteration split into a preparation and a feedback phase (one SQP step per control period).

Preparation, before the state is known: at a linearization point (w, lam_g) and the next step's parameters
p, the Lagrangian Hessian H, the cost gradient, the constraints and their Jacobian J (exact, as sqpmethod's
on the same NLP: the QP is the one its first iteration solves), then condensing: the
linearized equality constraints J_X dX + J_U dU = lbg - g give the state increments dX = d + D Δx0 + M dU,
and the QP in the control increments dU alone is

    min ½ dU' Hc dU + (c + C Δx0)' dU   s.t.  lbu - u <= dU <= ubu - u

with its Hessian factored (made positive definite when it is not). Feedback, when the state x0 arrives:
Δx0 = x0 - the initial state assumed in preparation (x0 enters the NLP only through its initial-state
constraint, checked when built), one dense box-QP solve (block principal pivoting; qpOASES when that does
not converge, as on an ill-conditioned Hc); the command is u_0 + dU_0. ``expand`` then
recovers the whole step (w + dw and the QP's multipliers) for the prediction and the next linearization.
Preparation and recovery are each one SX Function of the NLP (its derivatives, then condensing by the
stage recursions of ``condense``, O(N² nx² nu) operations instead of the dense products' O(N³)), compiled
once and cached with ``jit``.

Needs a problem whose constraints are all equalities with one row per state variable (multiple shooting's
initial state and dynamics x_{k+1} - F(x_k, u_k)), a cost that couples no two knots and unbounded states
(soft state bounds): else ValueError. Condensing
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
from scipy.linalg import cho_solve

from ..buffered import Buffered
from ..solvers import compiled_function

TOL = 1e-10             # box-QP feasibility and sign tolerance (scaled by the data)
REGULARIZATION = 1e-9   # a condensed Hessian that is not positive definite gets this (relative) lowest eigenvalue
_libc = ctypes.CDLL(None)
PIVOTING_ITER = 25      # block principal pivoting iterations before the QP goes to qpOASES
MAX_COMPILED = 300_000  # instructions of both phases compiled with jit (cart-pole N = 40: 202k, ~35 s; 50: 266k)


def box_qp(H, c, lo, hi, status=None, max_iter: int = 100, factor=None):
    """min ½ x'H x + c'x s.t. lo <= x <= hi for a positive definite H (n, n), by block principal pivoting
    (all wrong variables change sides at once; one at a time, the last wrong one, when that stops making
    progress, which ends in finitely many steps). status (n,) in {-1: at lo, 0: free, 1: at hi} is the
    guess of the active set (None: all free); factor: H's lower Cholesky factor, which solves an iteration
    with every variable free (one triangular pair instead of a factorization). Returns (x (n,), status,
    iterations); RuntimeError if max_iter is reached."""
    n = c.size
    s = np.zeros(n, int) if status is None else np.where(np.isfinite(np.where(status < 0, lo, hi)), status, 0)
    scale = TOL * (1.0 + np.abs(c).max(initial=0.0))
    best, stalled = n + 1, 0
    for it in range(1, max_iter + 1):
        free = s == 0
        if factor is not None and free.all():  # the unconstrained minimum: feasible, or the bounds it violates
            x = cho_solve((factor, True), -c, check_finite=False)
            wrong = (x < lo - scale) | (x > hi + scale)
        else:
            x = np.where(s < 0, lo, np.where(s > 0, hi, 0.0))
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


def substitute(L: ca.SX, B: ca.SX) -> ca.SX:
    """Z (n, m) with L Z = B for L (n, n) lower triangular with a structurally nonzero diagonal, by forward
    substitution along L's nonzeros (as expressions: n rows of a few terms each for a stage-wise L)."""
    rows, cols = L.sparsity().get_triplet()
    below = [[] for _ in range(L.size1())]
    for i, j in zip(rows, cols):
        if j < i:
            below[i].append(j)
    Z = []
    for i, js in enumerate(below):
        z = B[i, :]
        for j in js:
            z = z - L[i, j] * Z[j]
        Z.append(z / L[i, i])
    return ca.vertcat(*Z)


def condense(st: dict, G0) -> tuple:
    """(d, D, M, Hc, c, C) of the condensed QP from the stage blocks ``st`` (RealTimeIteration.stages) and
    dx_0's sensitivity G0 (nx, nx) to Δx0, by the stage recursions (O(N² nx² nu), not dense products):
    the state sensitivities G_kj = dx_k/du_j (G_{j+1,j} = B_j, G_{k+1,j} = A_k G_kj), D_k = dx_k/dΔx0 and the
    offsets d_k forward; backward P_N = Q_N, P_k = Q_k + A_k'P_{k+1}A_k, the cost-to-go of a state
    deviation, with L_k = B_k'P_{k+1}A_k + S_k. Then Hc_ij = L_i G_ij (i > j), Hc_ii = B_i'P_{i+1}B_i + R_i,
    C_j = L_j D_j and c_j = r_j + S_j d_j + B_j'λ_{j+1} (λ_N = Q_N d_N + q_N, λ_k = Q_k d_k + q_k +
    A_k'λ_{k+1})."""
    A, B, Q, S, R = st['A'], st['B'], st['Q'], st['S'], st['R']
    N, nx, nu = len(A), A[0].size1(), B[0].size2()
    d, D = [st['b_init']], [ca.SX(ca.DM(G0))]
    for k in range(N):
        d.append(ca.mtimes(A[k], d[k]) + st['b'][k])
        D.append(ca.mtimes(A[k], D[k]))
    G = {}
    for j in range(N):
        G[j + 1, j] = B[j]
        for k in range(j + 1, N):
            G[k + 1, j] = ca.mtimes(A[k], G[k, j])
    P, lam = Q[N], ca.mtimes(Q[N], d[N]) + st['q'][N]
    L, diagonal, c = [None] * N, [None] * N, [None] * N
    for k in reversed(range(N)):
        BP = ca.mtimes(B[k].T, P)
        L[k], diagonal[k] = ca.mtimes(BP, A[k]) + S[k], ca.mtimes(BP, B[k]) + R[k]
        c[k] = st['r'][k] + ca.mtimes(S[k], d[k]) + ca.mtimes(B[k].T, lam)
        lam = ca.mtimes(Q[k], d[k]) + st['q'][k] + ca.mtimes(A[k].T, lam)
        P = Q[k] + ca.mtimes(A[k].T, ca.mtimes(P, A[k]))
    Hc = ca.SX(N * nu, N * nu)
    M = ca.SX((N + 1) * nx, N * nu)
    for j in range(N):
        cols = slice(j * nu, (j + 1) * nu)
        Hc[cols, cols] = 0.5 * (diagonal[j] + diagonal[j].T)
        for k in range(j + 1, N + 1):
            M[k * nx:(k + 1) * nx, cols] = G[k, j]
            if k < N:
                Hc[k * nu:(k + 1) * nu, cols] = block = ca.mtimes(L[k], G[k, j])
                Hc[cols, k * nu:(k + 1) * nu] = block.T
    C = ca.vertcat(*[ca.mtimes(L[j], D[j]) for j in range(N)])
    return ca.vertcat(*d), ca.vertcat(*D), M, Hc, ca.vertcat(*c), C


@dataclass
class Prepared:
    """The condensed QP of one step, around the linearization point w (nw,), lam_g (ng,), for p (np,)."""

    w: np.ndarray
    p: np.ndarray
    x0: np.ndarray        # (nx,) the initial state assumed (that of w)
    Hc: np.ndarray        # (nU, nU), positive definite
    L: np.ndarray         # (nU, nU) its lower Cholesky factor
    c: np.ndarray         # (nU,)
    C: np.ndarray         # (nU, nx): c + C Δx0
    lo: np.ndarray
    hi: np.ndarray        # (nU,) bounds of dU
    d: np.ndarray         # (nX,) dX = d + D Δx0 + M dU
    D: np.ndarray
    M: np.ndarray
    H: np.ndarray         # (nnz,) the Lagrangian Hessian's nonzeros
    grad: np.ndarray      # (nw,) cost gradient
    J: np.ndarray         # (nnz,) the constraint Jacobian's nonzeros
    regularized: float    # added to Hc's diagonal to make it positive definite (0: none)


class RealTimeIteration:
    """Prepare/feedback of the RTI step of ``tr`` (a transcription). Its two phases beyond the QP are each one
    SX Function of the NLP (the exact Lagrangian Hessian and the Jacobian sqpmethod's first iteration uses,
    condensing, recovering the step): ``options`` (jit, compiler, jit_options) compiles and caches them as
    solvers.compiled does an nlpsol (beyond MAX_COMPILED instructions they are interpreted, and it says so on
    stderr); without jit they are interpreted."""

    def __init__(self, tr, options: dict = None):
        self.G = self.check(tr)                  # (ng, nx): lbg - g moves by G Δx0
        self.tr = tr
        (_, xrows), (_, urows) = tr._layout['x'], tr._layout['u']
        self.X, self.U = xrows.ravel(), urows.ravel()
        self.u0 = urows[0]
        self.lbu, self.ubu = tr.lbw[self.U], tr.ubw[self.U]   # (nU,) bounds of the controls
        self.nx = tr.p_x0.numel()
        self.x0_rows = xrows[0]
        options = options or {}

        functions = self._functions()
        plain = [ca.Function(*f) for f in functions]
        size = sum(f.n_instructions() for f in plain)
        jit = options.get('jit', False)
        if jit and size > MAX_COMPILED:
            print(f'[nmpc_ros] rti_split: its functions for N = {tr.N} have {size} instructions, more than the '
                  f'{MAX_COMPILED} that compile in about a minute (condensing grows as N^2): interpreted, not '
                  'compiled', file=sys.stderr, flush=True)
        jit = jit and size <= MAX_COMPILED
        self._prepare, self._expand = (Buffered(compiled_function(*f, options) if jit else g, dense=True)
                                       for f, g in zip(functions, plain))
        self.status = None   # the last box QP's active set (warm start of the next)
        self.qp = qpoases(self.U.size)  # when the pivoting does not converge (an ill-conditioned Hc)
        self.solved_by = None  # the last feedback's QP solver: 'pivoting' or 'qpOASES'

    def stages(self, J, H, grad, residual) -> dict:
        """The stage blocks of the linearized problem (lists over knots k, as expressions): dx_{k+1} = A_k dx_k
        + B_k du_k + b_k from the constraint Jacobian J and residual lbg - g (dx_0 = b_init + G Δx0); cost
        ½ dx'Q dx + du'S dx + ½ du'R du + q'dx + r'du per knot from the Hessian H and the gradient grad."""
        (_, xrows), (_, urows) = self.tr._layout['x'], self.tr._layout['u']
        x, u = [r.tolist() for r in xrows], [r.tolist() for r in urows]
        row = [list(range(k * self.nx, (k + 1) * self.nx)) for k in range(len(x))]  # rows defining x_k
        N = len(u)
        return {'A': [-J[row[k + 1], x[k]] for k in range(N)], 'B': [-J[row[k + 1], u[k]] for k in range(N)],
                'b': [residual[row[k + 1]] for k in range(N)], 'b_init': residual[row[0]],
                'Q': [H[x[k], x[k]] for k in range(N + 1)], 'S': [H[u[k], x[k]] for k in range(N)],
                'R': [H[u[k], u[k]] for k in range(N)], 'q': [grad[x[k]] for k in range(N + 1)],
                'r': [grad[u[k]] for k in range(N)]}

    def _functions(self) -> tuple:
        """(name, inputs, outputs) of rti_prepare (w, p, lam_g) -> (Hc, c, C, d, D, M, the Hessian's and the
        Jacobian's nonzeros, the cost gradient) and of rti_expand (those nonzeros and gradient, w, p, d, D, M,
        Δx0, dU) -> (w + dw, lam_x, lam_g, p with x0, f, g, the transcription's reader outputs there)."""
        tr, X, U, nx = self.tr, self.X.tolist(), self.U.tolist(), self.nx
        nlp = tr.nlp
        w, p = nlp['x'], nlp['p']
        nw, nU = w.numel(), len(U)
        lam = ca.SX.sym('lam_g', nlp['g'].numel())
        H = ca.hessian(nlp['f'] + ca.dot(lam, nlp['g']), w)[0]
        grad, J = ca.gradient(nlp['f'], w), ca.jacobian(nlp['g'], w)
        d, D, M, Hc, c, C = condense(self.stages(J, H, grad, ca.DM(tr.lbg) - nlp['g']), self.G[:nx])
        nonzeros = [ca.vertcat(*H.nonzeros()), ca.vertcat(*J.nonzeros()), grad]
        prepare = ('rti_prepare', [w, p, lam], [Hc, c, C, d, D, M] + nonzeros)

        h, j, g0 = ca.SX.sym('h', H.nnz()), ca.SX.sym('j', J.nnz()), ca.SX.sym('grad', nw)
        w0, p0 = ca.SX.sym('w', nw), ca.SX.sym('p', p.numel())
        d0, D0, M0 = ca.SX.sym('d', d.numel()), ca.SX.sym('D', *D.shape), ca.SX.sym('M', *M.shape)
        dx0, dU = ca.SX.sym('dx0', nx), ca.SX.sym('dU', nU)
        Hm, Jm = ca.SX(H.sparsity(), h), ca.SX(J.sparsity(), j)
        dw = ca.SX(nw, 1)
        dw[X], dw[U] = d0 + ca.mtimes(D0, dx0) + ca.mtimes(M0, dU), dU
        r = ca.mtimes(Hm, dw) + g0
        # the QP's stationarity H dw + grad + J'lam_g + lam_x = 0, lam_x nonzero on active bounds only
        back = list(range(len(X) - 1, -1, -1))   # JX' lam_g = -r_X is lower triangular in reverse order
        lam_g = -substitute(Jm[:, X].T[back, back], r[X][back])[back]
        lam_x = ca.SX(nw, 1)
        lam_x[U] = -(r[U] + ca.mtimes(Jm[:, U].T, lam_g))
        w1, p1 = w0 + dw, ca.vertcat(w0[self.x0_rows.tolist()] + dx0, p0[nx:])
        f1, g1 = ca.Function('fg', [w, p], [nlp['f'], nlp['g']])(w1, p1)
        expand = ('rti_expand', [h, j, g0, w0, p0, d0, D0, M0, dx0, dU],
                  [w1, lam_x, lam_g, p1, f1, g1, *tr.reader(w1, p1)])
        return prepare, expand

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
        G = -ca.evalf(dgdx0).full()
        nx, (_, xrows), (_, urows) = p_x0.numel(), tr._layout['x'], tr._layout['u']
        knot = np.full(tr.lbw.size, -1)          # the knot of each variable (state x_k, control u_k)
        knot[xrows.ravel()] = np.repeat(np.arange(len(xrows)), nx)
        knot[urows.ravel()] = np.repeat(np.arange(len(urows)), urows.shape[1])
        rows, cols = ca.jacobian_sparsity(nlp['g'], nlp['x']).get_triplet()
        defines = np.array(rows) // nx            # row i defines a state of knot i // nx
        states = np.isin(np.array(cols), X)
        lam = ca.SX.sym('lam', nlp['g'].numel())
        h_rows, h_cols = ca.hessian(nlp['f'] + ca.dot(lam, nlp['g']), nlp['x'])[0].sparsity().get_triplet()
        blocks = [ca.jacobian(nlp['g'][k * nx:(k + 1) * nx], nlp['x'][xrows[k].tolist()]) for k in range(len(xrows))]
        identity = all(b.is_constant() and np.array_equal(ca.evalf(b).full(), np.eye(nx)) for b in blocks)
        owner = knot[np.array(cols)]             # states: of the knot the row defines or the one before; controls:
        stagewise = np.where(states, (owner == defines) | (owner == defines - 1), owner == defines - 1)  # before
        if not (identity and np.all(stagewise) and np.array_equal(knot[h_rows], knot[h_cols]) and not np.any(G[nx:])):
            raise ValueError('rti_split: condensing needs stage-wise dynamics x_{k+1} = F(x_k, u_k) (multiple '
                             'shooting) and a cost that couples no two knots')
        return G

    def prepare(self, w, lam_g, p) -> Prepared:
        """The condensed QP around (w, lam_g) for parameters p whose x0 part is ignored (w's own x0 is used)."""
        p = np.array(p, float)
        x0 = w[self.x0_rows]
        p[:self.nx] = x0
        Hc, c, C, d, D, M, h, jac, grad = self._prepare(w, p, lam_g)
        if not (np.all(np.isfinite(Hc)) and np.all(np.isfinite(c)) and np.all(np.isfinite(C))):
            raise FloatingPointError(f'condensing overflowed: the state sensitivities over {self.tr.N} intervals '
                                     'grow beyond floating point (an unstable model over a long horizon); use fewer '
                                     'intervals or the solver rti')
        regularized = 0.0
        try:
            L = np.linalg.cholesky(Hc)
        except np.linalg.LinAlgError:  # not positive definite: its lowest eigenvalue lifted to REGULARIZATION
            regularized = REGULARIZATION * max(1.0, np.abs(Hc).max()) - np.linalg.eigvalsh(Hc)[0]
            Hc = Hc + regularized * np.eye(Hc.shape[0])
            L = np.linalg.cholesky(Hc)
        u = w[self.U]
        return Prepared(w=np.array(w, float), p=p, x0=x0, Hc=Hc, L=L, c=c[:, 0], C=C, lo=self.lbu - u,
                        hi=self.ubu - u, d=d[:, 0], D=D, M=M, H=h[:, 0], grad=grad[:, 0], J=jac[:, 0],
                        regularized=regularized)

    def feedback(self, q: Prepared, x0):
        """(u_0 (nu,), dU (nU,)) for the measured state x0 (nx,): the one QP solve of the step."""
        c = q.c + q.C @ (np.asarray(x0, float) - q.x0)
        try:
            dU, self.status, _ = box_qp(q.Hc, c, q.lo, q.hi, self.status, PIVOTING_ITER, q.L)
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
        parameters p with x0, the NLP's cost f and constraints g (ng,) there, the transcription's ``read`` of
        w + dw); the multipliers from the QP's stationarity (lam_x nonzero on active bounds only)."""
        w, lam_x, lam_g, p, f, g, *read = self._expand(q.H, q.J, q.grad, q.w, q.p, q.d, q.D, q.M,
                                                       np.asarray(x0, float) - q.x0, dU)
        return w[:, 0], lam_x[:, 0], lam_g[:, 0], p[:, 0], float(f[0, 0]), g[:, 0], self.tr.values(read)
