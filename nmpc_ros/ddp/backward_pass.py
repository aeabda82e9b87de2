"""The backward pass: the Riccati-like sweep from the last knot to the first, with box-constrained controls,
as one CasADi function (a stage function accumulated over the N stages in reverse).

At each stage the quadratic model of Q(δx, δu) = l + V'(F) is built from the stage derivatives; iLQR
keeps F to first order, DDP adds the contraction of V_x with F's second derivatives. The control step
solves the box QP of ``box_qp`` (U_k + δu within [u_lb, u_ub]); clamped controls get no feedback.
Levenberg-Marquardt regularization: ρ·I is added to Q_uu for the step and the gains (ρ -> ∞ tends to a
short gradient step); the value function is that of the quadratic model under the resulting policy.

The stage derivatives are expressions inside the sweep (``expand``): from the CasADi model, the sweep
takes the nominal itself and differentiates each stage as it visits it (DDP's second-order term as the
Hessian of V_x'F, exploiting the model's sparsity); derivatives computed outside (MuJoCo's) come in as
one matrix D (nd, N), a column per stage (see ``stacked``).
"""
from dataclasses import dataclass

import casadi as ca
import numpy as np

from . import box_qp
from .compiled import Compiled


@dataclass
class Policy:
    """Feedforward k (N, nu), gains K (N, nu, nx), and the expected cost change ΔJ(α) = α dV1 + α² dV2.
    K_unclamped (N, nu, nx): the gains as if no control were at a bound (-Q_uu⁻¹ Q_ux), for tracking a
    solution from a nearby state (a clamped control has no feedback in K)."""

    k: np.ndarray
    K: np.ndarray
    dV1: float
    dV2: float
    K_unclamped: np.ndarray

    def expected(self, alpha: float) -> float:
        return alpha * self.dV1 + alpha ** 2 * self.dV2


FIELDS = ('fx', 'fu', 'lx', 'lu', 'lxx', 'luu', 'lux')


def _shapes(nx, nu):
    """(rows, cols) of each of FIELDS."""
    return dict(zip(FIELDS, ((nx, nx), (nx, nu), (nx, 1), (nu, 1), (nx, nx), (nu, nu), (nu, nx))))


def stacked(nx: int, nu: int, N: int):
    """(horizon, expand) for BackwardPass from derivatives computed outside: the sweep takes D (nd, N), a
    column per stage of the FIELDS stacked column-major (``stack``), and the terminal [V_x; vec V_xx]."""
    shapes = _shapes(nx, nu)
    D, V0 = ca.MX.sym('D', sum(r * c for r, c in shapes.values()), N), ca.MX.sym('V', nx + nx * nx)

    def expand(column, u, Vx):
        d, i = {}, 0
        for name in FIELDS:
            r, c = shapes[name]
            d[name], i = ca.reshape(column[i:i + r * c], r, c), i + r * c
        return d, None
    return ([D, V0], D, V0), expand


def stack(d: dict) -> np.ndarray:
    """D (nd, N) for ``stacked`` from stage arrays d (name -> (N, rows, cols), or (N, rows) for a vector)."""
    columns = []
    for name in FIELDS:
        a = np.asarray(d[name])
        a = a[:, :, None] if a.ndim == 2 else a
        columns.append(a.transpose(0, 2, 1).reshape(len(a), -1))  # each stage's matrix column-major
    return np.hstack(columns).T


