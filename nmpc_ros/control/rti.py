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
Preparation and recovery are each one MX Function of the NLP's stages (one stage's derivatives mapped over
the N stages, then condensing by the stage recursions of ``condense``, O(N² nx² nu) operations instead of the
dense products' O(N³)): their code grows with N, not N² (the whole NLP's derivatives as SX were 1.8 MB of
machine code for the cart-pole, fetched again at each step). They are compiled once and cached with ``jit``.

Needs multiple shooting on a fixed horizon: constraints that are all equalities with one row per state variable
(the initial state and the dynamics x_{k+1} - F(x_k, u_k)), a cost that couples no two knots, unbounded states
(soft state bounds), and an NLP that is the one of its stages (checked at a random point): else ValueError.
Condensing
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
from scipy.linalg.lapack import dposv

from ..buffered import Buffered
from ..ddp.casadi_derivatives import discrete_stage, stage_data_size, terminal_function
from ..solvers import compiled_function

TOL = 1e-10             # box-QP feasibility and sign tolerance (scaled by the data)
REGULARIZATION = 1e-9   # a condensed Hessian that is not positive definite gets this (relative) lowest eigenvalue
_libc = ctypes.CDLL(None)
PIVOTING_ITER = 25      # block principal pivoting iterations before the QP goes to qpOASES


def box_qp(H, c, lo, hi, status=None, max_iter: int = 100, factor=None):
    """min ½ x'H x + c'x s.t. lo <= x <= hi for a positive definite H (n, n), by block principal pivoting
    (all wrong variables change sides at once; one at a time, the last wrong one, when that stops making
    progress, which ends in finitely many steps). status (n,) in {-1: at lo, 0: free, 1: at hi} is the
    guess of the active set (None: all free); factor: H's Cholesky factor in its lower triangle (the upper
    one is not read), which solves an iteration with every variable free (one triangular pair instead of a
    factorization). Returns (x (n,), status, iterations); RuntimeError if max_iter is reached."""
    n = c.size
    s = np.zeros(n, int) if status is None else np.where(np.isfinite(np.where(status < 0, lo, hi)), status, 0)
    scale = TOL * (1.0 + np.abs(c).max(initial=0.0))
    below, above = lo - scale, hi + scale
    best, stalled = n + 1, 0
    for it in range(1, max_iter + 1):
        free = s == 0
        if factor is not None and free.all():  # the unconstrained minimum: feasible, or the bounds it violates
            x = cho_solve((factor, True), -c, check_finite=False)
            wrong = (x < below) | (x > above)
        else:
            x = np.where(s < 0, lo, np.where(s > 0, hi, 0.0))
            F = np.flatnonzero(free)
            if F.size:  # H_FF x_F = -(c_F + H_FB x_B); x is 0 on F here, so H_F: x is H_FB x_B
                HF = H[F]
                _, x[F], info = dposv(HF[:, F], -(c[F] + HF @ x), lower=1)   # (H_FF: positive definite)
                if info:
                    raise np.linalg.LinAlgError(f'box QP: LAPACK dposv failed on the free block (info {info})')
            grad = H @ x + c
            wrong = (free & ((x < below) | (x > above))) | ((s < 0) & (grad < -scale)) | ((s > 0) & (grad > scale))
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


def _reversed(M: ca.MX, width: int) -> ca.MX:
    """M's blocks of ``width`` columns in reverse order (mapaccum runs forward; the recursions run backward)."""
    n = M.size2() // width
    return M[:, [b * width + i for b in reversed(range(n)) for i in range(width)]]


