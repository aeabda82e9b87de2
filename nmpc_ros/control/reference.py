"""References for the controllers: a fixed setpoint, or a planned trajectory held at its end."""
import math

import numpy as np


class Setpoint:
    """x_ref (nx,), u_ref (nu,) at all times."""

    def __init__(self, x_ref, u_ref):
        self.x_ref, self.u_ref = np.asarray(x_ref, float), np.asarray(u_ref, float)
        self._rows = {}   # len(t) -> the arrays ``at`` returns (read only: the same ones every step)

    def at(self, t):
        """(x_ref (len(t), nx), u_ref (len(t), nu)) at times t [s], read only."""
        n = len(np.atleast_1d(t))
        if n not in self._rows:
            rows = np.tile(self.x_ref, (n, 1)), np.tile(self.u_ref, (n, 1))
            for a in rows:
                a.flags.writeable = False
            self._rows[n] = rows
        return self._rows[n]


class PlanReference:
    """A plan given by samples t (M,), x (M, nx), u (M, nu), interpolated linearly. Before t[0] it holds
    the first sample; after t[-1] its goal: the last state with ``u_end`` (nu,), the control that holds
    that state (None: the last sample's control). A plan's last control is where its optimizer left it,
    not the one that keeps the robot at the goal."""

    def __init__(self, t, x, u, u_end=None):
        self.t, self.x, self.u = np.asarray(t, float), np.atleast_2d(x).astype(float), np.atleast_2d(u).astype(float)
        if self.t.ndim != 1 or len(self.t) < 2 or np.any(np.diff(self.t) <= 0):
            raise ValueError('a plan needs at least 2 samples at increasing times')
        if len(self.x) != len(self.t) or len(self.u) != len(self.t):
            raise ValueError('a plan needs one state and one control per sample time')
        if not (np.all(np.isfinite(self.x)) and np.all(np.isfinite(self.u))):
            raise ValueError('a plan must be finite')
        self.u_end = self.u[-1].copy() if u_end is None else np.asarray(u_end, float).reshape(-1)

    @property
    def T(self) -> float:
        return float(self.t[-1])

    def at(self, t):
        t = np.atleast_1d(np.asarray(t, float))
        interp = lambda v: np.stack([np.interp(t, self.t, v[:, i]) for i in range(v.shape[1])], axis=1)  # noqa: E731
        u = interp(self.u)
        u[t > self.t[-1]] = self.u_end
        return interp(self.x), u


def wrap_near(x, x_ref, angles) -> np.ndarray:
    """x with the components ``angles`` (indices) moved by multiples of 2π to within π of x_ref."""
    x = np.array(x, float)
    if len(angles):
        d = x[angles] - x_ref[angles]
        x[angles] = x_ref[angles] + (d + np.pi) % (2 * np.pi) - np.pi
    return x


class AngleTracker:
    """Measured angles (state indices ``angles``) for a controller that penalizes their distance to a
    reference: made continuous from step to step, and moved by whole turns only when more than 3π/2
    from the reference. (Wrapping each measurement to within π of the reference would make a pole that
    swings about hanging-down jump between 0 and 2π, and spoil every warm start.)"""

    def __init__(self, angles):
        self.angles, self.last = list(angles), None

    def __call__(self, x, x_ref) -> np.ndarray:
        x = np.array(x, float)
        last, turn = self.last, 2 * math.pi   # (Python floats: an angle or two, once per control step)
        for j, i in enumerate(self.angles):
            a = float(x[i])
            if last is not None:
                a = last[j] + (a - last[j] + math.pi) % turn - math.pi
            d = a - float(x_ref[i])
            if abs(d) > 1.5 * math.pi:
                a = a - turn * round(d / turn) if math.isfinite(d) else math.nan   # (as numpy's: inf - inf)
            x[i] = a
        self.last = x[self.angles].tolist() if self.angles else None
        return x
