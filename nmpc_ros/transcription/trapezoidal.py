"""Trapezoidal collocation (Kelly 2017, sec. 3): states and controls at the knots,
x_{k+1} - x_k = h/2 (f_k + f_{k+1}), running cost by the trapezoid rule.

Interpolation: control linear; state quadratic, x(t) = x_k + f_k τ + τ²/(2h) (f_{k+1} - f_k), τ = t - t_k.
"""
import casadi as ca

from .base import Transcription


class Trapezoidal(Transcription):
    name = 'trapezoidal'

    def _transcribe(self, h):
        interval = self._interval()
        x = self.state(0.0)
        self.initial_state(x)
        u = self.control(0.0)
        X, U = [x], [u]
        f1 = self.f(x, u)
        for k in range(self.N):
            self.stage(x, u, k / self.N)
            x1, u1 = self.state((k + 1) / self.N), self.control((k + 1) / self.N)
            f1, defect, cost = interval(x, u, f1, x1, u1, h, self.p_r[k], *self._weights)  # f_k once per knot
            self.equal(defect, (k + 1) / self.N)
            self.J += cost
            x, u = x1, u1
            X.append(x)
            U.append(u)
        return X, U, {}

    def _interval(self) -> ca.Function:
        """(x_k, u_k, f_k, x_{k+1}, u_{k+1}, h, r_k[, weights]) -> (f_{k+1}, the defect (nx,), the interval's
        cost) as one SX Function, built once and inlined at each interval."""
        nx, nu = self.ocp.model.nx, self.ocp.model.nu
        x, u, f0, x1, u1 = (ca.SX.sym(n, size) for n, size in
                            (('x', nx), ('u', nu), ('f0', nx), ('x1', nx), ('u1', nu)))
        h, r = ca.SX.sym('h'), ca.SX.sym('r', self.ocp.nr)
        f1 = self.f(x1, u1)
        cost = h / 2 * (self._integrand(x, u, r, *self._weights) + self._integrand(x1, u1, r, *self._weights))
        return ca.Function('trapezoidal_interval', [x, u, f0, x1, u1, h, r, *self._weights],
                           [f1, x1 - x - h / 2 * (f0 + f1), cost])

    def interpolate(self, traj, t):
        k, tau = traj.interval(t)
        f = self.slopes(traj.x, traj.u)
        h = traj.t[k + 1] - traj.t[k]
        tau_x, tau_u = tau[:, None], (tau / h)[:, None]
        x = traj.x[k] + f[k] * tau_x + tau_x ** 2 / (2 * h[:, None]) * (f[k + 1] - f[k])
        u = traj.u[k] + tau_u * (traj.u[k + 1] - traj.u[k])
        return x, u