def _stage(nx, nu, ns, expand, bounded) -> ca.Function:
    """(V = [V_x; vec V_xx] at k+1, the stage's data s, the bounds' terms [g; h] at x_k, U_k, bounds, ρ,
    the weight w2 of DDP's second-order term (0: iLQR's model), warm start) -> (V at k, k_k, vec K_k,
    dV1, dV2, ok, vec K_unclamped). bounded False: the controls have no finite bound (a plain Newton step)."""
    V = ca.SX.sym('V', nx + nx * nx)
    Vx, Vxx = V[:nx], ca.reshape(V[nx:], nx, nx)
    s, al = ca.SX.sym('s', ns), ca.SX.sym('al', 2 * nx)
    U, lo, hi, rho, w2, warm = (ca.SX.sym(n, k) for n, k in (('U', nu), ('lo', nu), ('hi', nu), ('rho', 1),
                                                             ('w2', 1), ('k0', nu)))
    d, second = expand(s, U, Vx)
    A, B, lu, luu, lux = d['fx'], d['fu'], d['lu'], d['luu'], d['lux']
    lx, lxx = d['lx'] + al[:nx], d['lxx'] + ca.diag(al[nx:])
    Qx, Qu = lx + A.T @ Vx, lu + B.T @ Vx
    VB = Vxx @ B
    Qxx, Quu, Qux = lxx + A.T @ Vxx @ A, luu + B.T @ VB, lux + VB.T @ A
    if second is not None:
        H = w2 * second
        Qxx, Quu, Qux = Qxx + H[:nx, :nx], Quu + H[nx:, nx:], Qux + H[nx:, :nx]
    Quu = (Quu + Quu.T) / 2
    H = Quu + rho * ca.SX.eye(nu)
    if bounded:
        k, free, Hinv, ok = box_qp.solve(H, Qu, lo - U, hi - U, warm)
    else:
        Hinv, free, ok = ca.inv(H), ca.DM.ones(nu), box_qp.positive_definite(H)
        k = -Hinv @ Qu
    F = ca.diag(free)
    K = -F @ Hinv @ F @ Qux
    Vx_new = Qx + K.T @ Quu @ k + K.T @ Qu + Qux.T @ k
    Vxx_new = Qxx + K.T @ Quu @ K + K.T @ Qux + Qux.T @ K
    Vxx_new = (Vxx_new + Vxx_new.T) / 2
    K_unclamped = -ca.solve(H, Qux)
    return ca.Function('stage', [V, s, al, U, lo, hi, rho, w2, warm],
                       [ca.vertcat(Vx_new, ca.reshape(Vxx_new, nx * nx, 1)), k, ca.reshape(K, nu * nx, 1),
                        ca.dot(k, Qu), 0.5 * ca.dot(k, Quu @ k), ok, ca.reshape(K_unclamped, nu * nx, 1)])


class BackwardPass:
    """The sweep for N stages of nx states and nu controls, one compiled call.

    horizon = (inputs, S, V0): the MX symbols it takes for the nominal, and as expressions of them the
    stages' data S (ns, N, stage order) and the terminal value [V_x; vec V_xx]. expand(s, u, Vx) -> (d,
    second): a stage's derivatives d (FIELDS -> SX) and DDP's second-order term (nz, nz; None: iLQR) as
    expressions of its data s (ns,), its control u and the next value gradient Vx. bounded: some control
    has a finite bound (the box QP); jit: compiled."""

    def __init__(self, nx: int, nu: int, N: int, horizon, expand, bounded: bool = True, jit: bool = True):
        self.nx, self.nu, self.N = nx, nu, N
        self._no_warm = np.zeros((N, nu))
        inputs, S, V0 = horizon
        stages = _stage(nx, nu, S.size1(), expand, bounded).mapaccum('stages', N)
        al, U, k0 = ca.MX.sym('al', 2 * nx, N + 1), ca.MX.sym('U', nu, N), ca.MX.sym('k0', nu, N)
        lo, hi, rho, w2 = ca.MX.sym('lo', nu), ca.MX.sym('hi', nu), ca.MX.sym('rho'), ca.MX.sym('w2')
        rev = list(range(N - 1, -1, -1))  # last stage first
        rep = lambda v: ca.repmat(v, 1, N)  # noqa: E731
        V = V0 + ca.vertcat(al[:nx, N], ca.vec(ca.diag(al[nx:, N])))  # the bounds' term at x_N
        _, k, K, dV1, dV2, ok, Ku = stages(V, S[:, rev], al[:, rev], U[:, rev], rep(lo), rep(hi), rep(rho),
                                           rep(w2), k0[:, rev])
        finite = ca.mmin(ca.fabs(ca.vertcat(k, K)) < ca.inf)  # 0 if some gain is NaN or infinite
        self._sweep = Compiled(ca.Function('sweep', inputs + [al, U, lo, hi, rho, w2, k0],
                                           [k[:, rev], K[:, rev], ca.sum2(dV1), ca.sum2(dV2),
                                            ca.fmin(ca.mmin(ok), finite), Ku[:, rev]]), jit)

    def __call__(self, nominal, al, U, u_lb, u_ub, rho: float, w2: float = 1.0, k_warm=None):
        """The policy for the nominal (the arrays of the horizon's inputs), the bounds' terms al (N+1, 2nx:
        gradient, then diagonal Hessian, per knot) and the nominal controls U (N, nu); w2: weight of DDP's
        second-order term. None when some Q_uu is not positive definite on its free controls, or a value is
        not finite (raise ρ)."""
        N, nx, nu = self.N, self.nx, self.nu
        k0 = self._no_warm if k_warm is None else k_warm
        k, K, dV1, dV2, ok, Ku = self._sweep(*nominal, al.T, U.T, u_lb, u_ub, rho, w2, k0.T)
        if not ok[0, 0] > 0.5:
            return None
        gains = lambda G: G.T.copy().reshape(N, nx, nu).transpose(0, 2, 1)  # noqa: E731  (nu·nx, N) -> (N, nu, nx)
        return Policy(k.T.copy(), gains(K), float(dV1[0, 0]), float(dV2[0, 0]), gains(Ku))
