"""Legendre-Gauss-Radau orthogonal collocation (a p-method) of configurable degree d.

On each interval the state is the Lagrange polynomial through τ_0 = 0 and the d Radau points
τ_1 < ... < τ_d = 1; the dynamics hold exactly at the Radau points,
    Σ_j ℓ_j'(τ_i) x_{k,j} = h f(x_{k,i}, u_{k,i}),   i = 1..d,
and the running cost is integrated by the Radau quadrature (exact to degree 2d - 2). The control is the
degree d-1 polynomial through its values at the Radau points; the knot control u_{k+1} = u_{k,d}
(u_0 is that polynomial's value at τ = 0).
"""
import casadi as ca
import numpy as np

from . import lagrange
from .base import Transcription


class Radau(Transcription):
    name = 'radau'

    def __init__(self, ocp, N, degree: int = 3):
        if degree < 1:
            raise ValueError(f'radau: degree must be >= 1, got {degree}')
        self.degree = degree
        self.tau = np.concatenate([[0.0], ca.collocation_points(degree, 'radau')])
        self.C = lagrange.derivatives(self.tau, self.tau[1:])
        self.B = lagrange.weights(self.tau[1:])
        self.x_basis, self.u_basis = lagrange.basis(self.tau), lagrange.basis(self.tau[1:])
        self.u_at_0 = lagrange.values(self.u_basis, [0.0])[:, 0]
        super().__init__(ocp, N)

    def _transcribe(self, h):
        N, d = self.N, self.degree
        interval = self._interval()
        x = self.state(0.0)
        self.initial_state(x)
        X, U, Xc, Uc = [x], [], [], []
        for k in range(N):
            xs, us = [x], []
            for i in range(1, d + 1):
                us.append(self.control((k + self.tau[i]) / N))
                xs.append(self.state((k + self.tau[i]) / N))
            if k == 0:
                U.append(sum(float(c) * u for c, u in zip(self.u_at_0, us)))
            self.stage(x, U[-1], k / N)
            defects, cost = interval(ca.horzcat(*xs), ca.horzcat(*us), h, self.p_r[k], *self._weights)
            for i in range(1, d + 1):
                self.equal(defects[:, i - 1], (k + self.tau[i]) / N)
            self.J += cost
            Xc += xs[1:]
            Uc += us
            x = xs[-1]
            X.append(x)
            U.append(us[-1])
        return X, U, {'Xc': ca.horzcat(*Xc), 'Uc': ca.horzcat(*Uc)}

    def _interval(self) -> ca.Function:
        """(x_k,0..d (nx, d+1), u_k,1..d (nu, d), h, r_k[, weights]) -> (the collocation defects (nx, d), the
        interval's cost) as one SX Function, built once and inlined at each interval."""
        nx, nu, d = self.ocp.model.nx, self.ocp.model.nu, self.degree
        xs, us, h, r = ca.SX.sym('x', nx, d + 1), ca.SX.sym('u', nu, d), ca.SX.sym('h'), ca.SX.sym('r', self.ocp.nr)
        defects, cost = [], 0
        for i in range(1, d + 1):
            slope = sum(float(self.C[j, i - 1]) * xs[:, j] for j in range(d + 1))
            defects.append(slope - h * self.f(xs[:, i], us[:, i - 1]))
            cost += h * float(self.B[i - 1]) * self._integrand(xs[:, i], us[:, i - 1], r, *self._weights)
        return ca.Function('radau_interval', [xs, us, h, r, *self._weights], [ca.horzcat(*defects), cost])

    def interpolate(self, traj, t):
        k, offset = traj.interval(t, side='left')
        N, d = self.N, self.degree
        s = offset / (traj.t[k + 1] - traj.t[k])
        xc = traj.raw['Xc'].T.reshape(N, d, -1)  # (N, d, nx)
        uc = traj.raw['Uc'].T.reshape(N, d, -1)  # (N, d, nu)
        x_pts = np.concatenate([traj.x[:-1, None, :], xc], axis=1)  # (N, d + 1, nx)
        x = np.einsum('jm,mjn->mn', lagrange.values(self.x_basis, s), x_pts[k])
        u = np.einsum('jm,mjn->mn', lagrange.values(self.u_basis, s), uc[k])
        return x, u
