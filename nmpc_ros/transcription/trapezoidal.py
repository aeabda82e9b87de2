"""Trapezoidal collocation (Kelly 2017, sec. 3): states and controls at the knots,
x_{k+1} - x_k = h/2 (f_k + f_{k+1}), running cost by the trapezoid rule.

Interpolation: control linear; state quadratic, x(t) = x_k + f_k τ + τ²/(2h) (f_{k+1} - f_k), τ = t - t_k.
"""

from .base import Transcription


class Trapezoidal(Transcription):
    name = 'trapezoidal'

    def _transcribe(self, h):
        x = self.state(0.0)
        self.initial_state(x)
        u = self.control(0.0)
        X, U = [x], [u]
        f1 = self.f(x, u)
        for k in range(self.N):
            self.stage(x, u, k / self.N)
            x1, u1 = self.state((k + 1) / self.N), self.control((k + 1) / self.N)
            f0, f1 = f1, self.f(x1, u1)  # f_k once, for both intervals it ends and starts
            self.equal(x1 - x - h / 2 * (f0 + f1), (k + 1) / self.N)
            self.J += h / 2 * (self.L(x, u, k) + self.L(x1, u1, k))
            x, u = x1, u1
            X.append(x)
            U.append(u)
        return X, U, {}

    def interpolate(self, traj, t):
        k, tau = traj.interval(t)
        f = self.slopes(traj.x, traj.u)
        h = traj.t[k + 1] - traj.t[k]
        tau_x, tau_u = tau[:, None], (tau / h)[:, None]
        x = traj.x[k] + f[k] * tau_x + tau_x ** 2 / (2 * h[:, None]) * (f[k + 1] - f[k])
        u = traj.u[k] + tau_u * (traj.u[k + 1] - traj.u[k])
        return x, u
