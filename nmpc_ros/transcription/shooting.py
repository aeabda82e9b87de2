"""What single and multiple shooting share: a piecewise-constant control and an integrator per interval,
which is also how the solution is interpolated between knots."""
from functools import lru_cache

import casadi as ca

from .. import integrators
from ..buffered import Buffered
from .base import Transcription

FLOWS = 8  # mapped flows kept, one per number of sample times


class Shooting(Transcription):
    """Controls held constant on each interval (u_N repeats u_{N-1}); ``integrator`` with ``steps``
    sub-steps per interval carries the state and the running cost across it."""

    def __init__(self, ocp, N, integrator: str = 'rk4', steps: int = 1):
        if steps < 1:
            raise ValueError(f'{self.name}: steps per interval must be >= 1, got {steps}')
        self.integrate = integrators.get(integrator)
        self.steps = steps
        m = ocp.model
        x, u, tau = ca.SX.sym('x', m.nx), ca.SX.sym('u', m.nu), ca.SX.sym('tau')
        flow, _ = self.integrate(lambda x_, u_: (m.f(x_, u_), 0), x, u, tau, steps)
        self._flow = ca.Function('flow', [x, u, tau], [flow])
        # n -> the flow mapped over n points, Buffered (the FLOWS lengths last used)
        self._mapped = lru_cache(FLOWS)(lambda n: Buffered(self._flow.map(n), dense=True))
        super().__init__(ocp, N)

    def step(self, k, x, u, h):
        """(x at the end of interval k, its running cost)."""
        return self.integrate(self.rhs(k), x, u, h, self.steps)

    def interpolate(self, traj, t):
        k, tau = traj.interval(t)
        return self._mapped(len(t))(traj.x[k].T, traj.u[k].T, tau)[0].T, traj.u[k]
