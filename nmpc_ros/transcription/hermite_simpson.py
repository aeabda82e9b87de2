"""Hermite-Simpson collocation, separated form (Kelly 2017, sec. 4): states and controls at the knots and
at interval midpoints (x_m, u_m), with
    x_m = (x_k + x_{k+1})/2 + h/8 (f_k - f_{k+1})          (the cubic interpolant at the midpoint)
    x_{k+1} - x_k = h/6 (f_k + 4 f_m + f_{k+1})             (Simpson quadrature of the dynamics)
and the running cost by Simpson's rule.

Stage-wise form (``stagewise=True``, for fatrop, whose dynamics must be explicit, x_{k+1} = F(stage k)):
the Simpson defect is implicit in x_{k+1} (through f_{k+1}) and the control is continuous across knots,
so the form above does not fit. Lifted, it does: stage k's state is (x_k, u_k), its controls u_m and
z_k, a copy of (x_{k+1}, u_{k+1}); the dynamics are (x_{k+1}, u_{k+1}) = z_k. The midpoint state is
eliminated (compressed form: x_m is the interpolant above, written with z_k; its state bounds become
inequality rows), so the Simpson defect and the interval's cost belong to stage k alone. Same optimum as
the separated form; per interval nx + nu more variables and equalities, nx fewer of each for x_m. (x_m
kept as a stage control also fits, but fatrop then stalled on the quadrotor's flip.) ``structure`` gives
fatrop that layout.

Interpolation: state cubic (Hermite through x_k with slopes f_k, f_m, f_{k+1}), control quadratic
through u_k, u_m, u_{k+1}.
"""
import casadi as ca
import numpy as np

from .base import Transcription


class HermiteSimpson(Transcription):
    name = 'hermite_simpson'

    def __init__(self, ocp, N, stagewise: bool = False):
        if stagewise and ocp.free_time:
            raise ValueError('hermite_simpson: the stage-wise form (fatrop) needs a fixed final time (a free T '
                             'would couple every stage)')
        self.stagewise = stagewise
        self._ng = []  # per stage: constraint rows after the dynamics rows
        super().__init__(ocp, N)
        if stagewise:
            nx, nu = ocp.model.nx, ocp.model.nu
            last = self.lbg.size - sum(self._ng) - N * (nx + nu)  # the final knot's: path, goal
            self.structure = {'N': N, 'nx': [nx + nu] * (N + 1), 'nu': [nx + 2 * nu] * N + [0],
                              'ng': self._ng + [last]}

    def _transcribe(self, h):
        N, m = self.N, self.ocp.model
        bounded = self.state_bound_rows()
        interval = self._interval(bounded)
        x, u = self.state(0.0), self.control(0.0)
        X, U, Xm, Um, costs = [x], [u], [], [], []
        f1 = None if self.stagewise else self.f(x, u)  # the separated form's f_k: interval k-1's f_{k+1}
        for k in range(N):
            sm, s1 = (k + 0.5) / N, (k + 1) / N
            if self.stagewise:
                um = self.control(sm)
                z_x, z_u = self._new('x', s1, m.nx, -np.inf, np.inf), self._new('u', s1, m.nu, -np.inf, np.inf)
                x1, u1 = self.state(s1), self.control(s1)
                link, xm, xm_bounds, defect, cost = interval(x, u, um, z_x, z_u, x1, u1, h, self.p_r[k],
                                                             *self._weights)
                self.equal(link, s1)  # fatrop: the dynamics rows come first
            else:
                xm, um = self.state(sm), self.control(sm)
                x1, u1 = self.state(s1), self.control(s1)
                f1, midpoint, defect, cost = interval(x, u, f1, um, x1, u1, h, self.p_r[k], *self._weights, xm)
            rows = self.rows
            if k == 0:
                self.initial_state(x)
            self.stage(x, u, k / N)
            if not self.stagewise:
                self.equal(midpoint, sm)
            elif bounded.size:
                self._add_g(xm_bounds, self.ocp.x_lb[bounded], self.ocp.x_ub[bounded], sm)
            self.equal(defect, s1)
            costs.append(cost)
            self._ng.append(self.rows - rows)
            Xm.append(xm)
            Um.append(um)
            x, u = x1, u1
            X.append(x)
            U.append(u)
        self.J += ca.sum1(ca.vertcat(*costs))
        return X, U, {'Xm': ca.horzcat(*Xm), 'Um': ca.horzcat(*Um)}

    def _interval(self, bounded: np.ndarray) -> ca.Function:
        """One interval as an SX Function, built once and inlined at each interval (one call per interval:
        each CasADi operation written in Python costs some 20 µs, each call about the same).
        Separated form: (x_k, u_k, f_k, u_m, x_{k+1}, u_{k+1}, h, r_k[, weights], x_m) -> (f_{k+1},
        x_m - the interpolant at the midpoint, the Simpson defect (nx,), the interval's cost).
        Stage-wise form: (x_k, u_k, u_m, z_x, z_u, x_{k+1}, u_{k+1}, h, r_k[, weights]) -> ((x_{k+1}, u_{k+1})
        - z, the interpolant x_m, its components ``bounded`` (state_bound_rows), the defect, the cost), with
        f_m evaluated at the interpolant and the defect written with z."""
        nx, nu = self.ocp.model.nx, self.ocp.model.nu
        x, u, f0, um, x1, u1, xm = (ca.SX.sym(n, size) for n, size in
                                    (('x', nx), ('u', nu), ('f0', nx), ('um', nu), ('x1', nx), ('u1', nu), ('xm', nx)))
        z_x, z_u, h, r = ca.SX.sym('z_x', nx), ca.SX.sym('z_u', nu), ca.SX.sym('h'), ca.SX.sym('r', self.ocp.nr)
        end_x, end_u = (z_x, z_u) if self.stagewise else (x1, u1)
        if self.stagewise:
            f0 = self.f(x, u)
        f1 = self.f(end_x, end_u)
        interpolant = (x + end_x) / 2 + h / 8 * (f0 - f1)
        mid = interpolant if self.stagewise else xm
        fm = self.f(mid, um)
        L = [self._integrand(*xu, r, *self._weights) for xu in ((x, u), (mid, um), (end_x, end_u))]
        defect, cost = end_x - x - h / 6 * (f0 + 4 * fm + f1), h / 6 * (L[0] + 4 * L[1] + L[2])
        inputs = [x, u, um, z_x, z_u, x1, u1, h, r, *self._weights] if self.stagewise else \
            [x, u, f0, um, x1, u1, h, r, *self._weights, xm]
        outputs = [ca.vertcat(x1 - z_x, u1 - z_u), interpolant, interpolant[bounded.tolist()],
                   defect, cost] if self.stagewise else [f1, xm - interpolant, defect, cost]
        return ca.Function('hermite_simpson_interval', inputs, outputs)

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
