"""The unicycle from its flat output (x, y): states and inputs in closed form, rests and turns in place.

With eta = +1 driving forwards and -1 backwards:
    v = eta sqrt(x'^2 + y'^2),   theta = atan2(eta y', eta x'),   omega = (x' y'' - y' x'') / (x'^2 + y'^2).
(omega is theta', which does not depend on eta: reversing turns the heading by π, not its rate.)
Where the base is at rest (x' = y' = 0: the ends of each leg) the formulas are 0/0. There p' = τ^K q(τ)
(τ the time from the rest, K = m - 1 for the first derivative p^(m) that does not vanish, q a polynomial
with q(0) = p^(m)/K! != 0, read off the Taylor coefficients), so the heading is the direction of
sign(τ)^K q (at an arrival (-1)^K p^(m)) and omega = cross(q, q') / |q|^2, exact and regular through the
rest (at it: cross(p^(m), p^(m+1)) / (m |p^(m)|^2), the L'Hôpital limit).
Between legs whose headings differ (and at the start, if the base faces elsewhere) the base turns in
place: v = 0 and theta follows a quintic from one heading to the other (a motion the flat output cannot
describe, since it stands still). theta is continuous over the whole plan (never wrapped).
"""
from math import factorial

import numpy as np

from .curve import DEGREE, Chain, Piece, continuous

GRID_RATE = 200.0   # [1/s] samples of the heading branch


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


class Drive:
    """A leg driven along a Piece from t0 on, in direction eta (+1 forwards, -1 backwards)."""

    def __init__(self, piece: Piece, eta: int, t0: float):
        self.piece, self.eta, self.t0 = piece, eta, t0
        self.t1 = t0 + piece.t1
        knots = np.unique(piece.spline.t)
        # near each rest, on the spline's first and last polynomial, p' = tau^K q(tau) with q(0) != 0
        self.rest = [self._factored(0.0, knots[1] - knots[0], 1.0),
                     self._factored(piece.t1, knots[-1] - knots[-2], -1.0)]

    def _factored(self, at, reach, side):
        """(tau0, reach, K, sign of tau^K, Taylor coefficients of q) for the rest at piece time ``at``;
        side +1: the motion leaves it, -1: arrives there."""
        m, _, _ = self.piece.first_nonvanishing(at)
        K = m - 1
        coef = [self.piece(at, j + 1)[0] / factorial(j) for j in range(K, DEGREE)]   # q = Σ coef_i τ^i
        return at, reach, K, side ** K, np.array(coef)

    @property
    def heading_in(self) -> float:
        return float(self.raw(np.array([self.t0]))[1][0])

    def raw(self, t):
        """(v (n,), heading wrapped (n,), omega (n,)) at times t (n,) inside the leg."""
        tau = np.asarray(t, float) - self.t0
        d1, d2 = self.piece(tau, 1), self.piece(tau, 2)
        speed = np.linalg.norm(d1, axis=1)
        direction, omega = d1, _cross(d1, d2) / np.where(speed > 0, speed, 1.0) ** 2
        for at, reach, K, sign, coef in self.rest:   # exact there, where the formulas above are 0/0 or ill-conditioned
            near = np.abs(tau - at) < min(reach, 0.5 * self.piece.t1)
            if np.any(near):
                r = tau[near] - at
                q = np.polynomial.polynomial.polyval(r, coef).T
                dq = np.polynomial.polynomial.polyval(r, coef[1:] * np.arange(1, len(coef))[:, None]).T
                direction[near], omega[near] = sign * q, _cross(q, dq) / np.sum(q ** 2, axis=1)
        theta = np.arctan2(self.eta * direction[:, 1], self.eta * direction[:, 0])
        return self.eta * speed, theta, omega

    def attach(self, theta_in: float) -> float:
        """Fix the heading branch to start at ``theta_in`` (≡ heading_in); returns the heading at the end."""
        self.grid_t = np.linspace(self.t0, self.t1, max(2, int(GRID_RATE * (self.t1 - self.t0))))
        grid = np.unwrap(self.raw(self.grid_t)[1])
        self.grid = grid - grid[0] + theta_in
        return float(self.grid[-1])

    def sample(self, t):
        v, theta, omega = self.raw(t)
        xy = self.piece(np.asarray(t, float) - self.t0)
        return np.column_stack([xy, continuous(t, theta, self.grid_t, self.grid)]), np.column_stack([v, omega])


class Turn:
    """A turn in place at ``xy`` from heading th0 to th1 over [t0, t1] (quintic: rest to rest in omega)."""

    PEAK = 15.0 / 8.0   # max of the quintic's rate, in units of (th1 - th0) / (t1 - t0)

    def __init__(self, xy, th0, th1, t0, t1):
        self.xy, self.th0, self.th1, self.t0, self.t1 = np.asarray(xy, float), th0, th1, t0, t1

    def sample(self, t):
        s = np.clip((np.asarray(t, float) - self.t0) / (self.t1 - self.t0), 0.0, 1.0)
        d = self.th1 - self.th0
        theta = self.th0 + d * (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5)
        omega = d * (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / (self.t1 - self.t0)
        n = len(s)
        return np.column_stack([np.tile(self.xy, (n, 1)), theta]), np.column_stack([np.zeros(n), omega])


class UnicyclePath(Chain):
    """The plan from pose ``start`` (3,) along ``legs`` (route.Leg, times from 0), turning in place at
    ``turn_rate`` [rad/s] peak where headings differ (by the shorter way), and at the end to
    ``final_heading`` exactly (None or NaN: as the last leg arrives). Times of the legs are kept; each
    turn delays everything after it."""

    def __init__(self, start, legs, turn_rate: float, final_heading=None):
        phases, t, theta = [], 0.0, float(start[2])
        xy = np.asarray(start[:2], float)

        def turn_to(target, shortest=True):
            nonlocal t, theta
            d = (target - theta + np.pi) % (2 * np.pi) - np.pi if shortest else target - theta
            if abs(d) > 1e-9:
                dt = Turn.PEAK * abs(d) / turn_rate
                phases.append(Turn(xy, theta, theta + d, t, t + dt))
                t, theta = t + dt, theta + d

        for leg in legs:
            drive = Drive(Piece(leg.t - leg.t[0], leg.points), leg.eta, t)
            turn_to(drive.heading_in)
            drive = Drive(drive.piece, leg.eta, t)
            theta, t, xy = drive.attach(theta), drive.t1, leg.points[-1]
            phases.append(drive)
        if final_heading is not None and np.isfinite(final_heading):
            turn_to(float(final_heading), shortest=False)
        super().__init__(phases)
        self.legs = [ph for ph in phases if isinstance(ph, Drive)]

    def sample(self, t):
        """States (n, 3) and controls (n, 2) at times t (n,) [s], clipped to [0, T]."""
        t = np.clip(np.atleast_1d(np.asarray(t, float)), 0.0, self.T)
        x, u = np.zeros((len(t), 3)), np.zeros((len(t), 2))
        for phase, i in self.split(t):
            x[i], u[i] = phase.sample(t[i])
        return x, u

    def snap_energy(self) -> float:
        return float(sum(d.piece.snap_energy() for d in self.legs))