def condense(A, B, b, b_init, Q, S, R, q, r, QN, qN, G0) -> tuple:
    """(d, Hc, c, C) of the condensed QP from the stage blocks (MX, horizontally concatenated over the
    stages k < N: A, B (nx, N·nx), (nx, N·nu); b (nx, N); Q, S, R, q, r likewise; QN (nx, nx), qN (nx, 1);
    b_init (nx, 1); G0 (nx, nx) dx_0's sensitivity to Δx0), by the stage recursions mapped over the stages
    (code that grows with N, not N²; O(N² nx² nu) operations). Forward: the offsets d_{k+1} = A_k d_k + b_k,
    D_{k+1} = A_k D_k (D_0 = G0) and the state sensitivities G_k = [dx_k/du_0 ... dx_k/du_{N-1}] (nx, N·nu),
    G_{k+1} = A_k G_k + B_k in column block k. Backward, from P_N = QN, λ_N = QN d_N + qN: the cost-to-go of a
    state deviation P_k = Q_k + A_k'P_{k+1}A_k, λ_k = Q_k d_k + q_k + A_k'λ_{k+1}, and L_k = B_k'P_{k+1}A_k +
    S_k. Then row block i of Hc is L_i G_i below its diagonal, B_i'P_{i+1}B_i + R_i on it; C_j = L_j D_j and
    c_j = r_j + S_j d_j + B_j'λ_{j+1}."""
    nx, N = b.size1(), b.size2()
    nu = B.size2() // N
    nU = N * nu
    Ak, Bk, bk, e = ca.SX.sym('A', nx, nx), ca.SX.sym('B', nx, nu), ca.SX.sym('b', nx), ca.SX.sym('e', 1, N)
    dk, Dk, Gk = ca.SX.sym('d', nx), ca.SX.sym('D', nx, nx), ca.SX.sym('G', nx, nU)
    Gn = ca.mtimes(Ak, Gk) + ca.kron(e, Bk)
    forward = ca.Function('rti_forward', [dk, Dk, Gk, Ak, Bk, bk, e],
                          [ca.mtimes(Ak, dk) + bk, ca.mtimes(Ak, Dk), Gn, Gn.T]).mapaccum('rti_forward', N, 3)
    one_hot = ca.densify(ca.reshape(ca.DM.eye(N), 1, N * N))        # [e_0', ..., e_{N-1}']: stage k's column block
    d1, D1, _, Mt = forward(b_init, G0, ca.DM.zeros(nx, nU), A, B, b, one_hot)
    d = ca.horzcat(b_init, d1)                                      # (nx, N + 1)
    Pk, lk, Qk, Sk, Rk, qk, rk = (ca.SX.sym(n, *shape) for n, shape in
                                  (('P', (nx, nx)), ('lam', (nx, 1)), ('Q', (nx, nx)), ('S', (nu, nx)),
                                   ('R', (nu, nu)), ('q', (nx, 1)), ('r', (nu, 1))))
    BP = ca.mtimes(Bk.T, Pk)
    backward = ca.Function('rti_backward', [Pk, lk, Ak, Bk, Qk, Sk, Rk, qk, rk, dk],
                           [Qk + ca.mtimes(Ak.T, ca.mtimes(Pk, Ak)), ca.mtimes(Qk, dk) + qk + ca.mtimes(Ak.T, lk),
                            ca.mtimes(BP, Ak) + Sk, ca.mtimes(BP, Bk) + Rk,
                            rk + ca.mtimes(Sk, dk) + ca.mtimes(Bk.T, lk)]).mapaccum('rti_backward', N, 2)
    _, _, Lr, diag_r, c_r = backward(QN, ca.mtimes(QN, d[:, N]) + qN, _reversed(A, nx), _reversed(B, nu),
                                     _reversed(Q, nx), _reversed(S, nx), _reversed(R, nu), _reversed(q, 1),
                                     _reversed(r, 1), _reversed(d[:, :N], 1))
    Lall, diag, c = _reversed(Lr, nx), _reversed(diag_r, nu), _reversed(c_r, 1)
    Gt = ca.horzcat(ca.DM.zeros(nU, nx), Mt[:, :(N - 1) * nx])       # G_i' (nU, nx) for i < N
    Li, Di, Gi, diag_i = ca.SX.sym('L', nu, nx), ca.SX.sym('D', nx, nx), ca.SX.sym('Gt', nU, nx), ca.SX.sym('H', nu, nu)
    rows = ca.Function('rti_rows', [Li, Di, Gi, diag_i, e],
                       [ca.mtimes(Gi, Li.T), ca.kron(e.T, 0.5 * (diag_i + diag_i.T)), ca.mtimes(Li, Di).T]).map(N)
    lower_t, diagonal_t, Ct = rows(Lall, ca.horzcat(G0, D1[:, :(N - 1) * nx]), Gt, diag, one_hot)
    Hc = lower_t + lower_t.T + diagonal_t                           # (strictly lower) + (upper) + the blocks
    return ca.vec(d), Hc, ca.vec(c), Ct.T


