"""A solved trajectory: values at the knots, solver statistics, and the transcription's own interpolation."""
from dataclasses import dataclass, field

import numpy as np


@dataclass(eq=False)
class Trajectory:
    """t (N+1,) knot times [s]; x (N+1, nx) states and u (N+1, nu) controls at the knots.

    ``sample(t)`` evaluates the continuous trajectory the way the transcription that produced it
    represents it (integrator, quadratic or cubic spline, Lagrange polynomials). ``raw`` holds that
    transcription's extra values (midpoints, collocation points) and ``w``/``lam_x``/``lam_g`` the NLP
    primal and dual solution (for warm starts). ``violation``: the largest constraint violation of the
    returned point (dynamics defects included; 0 for a feasible one).
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    cost: float = np.nan
    success: bool = True
    status: str = ''
    iterations: int = 0
    solve_time: float = 0.0
    transcription: object = None
    raw: dict = field(default_factory=dict)
    w: np.ndarray = None
    lam_x: np.ndarray = None
    lam_g: np.ndarray = None
    violation: float = 0.0

    @property
    def T(self) -> float:
        """Final time [s]."""
        return float(self.t[-1])

    def sample(self, t):
        """States (len(t), nx) and controls (len(t), nu) at times ``t`` [s], clipped to [0, T]."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.T)
        return self.transcription.interpolate(self, t)

    def dense(self, n: int):
        """n evenly spaced samples over [0, T]: (t (n,), x (n, nx), u (n, nu))."""
        t = np.linspace(0.0, self.T, n)
        x, u = self.sample(t)
        return t, x, u

    def interval(self, t, side: str = 'right'):
        """Index k of the interval holding each time in ``t``, and the offset t - t_k.

        side 'right': intervals [t_k, t_{k+1}) (a knot starts its interval); 'left': (t_k, t_{k+1}]
        (a knot ends its interval, as Radau's collocation points do). t = 0 is always in interval 0.
        """
        k = np.clip(np.searchsorted(self.t, t, side=side) - 1, 0, len(self.t) - 2)
        return k, t - self.t[k]
