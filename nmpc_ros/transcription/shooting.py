"""What single and multiple shooting share: a piecewise-constant control and an integrator per interval,
which is also how the solution is interpolated between knots."""
from functools import cached_property, lru_cache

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
        return self._step(x, u, h, self.p_r[k], *self._weights)

    @cached_property
    def _step(self) -> ca.Function:
        """(x, u, h, r[, weights]) -> (x at the end of the interval, its running cost): the integrator as one
        SX Function, built once and inlined at each interval."""
        m, w = self.ocp.model, self._weights
        x, u, h, r = ca.SX.sym('x', m.nx), ca.SX.sym('u', m.nu), ca.SX.sym('h'), ca.SX.sym('r', self.ocp.nr)
        x_end, q = self.integrate(lambda y, v: (self.f(y, v), self._integrand(y, v, r, *w)), x, u, h, self.steps)
        return ca.Function('step', [x, u, h, r, *w], [x_end, q])

    def interpolate(self, traj, t):
        k, tau = traj.interval(t)
        return self._mapped(len(t))(traj.x[k].T, traj.u[k].T, tau)[0].T, traj.u[k]
