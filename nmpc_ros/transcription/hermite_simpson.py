"""Hermite-Simpson collocation, separated form (Kelly 2017, sec. 4): states and controls at the knots and
at interval midpoints (x_m, u_m), with
    x_m = (x_k + x_{k+1})/2 + h/8 (f_k - f_{k+1})          (the cubic interpolant at the midpoint)
    x_{k+1} - x_k = h/6 (f_k + 4 f_m + f_{k+1})             (Simpson quadrature of the dynamics)
and the running cost by Simpson's rule.

Interpolation: state cubic (Hermite through x_k with slopes f_k, f_m, f_{k+1}), control quadratic
through u_k, u_m, u_{k+1}.
"""
import casadi as ca

from .base import Transcription


class HermiteSimpson(Transcription):
    name = 'hermite_simpson'

    def _transcribe(self, h):
        N = self.N
        x = self.state(0.0)
        self.initial_state(x)
        u = self.control(0.0)
        X, U, Xm, Um = [x], [u], [], []
        for k in range(N):
            self.stage(x, u, k / N)
            xm, um = self.state((k + 0.5) / N), self.control((k + 0.5) / N)
            x1, u1 = self.state((k + 1) / N), self.control((k + 1) / N)
            f0, fm, f1 = self.f(x, u), self.f(xm, um), self.f(x1, u1)
            self.equal(xm - (x + x1) / 2 - h / 8 * (f0 - f1), (k + 0.5) / N)
            self.equal(x1 - x - h / 6 * (f0 + 4 * fm + f1), (k + 1) / N)
            self.J += h / 6 * (self.L(x, u, k) + 4 * self.L(xm, um, k) + self.L(x1, u1, k))
            Xm.append(xm)
            Um.append(um)
            x, u = x1, u1
            X.append(x)
            U.append(u)
        return X, U, {'Xm': ca.horzcat(*Xm), 'Um': ca.horzcat(*Um)}

    def interpolate(self, traj, t):
        k, tau = traj.interval(t)
        xm, um = traj.raw['Xm'].T, traj.raw['Um'].T
        f, fm = self.slopes(traj.x, traj.u), self.slopes(xm, um)
        h = (traj.t[k + 1] - traj.t[k])[:, None]
        s = tau[:, None]
        f0, fmid, f1 = f[k], fm[k], f[k + 1]
        x = (traj.x[k] + f0 * s + 0.5 * (-3 * f0 + 4 * fmid - f1) * s ** 2 / h
             + (2 * f0 - 4 * fmid + 2 * f1) * s ** 3 / (3 * h ** 2))
        u = (2 / h ** 2 * (s - h / 2) * (s - h) * traj.u[k] - 4 / h ** 2 * s * (s - h) * um[k]
             + 2 / h ** 2 * s * (s - h / 2) * traj.u[k + 1])
        return x, u
