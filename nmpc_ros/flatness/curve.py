"""Flat outputs through timed waypoints: minimum-snap splines, from rest to rest.

A piece is the interpolating spline of degree 7 with knots at the waypoint times and zero velocity,
acceleration and jerk at both ends. Among all curves through the same points at the same times with the
same end conditions it has the least snap energy ∫‖p''''‖² dt (the minimum-snap property of the odd-degree
"complete" spline, de Boor, A Practical Guide to Splines, ch. XIII), it is C⁶ (smooth beyond the snap
the planar quadrotor's thrusts need), and it is linear in the points: a solve of one banded system
(scipy's make_interp_spline), no optimization.
"""
import numpy as np

from .route import RouteError

DEGREE = 7
REST_ORDERS = (1, 2, 3)   # zero velocity, acceleration and jerk at both ends


class Piece:
    """A curve p(t) in R^d from rest at t[0] to rest at t[-1] through ``points`` (M, d) at times ``t`` (M,)."""

    def __init__(self, t, points):
        t, points = np.asarray(t, float), np.asarray(points, float)
        self.t0, self.t1 = float(t[0]), float(t[-1])
        rest = [(k, np.zeros(points.shape[1])) for k in REST_ORDERS]
        from scipy.interpolate import make_interp_spline   # (here: its import takes ~0.3-0.9 s)
        self.spline = make_interp_spline(t, points, k=DEGREE, bc_type=(rest, rest), axis=0)
        self._derivatives = [self.spline] + [self.spline.derivative(k) for k in range(1, DEGREE + 1)]

    def __call__(self, t, k: int = 0) -> np.ndarray:
        """The k-th time derivative at times t (n,), shape (n, d); zero for k > 7."""
        t = np.clip(np.atleast_1d(np.asarray(t, float)), self.t0, self.t1)
        if k > DEGREE:
            return np.zeros((len(t), self.spline.c.shape[1]))
        return self._derivatives[k](t)

    def snap_energy(self) -> float:
        """∫ ‖p''''‖² dt over the piece (Gauss-Legendre, exact for the piecewise cubic snap)."""
        nodes, weights = np.polynomial.legendre.leggauss(4)
        knots = np.unique(self.spline.t)
        total = 0.0
        for a, b in zip(knots[:-1], knots[1:]):
            s = self(0.5 * (b - a) * nodes + 0.5 * (a + b), 4)
            total += 0.5 * (b - a) * float(weights @ np.sum(s ** 2, axis=1))
        return total

    def first_nonvanishing(self, t: float):
        """(m, a, b) at a rest point t: the order m >= 1 of the first derivative that does not vanish there,
        its value a (d,) and the next derivative's b (d,)."""
        scale = max(1.0, float(np.max(np.abs(self.spline.c))))
        for m in range(1, DEGREE + 1):
            a = self(t, m)[0]
            if np.linalg.norm(a) > 1e-9 * scale:
                return m, a, self(t, m + 1)[0]
        raise RouteError(f'the flat output does not move at t = {t:.4g} s')


class Chain:
    """Pieces (or other phases with ``t0``, ``t1``) one after the other in time; the first starts at 0."""

    def __init__(self, phases):
        self.phases = list(phases)
        self.ends = np.array([ph.t1 for ph in self.phases])

    @property
    def T(self) -> float:
        return float(self.ends[-1])

    def split(self, t):
        """[(phase, indices of t in it)] for times t (n,), each time in exactly one phase."""
        which = np.minimum(np.searchsorted(self.ends, t, side='left'), len(self.phases) - 1)
        return [(ph, np.flatnonzero(which == i)) for i, ph in enumerate(self.phases) if np.any(which == i)]


def continuous(t, raw, t_grid, grid) -> np.ndarray:
    """Angles ``raw`` (n,) at times t moved by whole turns onto the continuous branch that ``grid`` (an
    unwrapped angle sampled densely at ``t_grid``) follows."""
    ref = np.interp(t, t_grid, grid)
    return ref + (raw - ref + np.pi) % (2 * np.pi) - np.pi
