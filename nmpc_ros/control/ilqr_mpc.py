"""Receding-horizon iLQR: the NMPC's problem (control/nmpc.py) solved by iLQR instead of an NLP solver.

Each step minimizes ∫ (x - x_ref)'Q(x - x_ref) + (u - u_ref)'R(u - u_ref) dt + terminal cost over N
intervals of dt, discretized by the configured integrator, with the soft state bounds in the cost and the
control bounds in the backward pass's box QP. Warm start: the previous solution moved forward by the
time elapsed since it was computed (held at its end), rolled out from the measured state with its own
feedback gains; the first step, or one after a reset, starts from u_ref and may iterate up to
``first_iterations``. Later steps run at most ``iterations`` iLQR
iterations (real-time iteration): a capped solve is used as it stands, a failed one is reported.
"""
import numpy as np

from .. import problems
from ..config import ParameterError
from ..ddp import DDPSolver, Options
from .nmpc import StepResult

SHOOTING = ('multiple_shooting', 'single_shooting')
DEFAULTS = {'iterations': 3, 'first_iterations': 100}


class ILQRMPC:
    """N steps of dt [s] on ``model``; ``params`` as validated by nmpc_node's schema, with solver 'ilqr'.

    solver_options.ilqr: ``iterations`` (per control step), ``first_iterations`` (cold start), and the
    fields of nmpc_ros.ddp.Options. Raises ParameterError for an option that does not exist or a
    transcription ``method`` other than shooting (iLQR's discretization is the shooting one)."""

    def __init__(self, model, params: dict, N: int, dt: float, method: str = 'multiple_shooting'):
        if method not in SHOOTING:
            raise ParameterError(f'method: solver ilqr discretizes by shooting ({", ".join(SHOOTING)}), not {method}')
        options = dict(DEFAULTS, **problems.solver_options(params))
        self.iterations, self.first_iterations = int(options.pop('iterations')), int(options.pop('first_iterations'))
        unknown = sorted(set(options) - set(Options.__dataclass_fields__))
        if unknown or self.iterations < 1 or self.first_iterations < 1:
            raise ParameterError(f'solver_options.ilqr: unknown {", ".join(unknown)}' if unknown else
                                 'solver_options.ilqr: iterations and first_iterations must be >= 1')
        self.model, self.N, self.dt = model, N, dt
        self.ocp = problems.build_ocp(model, params, terminal_constraint=False,
                                      state_bound_penalty=params['state_bound_penalty'])
        self.solver = DDPSolver(self.ocp, N, 'ilqr', integrator=params['integrator'],
                                steps=params['integrator_steps'], options=Options(**options))
        self.previous, self.previous_t = None, 0.0

    def reset(self):
        """Forget the warm start (e.g. after a jump in the state or the reference)."""
        self.previous = None

    def prepare(self, t: float, x_ref, u_ref):
        """Nothing to do before the state arrives: each step's iterations need it (ControlLoop calls this
        for every NMPC; see NMPC.prepare)."""

    def finish(self):
        """The last solution (its step has no deferred part; see NMPC.finish)."""
        return self.previous

    def horizon_times(self, t0: float) -> np.ndarray:
        """Absolute times [s] of the N + 1 knots of a horizon starting at t0."""
        return t0 + self.dt * np.arange(self.N + 1)

    def _shifted(self, elapsed: float):
        """The previous solution on a horizon starting ``elapsed`` s later, held at its end: states (N + 1, nx)
        at the new knots, and controls (N + 1, nu) and tracking gains (N, nu, nx) averaged over each new
        interval (it overlaps two old ones when ``elapsed`` is not a whole number of intervals)."""
        prev, N = self.previous, self.N
        times = elapsed + self.dt * np.arange(N + 1)
        k = np.minimum(np.floor(times / self.dt + 1e-9).astype(int), N)
        frac = np.where(k < N, times / self.dt - k, 0.0)
        k = np.minimum(k, N - 1)
        later = np.minimum(k + 1, N - 1)
        x, _ = prev.sample(times)
        u = (1 - frac)[:, None] * prev.u[k] + frac[:, None] * prev.u[later]
        gains = prev.raw['tracking_gains']
        if gains is None:
            return u, x, np.zeros((N, self.model.nu, self.model.nx))
        K = (1 - frac[:N])[:, None, None] * gains[k[:N]] + frac[:N, None, None] * gains[later[:N]]
        return u, x, K

    def step(self, x, x_ref, u_ref, t: float = None) -> StepResult:
        """Solve from state x (nx,) measured at time t [s] for references x_ref (N+1, nx), u_ref (N+1, nu) at
        the horizon's knots (t None: one dt after the previous step)."""
        T = self.N * self.dt
        t = self.previous_t + self.dt if t is None else t
        warm = self.previous is not None and 0 <= t - self.previous_t < T
        u0, feedback = np.asarray(u_ref, float), None
        if warm:
            u0, X, K = self._shifted(t - self.previous_t)
            feedback = (X, K)
        sol = self.solver.solve(x, T=T, reference=np.hstack([x_ref, u_ref]),
                                guess=(self.dt * np.arange(self.N + 1), None, u0, T), feedback=feedback,
                                max_iterations=self.iterations if warm else self.first_iterations)
        capped = sol.status.startswith('iteration limit')
        ok = bool(np.all(np.isfinite(sol.u)) and np.all(np.isfinite(sol.x)) and (sol.success or capped))
        if ok:
            self.previous, self.previous_t = sol, t
        return StepResult(sol.u[0].copy(), ok, sol.status, sol.iterations, sol.solve_time, sol.cost,
                          sol if ok else None)
