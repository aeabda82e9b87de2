"""The backward pass: the Riccati-like sweep from the last knot to the first, with box-constrained controls,
as one CasADi function (a stage function accumulated over the N stages in reverse).

At each stage the quadratic model of Q(δx, δu) = l + V'(F) is built from the stage derivatives; iLQR
keeps F to first order, DDP adds the contraction of V_x with F's second derivatives. The control step
solves the box QP of ``box_qp`` (U_k + δu within [u_lb, u_ub]); clamped controls get no feedback.
Levenberg-Marquardt regularization: ρ·I is added to Q_uu for the step and the gains (ρ -> ∞ tends to a
short gradient step); the value function is that of the quadratic model under the resulting policy.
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


def _stage(nx, nu, second_order, bounded) -> ca.Function:
    """(V = [V_x; vec V_xx] at k+1, stage derivatives, U_k, bounds, ρ, warm start) -> (V at k, k_k, vec K_k,
    dV1, dV2, ok, vec K_unclamped). bounded False: the controls have no finite bound (a plain Newton step)."""
    nz = nx + nu
    V = ca.SX.sym('V', nx + nx * nx)
    Vx, Vxx = V[:nx], ca.reshape(V[nx:], nx, nx)
    A, B = ca.SX.sym('fx', nx, nx), ca.SX.sym('fu', nx, nu)
    lx, lu = ca.SX.sym('lx', nx), ca.SX.sym('lu', nu)
    lxx, luu, lux = ca.SX.sym('lxx', nx, nx), ca.SX.sym('luu', nu, nu), ca.SX.sym('lux', nu, nx)
    fzz = ca.SX.sym('fzz', nx, nz * nz)
    U, lo, hi, rho, warm = (ca.SX.sym(n, s) for n, s in (('U', nu), ('lo', nu), ('hi', nu), ('rho', 1), ('k0', nu)))
    Qx, Qu = lx + A.T @ Vx, lu + B.T @ Vx
    VB = Vxx @ B
    Qxx, Quu, Qux = lxx + A.T @ Vxx @ A, luu + B.T @ VB, lux + VB.T @ A
    if second_order:
        H = ca.reshape(Vx.T @ fzz, nz, nz)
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
    inputs = [V, A, B, lx, lu, lxx, luu, lux] + ([fzz] if second_order else []) + [U, lo, hi, rho, warm]
    K_unclamped = -ca.solve(H, Qux)
    return ca.Function('stage', inputs, [ca.vertcat(Vx_new, ca.reshape(Vxx_new, nx * nx, 1)), k,
                                         ca.reshape(K, nu * nx, 1), ca.dot(k, Qu), 0.5 * ca.dot(k, Quu @ k), ok,
                                         ca.reshape(K_unclamped, nu * nx, 1)])


def _columns(a):
    """(N, ...) stage arrays in reversed stage order, side by side as CasADi's mapped inputs: (N, r) -> (r, N),
    (N, r, c) -> (r, N·c)."""
    a = np.asarray(a)[::-1]
    return a.T if a.ndim == 2 else a.transpose(1, 0, 2).reshape(a.shape[1], -1)


class BackwardPass:
    """The sweep for N stages of nx states and nu controls; second_order: DDP (needs 'fzz'); bounded: some
    control has a finite bound (the box QP); jit: compiled."""

    def __init__(self, nx: int, nu: int, N: int, second_order: bool, bounded: bool = True, jit: bool = True):
        self.nx, self.nu, self.N, self.second_order = nx, nu, N, second_order
        stages = _stage(nx, nu, second_order, bounded).mapaccum('stages', N)
        args = [ca.MX.sym(f'a{i}', *stages.size_in(i)) for i in range(stages.n_in() - 4)]
        lo, hi, rho, k0 = ca.MX.sym('lo', nu), ca.MX.sym('hi', nu), ca.MX.sym('rho'), ca.MX.sym('k0', nu, N)
        rep = lambda v: ca.repmat(v, 1, N)  # noqa: E731
        self._sweep = Compiled(ca.Function('sweep', args + [lo, hi, rho, k0],
                                           stages(*args, rep(lo), rep(hi), rep(rho), k0)), jit)

    def __call__(self, d: dict, Vx, Vxx, U, u_lb, u_ub, rho: float, k_warm=None):
        """The policy for the stage derivatives ``d`` (see CasadiDerivatives.derivatives) and the terminal
        value gradient Vx (nx,) and Hessian Vxx (nx, nx); U (N, nu) the nominal controls. None when some
        Q_uu is not positive definite on its free controls, or a value is not finite (raise ρ)."""
        N, nx, nu = self.N, self.nx, self.nu
        args = [_columns(d[n]) for n in ('fx', 'fu', 'lx', 'lu', 'lxx', 'luu', 'lux')]
        if self.second_order:  # fzz (N, nx, nz, nz): row i of a stage's matrix is F_i's Hessian, flattened
            args.append(_columns(np.asarray(d['fzz']).reshape(N, nx, -1)))
        V0 = np.concatenate([Vx, np.asarray(Vxx).ravel(order='F')])
        k0 = np.zeros((N, nu)) if k_warm is None else k_warm
        out = self._sweep(V0, *args, _columns(U), u_lb, u_ub, rho, _columns(k0))
        k = out[1].T[::-1]
        K = out[2].T[::-1].reshape(N, nx, nu).transpose(0, 2, 1)
        ok = out[5].ravel()
        if not np.all(ok > 0.5) or not (np.all(np.isfinite(k)) and np.all(np.isfinite(K))):
            return None
        Ku = out[6].T[::-1].reshape(N, nx, nu).transpose(0, 2, 1)
        return Policy(k, K, float(out[3].sum()), float(out[4].sum()), Ku)
