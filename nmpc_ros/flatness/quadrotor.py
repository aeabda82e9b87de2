"""The planar quadrotor from its flat output (x, z): states and rotor thrusts in closed form.

The thrust F along the body z axis is the only force besides gravity, so with a = x'', b = z'' + g
(m x'' = F sin theta, m z'' = F cos theta - m g in this package's convention, theta > 0 tilting the
thrust towards +x):
    theta = atan2(a, b),   F = m sqrt(a^2 + b^2),
    theta' = (b a' - a b') / (a^2 + b^2),   theta'' = ((b a'' - a b'') D - (b a' - a b') D') / D^2,
with D = a^2 + b^2, D' = 2 (a a' + b b'): theta'' needs the snap of the flat output. The pitch torque
I theta'' and F give the two rotor thrusts. Singular where D = 0 (free fall: no thrust direction).
"""
import numpy as np

from .curve import Chain, continuous
from .route import RouteError

GRID_RATE = 200.0   # [1/s] samples of the pitch branch


class QuadrotorPath(Chain):
    """Pieces (curve.Piece of (x, z), consecutive in time) for the model ``model`` (params mass, inertia,
    g, arms, gains). Raises RouteError where the thrust would vanish."""

    def __init__(self, pieces, model):
        super().__init__(pieces)
        p = model.params
        self.m, self.inertia, self.g = p['mass'], p['inertia'], p['g']
        gains, arms = np.asarray(p['gains'], float), np.asarray(p['arms'], float)
        self.mix = np.array([gains, arms * gains])    # [F; torque] = mix @ u
        self.grid_t = np.linspace(0.0, self.T, max(2, int(GRID_RATE * self.T)))
        d = self._derivatives(self.grid_t)
        D = d[2][:, 0] ** 2 + (d[2][:, 1] + self.g) ** 2
        if np.min(D) < 1e-6 * self.g ** 2:
            k = int(np.argmin(D))
            raise RouteError(f'the thrust vanishes at t = {self.grid_t[k]:.3f} s (free fall): the pitch is undefined')
        self.grid = np.unwrap(np.arctan2(d[2][:, 0], d[2][:, 1] + self.g))

    def _derivatives(self, t):
        """[p, p', ..., p''''] at times t, each (n, 2)."""
        out = [np.zeros((len(t), 2)) for _ in range(5)]
        for piece, i in self.split(t):
            for k in range(5):
                out[k][i] = piece(t[i], k)
        return out

    def sample(self, t):
        """States (n, 6) [x, z, theta, x', z', theta'] and rotor thrusts (n, 2) at times t (n,) [s]."""
        t = np.clip(np.atleast_1d(np.asarray(t, float)), 0.0, self.T)
        p, v, acc, jerk, snap = self._derivatives(t)
        a, b = acc[:, 0], acc[:, 1] + self.g
        da, db, dda, ddb = jerk[:, 0], jerk[:, 1], snap[:, 0], snap[:, 1]
        D, dD = a ** 2 + b ** 2, 2 * (a * da + b * db)
        N = b * da - a * db
        theta_dot = N / D
        theta_ddot = ((b * dda - a * ddb) * D - N * dD) / D ** 2
        theta = continuous(t, np.arctan2(a, b), self.grid_t, self.grid)
        wrench = np.stack([self.m * np.sqrt(D), self.inertia * theta_ddot])
        u = np.linalg.solve(self.mix, wrench).T
        return np.column_stack([p, theta, v, theta_dot]), u

    def snap_energy(self) -> float:
        return float(sum(piece.snap_energy() for piece in self.phases))