@dataclass
class Prepared:
    """The condensed QP of one step, around the linearization point w (nw,), lam_g (ng,), for p (np,)."""

    w: np.ndarray
    p: np.ndarray
    x0: np.ndarray        # (nx,) the initial state assumed (that of w)
    Hc: np.ndarray        # (nU, nU), positive definite
    L: np.ndarray         # (nU, nU) its Cholesky factor in the lower triangle (the upper one is Hc's)
    c: np.ndarray         # (nU,)
    C: np.ndarray         # (nU, nx): c + C Δx0
    k: np.ndarray         # (nU,)
    K: np.ndarray         # (nU, nx): the QP's unconstrained minimum k + K Δx0 = -Hc⁻¹(c + C Δx0)
    u0: np.ndarray        # (nu,) w's first control
    lo: np.ndarray
    hi: np.ndarray        # (nU,) bounds of dU
    d: np.ndarray         # (nX,) the state increments' offsets: dX = d at Δx0 = 0, dU = 0
    blocks: np.ndarray    # the stage blocks A, B, Q, S, R, q, r, QN, qN packed (for the recovery)
    regularized: float    # added to Hc's diagonal to make it positive definite (0: none)


class RealTimeIteration:
    """Prepare/feedback of the RTI step of ``tr`` (a multiple-shooting transcription). Its two phases beyond the
    QP are each one MX Function of the NLP's stages: the stage's exact Lagrangian Hessian, Jacobian and gradient
    (those sqpmethod's first iteration uses on the same NLP) mapped over the stages, then condensing; and the
    recovery of the step. ``options`` (jit, compiler, jit_options) compiles and caches them as
    solvers.compiled does an nlpsol; without jit they are interpreted."""

    def __init__(self, tr, options: dict = None):
        self.G = self.check(tr)                  # (ng, nx): lbg - g moves by G Δx0
        self.tr = tr
        (_, xrows), (_, urows) = tr._layout['x'], tr._layout['u']
        self.X, self.U = xrows.ravel(), urows.ravel()
        self.u0 = urows[0]
        self.lbu, self.ubu = tr.lbw[self.U], tr.ubw[self.U]   # (nU,) bounds of the controls
        self.nx, self.nu = tr.p_x0.numel(), urows.shape[1]
        self.x0_rows = xrows[0]
        self.discrete = discrete_stage(tr.ocp, tr.integrate, tr.steps)
        self.terminal = terminal_function(tr.ocp)
        self.fg = self._fg()
        self._same_nlp()
        options = options or {}
        jit = options.get('jit', False)
        self._prepare, self._expand = (Buffered(compiled_function(*f, options) if jit else ca.Function(*f))
                                       for f in self._functions())   # (dense outputs: their elements, flat)
        expand = self._expand.function   # its last outputs are the transcription's reader's
        self._read_shapes = [expand.size_out(i) for i in range(expand.n_out() - tr.reader.n_out(), expand.n_out())]
        self.status = None   # the last box QP's active set (warm start of the next)
        self._all_free = np.zeros(self.U.size, int)   # (read only)
        self._all_free.flags.writeable = False
        self.qp = qpoases(self.U.size)  # when the pivoting does not converge (an ill-conditioned Hc)
        self.solved_by = None  # the last feedback's QP solver: 'pivoting' or 'qpOASES'

    def _knots(self, w, p) -> tuple:
        """(X (nx, N+1), U (nu, N), the stage data R (·, N+1), h) of the NLP's w (nw,) and p (np,), MX."""
        ocp, nx, N = self.tr.ocp, self.nx, self.tr.N
        start = nx + 1 + (N + 1) * ocp.nr                # p = [x0; T; r_0 .. r_N; the cost weights]
        R = ca.reshape(p[nx + 1:start], ocp.nr, N + 1)
        if p.numel() > start:
            R = ca.vertcat(R, ca.repmat(p[start:], 1, N + 1))
        return (ca.reshape(w[self.X.tolist()], nx, N + 1), ca.reshape(w[self.U.tolist()], self.nu, N), R,
                p[nx] / N)

    def _fg(self) -> ca.Function:
        """(w, p) -> (f, g) of the NLP from its stages: g = [x_0 - x0; x_{k+1} - F(x_k, u_k)], f = Σ q_k + Φ."""
        tr, nx, N = self.tr, self.nx, self.tr.N
        w, p = ca.MX.sym('w', tr.lbw.size), ca.MX.sym('p', tr.nlp['p'].numel())
        X, U, R, h = self._knots(w, p)
        x, u, r, hs = (ca.SX.sym(n, k) for n, k in (('x', nx), ('u', self.nu), ('r', stage_data_size(tr.ocp)),
                                                     ('h', 1)))
        interval = ca.Function('rti_interval', [x, u, r, hs], list(self.discrete(x, u, r, hs))).map(N)
        F, q = interval(X[:, :N], U, R[:, :N], h)
        g = ca.vertcat(X[:, 0] - p[:nx], ca.vec(X[:, 1:] - F))
        return ca.Function('rti_fg', [w, p], [ca.sum2(q) + self.terminal(X[:, N], R[:, N])[0], g])

    def _same_nlp(self):
        """ValueError unless the stage functions give the transcription's own NLP (f and g at a random point)."""
        tr = self.tr
        rng = np.random.default_rng(0)
        w, p = rng.normal(size=tr.lbw.size), rng.normal(size=tr.nlp['p'].numel())
        p[self.nx] = 1.0 + abs(p[self.nx])   # the horizon T > 0
        mine = [v.full().ravel() for v in self.fg(w, p)]
        nlp = ca.Function('nlp', [tr.nlp['x'], tr.nlp['p']], [tr.nlp['f'], tr.nlp['g']])
        theirs = [v.full().ravel() for v in nlp(w, p)]
        if not all(np.allclose(a, b, rtol=1e-9, atol=1e-9) for a, b in zip(mine, theirs)):
            raise ValueError(f'rti_split: the NLP of {tr.name} is not the one of its stages (x_k+1 = F(x_k, u_k) by '
                             'the integrator, the running and terminal costs): it cannot be condensed stage by stage')

    def _functions(self) -> tuple:
        """(name, inputs, outputs) of rti_prepare (w, p, lam_g) -> (Hc, [c C], d, the stage blocks packed) and
        of rti_expand (the stage blocks, w, p, d, Δx0, dU) -> (w + dw, lam_x, lam_g, f, [the largest constraint
        violation, Σ g], the transcription's reader outputs there)."""
        tr, nx, nu, N = self.tr, self.nx, self.nu, self.tr.N
        nw, ng, nU = tr.lbw.size, tr.lbg.size, self.U.size
        w, p, lam_g = ca.MX.sym('w', nw), ca.MX.sym('p', tr.nlp['p'].numel()), ca.MX.sym('lam_g', ng)
        X, U, R, h = self._knots(w, p)
        x, u, xn, lam = ca.SX.sym('x', nx), ca.SX.sym('u', nu), ca.SX.sym('xn', nx), ca.SX.sym('lam', nx)
        r, hs = ca.SX.sym('r', R.size1()), ca.SX.sym('h')
        F, cost = self.discrete(x, u, r, hs)
        z = ca.vertcat(x, u)
        Hz = ca.hessian(cost - ca.dot(lam, F), z)[0]   # of the stage's Lagrangian (its row: x_{k+1} - F = 0)
        gz, Fz = ca.gradient(cost, z), ca.jacobian(F, z)
        stage = ca.Function('rti_stage', [x, u, xn, lam, r, hs],
                            [Fz[:, :nx], Fz[:, nx:], F - xn, Hz[:nx, :nx], Hz[nx:, :nx], Hz[nx:, nx:], gz[:nx],
                             gz[nx:]]).map(N)
        A, B, b, Q, S, Rs, q, rs = stage(X[:, :N], U, X[:, 1:], ca.reshape(lam_g[nx:], nx, N), R[:, :N], h)
        _, qN, QN = self.terminal(X[:, N], R[:, N])
        G0 = ca.DM(self.G[:nx])
        d, Hc, c, C = condense(A, B, b, p[:nx] - X[:, 0], Q, S, Rs, q, rs, QN, qN, G0)
        blocks = [A, B, Q, S, Rs, q, rs, QN, qN]
        prepare = ('rti_prepare', [w, p, lam_g],
                   [ca.densify(v) for v in (Hc, ca.horzcat(c, C), d, ca.vertcat(*[ca.vec(v) for v in blocks]))])

        packed = ca.MX.sym('blocks', sum(v.numel() for v in blocks))
        parts, at = [], 0
        for v in blocks:
            parts.append(ca.reshape(packed[at:at + v.numel()], v.shape))
            at += v.numel()
        A, B, Q, S, Rs, q, rs, QN, qN = parts
        w0, p0 = ca.MX.sym('w', nw), ca.MX.sym('p', p.numel())
        d0, dx0, dU = ca.MX.sym('d', d.numel()), ca.MX.sym('dx0', nx), ca.MX.sym('dU', nU)
        Ud = ca.reshape(dU, nu, N)
        # dX = d + e: the linearized dynamics' response e_0 = G0 Δx0, e_{k+1} = A_k e_k + B_k dU_k
        ek, Ak, Bk, duk = ca.SX.sym('e', nx), ca.SX.sym('A', nx, nx), ca.SX.sym('B', nx, nu), ca.SX.sym('du', nu)
        response = ca.Function('rti_response', [ek, Ak, Bk, duk],
                               [ca.mtimes(Ak, ek) + ca.mtimes(Bk, duk)]).mapaccum('rti_response', N)
        e0 = ca.mtimes(G0, dx0)
        dX = d0 + ca.vec(ca.horzcat(e0, response(e0, A, B, Ud)))
        Xd = ca.reshape(dX, nx, N + 1)
        # the QP's stationarity H dw + grad + J'lam_g + lam_x = 0 stage by stage, lam_x nonzero on controls only:
        # lam_N = -r_xN, lam_k = A_k'lam_{k+1} - r_xk, lam_x,uk = B_k'lam_{k+1} - r_uk
        Qk, Sk, Rk, qk, rk, dx, du = (ca.SX.sym(n, *shape) for n, shape in
                                      (('Q', (nx, nx)), ('S', (nu, nx)), ('R', (nu, nu)), ('q', (nx, 1)),
                                       ('r', (nu, 1)), ('dx', (nx, 1)), ('du', (nu, 1))))
        residual = ca.Function('rti_residual', [Qk, Sk, Rk, qk, rk, dx, du],
                               [ca.mtimes(Qk, dx) + ca.mtimes(Sk.T, du) + qk,
                                ca.mtimes(Sk, dx) + ca.mtimes(Rk, du) + rk]).map(N)
        rx, ru = residual(Q, S, Rs, q, rs, Xd[:, :N], Ud)
        lam_N = -(ca.mtimes(QN, Xd[:, N]) + qN)
        lk, Ak, Bk, rxk, ruk = (ca.SX.sym(n, *shape) for n, shape in
                                (('lam', (nx, 1)), ('A', (nx, nx)), ('B', (nx, nu)), ('rx', (nx, 1)), ('ru', (nu, 1))))
        adjoint = ca.Function('rti_adjoint', [lk, Ak, Bk, rxk, ruk],
                              [ca.mtimes(Ak.T, lk) - rxk, ca.mtimes(Bk.T, lk) - ruk]).mapaccum('rti_adjoint', N, 1)
        lam_r, lam_u = adjoint(lam_N, _reversed(A, nx), _reversed(B, nu), _reversed(rx, 1), _reversed(ru, 1))
        order = np.argsort(np.concatenate([self.X, self.U])).tolist()   # w's rows from [X; U]
        dw = ca.vertcat(dX, dU)[order]
        lam_x = ca.vertcat(ca.DM.zeros(dX.numel()), ca.vec(_reversed(lam_u, 1)))[order]
        lam_g1 = ca.vertcat(ca.vec(_reversed(lam_r, 1)), lam_N)
        w1, p1 = w0 + dw, ca.vertcat(w0[self.x0_rows.tolist()] + dx0, p0[nx:])
        f1, g1 = self.fg(w1, p1)
        # the largest |g - lbg| (the constraints are equalities); Σ g tells a NaN in g, which fmax would skip
        violation = ca.vertcat(ca.norm_inf(g1 - ca.DM(tr.lbg)), ca.sum1(g1))
        expand = ('rti_expand', [packed, w0, p0, d0, dx0, dU],
                  [ca.densify(v) for v in (w1, lam_x, lam_g1, f1, violation, *tr.reader(w1, p1))])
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
        if not hasattr(tr, 'integrate') or tr._layout['T'].size:
            raise ValueError(f'rti_split: condensing needs multiple shooting on a fixed horizon, not {tr.name}')
        return G

    def prepare(self, w, lam_g, p) -> Prepared:
        """The condensed QP around (w, lam_g) for parameters p whose x0 part is ignored (w's own x0 is used)."""
        p = np.array(p, float)
        x0 = w[self.x0_rows]
        p[:self.nx] = x0
        Hc, cC, d, blocks = self._prepare(w, p, lam_g)
        nU = self.U.size
        Hc, cC = Hc.reshape((nU, nU), order='F'), cC.reshape((nU, 1 + self.nx), order='F')   # [c C]
        if not np.isfinite(Hc.sum() + cC.sum()):   # (a NaN or inf in either; or beyond overflow)
            raise FloatingPointError(f'condensing overflowed: the state sensitivities over {self.tr.N} intervals '
                                     'grow beyond floating point (an unstable model over a long horizon); use fewer '
                                     'intervals or the solver rti')
        regularized = 0.0
        rhs = -cC
        L, kK, info = dposv(Hc, rhs, lower=1)   # the Cholesky factor and -Hc⁻¹ [c C] in one LAPACK call
        if info > 0:  # not positive definite: its lowest eigenvalue lifted to REGULARIZATION
            regularized = REGULARIZATION * max(1.0, np.abs(Hc).max()) - np.linalg.eigvalsh(Hc)[0]
            Hc = Hc + regularized * np.eye(Hc.shape[0])
            L, kK, info = dposv(Hc, rhs, lower=1)
        if info:
            raise np.linalg.LinAlgError(f'condensed Hessian: LAPACK dposv failed (info {info})')
        u = w[self.U]
        return Prepared(w=w, p=p, x0=x0, Hc=Hc, L=L, c=cC[:, 0], C=cC[:, 1:], k=kK[:, 0],
                        K=kK[:, 1:], u0=w[self.u0], lo=self.lbu - u, hi=self.ubu - u, d=d, blocks=blocks,
                        regularized=regularized)

    def feedback(self, q: Prepared, x0, shift: int = 0):
        """(u_0 (nu,), dU (nU,)) for the measured state x0 (nx,): the one QP solve of the step. The last QP's
        active set, moved ``shift`` intervals on (its horizon started that much earlier; the last interval's
        repeated), is the guess of this one's. When it has no active bound and the unconstrained minimum is
        within the bounds, that is the solution (the pivoting's first iteration: two products and the bound
        test, no factor solved on the state's path); when it is not, the bounds it breaks are the pivoting's
        guess."""
        dx0 = np.asarray(x0, float) - q.x0
        if shift > 0 and self.status is not None and self.status.any():
            k = min(shift, self.tr.N)
            self.status = np.concatenate([self.status[k * self.nu:], np.tile(self.status[-self.nu:], k)])
        if self.status is None or not self.status.any():
            dU = q.k + q.K @ dx0
            if (dU >= q.lo).all() and (dU <= q.hi).all():
                self.status, self.solved_by = self._all_free, 'pivoting'
                return q.u0 + dU[:q.u0.size], dU
            self.status = np.where(dU < q.lo, -1, np.where(dU > q.hi, 1, 0))   # (the pivoting's next guess)
        c = q.c + q.C @ dx0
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
        return q.u0 + dU[:q.u0.size], dU

    def expand(self, q: Prepared, x0, dU):
        """The whole step of the feedback's solution dU for state x0: (w + dw (nw,), lam_x (nw,), lam_g (ng,), the
        NLP's cost f and its largest constraint violation there (for x0), the transcription's ``read`` of w + dw);
        the multipliers from the QP's stationarity (lam_x nonzero on active bounds only)."""
        w, lam_x, lam_g, f, (violation, g_sum), *read = self._expand(q.blocks, q.w, q.p, q.d,
                                                                     np.asarray(x0, float) - q.x0, dU)
        read = [r.reshape(shape, order='F') for r, shape in zip(read, self._read_shapes)]
        return (w, lam_x, lam_g, float(f[0]), float(violation) if np.isfinite(g_sum) else np.nan,
                self.tr.values(read))
