"""iLQR and DDP on the OCP discretized by its integrator, with box-constrained controls, a line search,
Levenberg-Marquardt regularization and an augmented-Lagrangian outer loop for state bounds and the goal.

One inner iteration: the backward pass along the nominal (one call over the horizon, differentiating each
stage as it goes), then the forward pass (one call per step length) with the feedback law; accepted when
the cost falls by a fair share of the predicted decrease, else the step shrinks, and ρ grows when no step
length works.
Where DDP's second-order terms make some Q_uu indefinite (far from a solution), that iteration uses
iLQR's model before ρ is raised.
"""
import time
from dataclasses import dataclass

import numpy as np

from ..trajectory import Trajectory
from .backward_pass import BackwardPass
from .augmented_lagrangian import AugmentedLagrangian
from .casadi_derivatives import CasadiDerivatives, stage_data
from .mujoco_derivatives import MujocoDerivatives

METHODS = ('ilqr', 'ddp')
DERIVATIVES = ('casadi', 'mujoco')
STEP_LENGTHS = 10.0 ** np.linspace(0, -3, 11)


@dataclass
class Options:
    """Iteration limits and tolerances (dimensionless unless stated)."""

    max_iterations: int = 1000      # inner iterations over all outer ones
    max_outer: int = 30
    cost_tolerance: float = 1e-7    # inner loop: predicted decrease < this·(1 + |J|), at the end
    first_cost_tolerance: float = 1e-2  # ... in the first outer iteration, then ever tighter
    cost_tolerance_decrease: float = 0.1
    constraint_tolerance: float = 1e-6  # outer loop: largest bound violation
    penalty: float = 100.0          # initial augmented-Lagrangian penalty μ
    rho_min: float = 1e-8
    rho_max: float = 1e10
    accept: float = 1e-4            # actual / predicted decrease to accept a step


class Horizon:
    """The discretized OCP as the planner sees a transcription: ocp, N, name, and the interpolation of a
    solution (controls held on each interval, the state by the stage dynamics)."""

    def __init__(self, ocp, N: int, name: str, provider):
        self.ocp, self.N, self.name, self.provider = ocp, N, name, provider

    def interpolate(self, traj, t):
        k, tau = traj.interval(t)
        return self.provider.flow(traj.x[k], traj.u[k], tau), traj.u[k]


class DDPSolver:
    """``method`` 'ilqr' or 'ddp' on ``ocp`` with N intervals; derivatives 'casadi' (the OCP's
    ``integrator`` with ``steps`` per interval) or 'mujoco' (the MJCF file ``mjcf``, iLQR only).
    jit: compile the horizon functions (cached under $NMPC_ROS_CACHE; seconds the first time)."""

    def __init__(self, ocp, N: int, method: str = 'ddp', derivatives: str = 'casadi', integrator: str = 'rk4',
                 steps: int = 1, mjcf=None, options: Options = None, jit: bool = True):
        if method not in METHODS:
            raise ValueError(f'unknown method {method!r}; known: {", ".join(METHODS)}')
        if derivatives not in DERIVATIVES:
            raise ValueError(f'unknown derivatives {derivatives!r}; known: {", ".join(DERIVATIVES)}')
        if ocp.free_time:
            raise ValueError(f'{method}: no free final time (ask for a fixed horizon); use a transcription for it')
        if ocp.path:
            raise ValueError(f'{method}: handles control bounds, state bounds and the goal, not path constraints; '
                             'use a transcription')
        if N < 1:
            raise ValueError(f'{method}: need at least one interval, got N = {N}')
        if derivatives == 'mujoco':
            if method == 'ddp':
                raise ValueError('ddp needs second derivatives of the dynamics, which MuJoCo does not provide; '
                                 'use ilqr with mujoco derivatives')
            if mjcf is None:
                raise ValueError('mujoco derivatives need the MJCF file (mjcf)')
            self.provider = MujocoDerivatives(ocp, N, mjcf, jit)
        else:
            self.provider = CasadiDerivatives(ocp, N, integrator, steps, second_order=method == 'ddp', jit=jit)
        self.ocp, self.N, self.method = ocp, N, method
        self.options = options or Options()
        self.transcription = Horizon(ocp, N, method, self.provider)
        self._lo, self._hi = np.asarray(ocp.u_lb, float), np.asarray(ocp.u_ub, float)
        bounded = bool(np.any(np.isfinite(self._lo)) or np.any(np.isfinite(self._hi)))
        self.backward = BackwardPass(ocp.model.nx, ocp.model.nu, N, self.provider.horizon, self.provider.expand,
                                     bounded=bounded, jit=jit)

    def _bounds(self, goal_lb, goal_ub):
        """Bounds (N+1, nx) on the knot states: none at x0, hard state bounds after, the goal at x_N."""
        ocp, nx = self.ocp, self.ocp.model.nx
        hard = ocp.state_bound_penalty == 0
        lb = np.tile(ocp.x_lb if hard else np.full(nx, -np.inf), (self.N + 1, 1))
        ub = np.tile(ocp.x_ub if hard else np.full(nx, np.inf), (self.N + 1, 1))
        lb[0], ub[0] = -np.inf, np.inf
        if ocp.terminal_constraint:
            lb[-1] = np.maximum(lb[-1], -np.inf if goal_lb is None else goal_lb)
            ub[-1] = np.minimum(ub[-1], np.inf if goal_ub is None else goal_ub)
        return lb, ub

    def _controls(self, T, guess, warm):
        """The initial controls (N, nu): a previous solution's, a guess's (interpolated), or zero; clipped."""
        ocp, N = self.ocp, self.N
        if warm is not None:
            U = np.asarray(warm.u, float)[:N]
        elif guess is not None:
            t, _, u, _ = guess
            knots = np.linspace(0.0, T, N + 1)[:N]
            U = np.stack([np.interp(knots, t, col) for col in np.atleast_2d(u).T], axis=1)
        else:
            return np.clip(np.zeros((N, ocp.model.nu)), self._lo, self._hi)
        return np.clip(np.nan_to_num(U), self._lo, self._hi)

    def solve(self, x0, T=None, goal_lb=None, goal_ub=None, reference=None, guess=None, warm=None,
              max_iterations: int = None, feedback=None) -> Trajectory:
        """As OCPSolver.solve: from x0 (nx,) over the horizon T [s] (required), the goal bounds (nx,),
        reference (nr,) or (N+1, nr), initial controls from ``warm`` (a Trajectory) or ``guess``
        (t, x, u, T; only u is used: the states are its rollout), else zero. feedback: (X (N+1, nx),
        K (N, nu, nx)) makes the initial rollout u_k = U_k + K_k (x_k - X_k), e.g. a previous solution's
        gains, so that it stays near that solution from a nearby x0 (an open-loop rollout of an unstable
        system drifts away). max_iterations caps the inner iterations (real-time iteration)."""
        if T is None or not T > 0:
            raise ValueError(f'{self.method}: needs a horizon T > 0 s')
        ocp, N, opt = self.ocp, self.N, self.options
        start = time.perf_counter()
        h = T / N
        x0 = np.asarray(x0, float).reshape(-1)
        reference = np.zeros(ocp.nr) if reference is None else np.asarray(reference, float).reshape(-1, ocp.nr)
        R = np.ascontiguousarray(stage_data(ocp, np.broadcast_to(reference, (N + 1, ocp.nr))))
        al = AugmentedLagrangian(*self._bounds(goal_lb, goal_ub), opt.penalty)
        U = self._controls(T, guess, warm)
        nx, nu = ocp.model.nx, ocp.model.nu
        X, K = (np.zeros((N + 1, nx)), np.zeros((N, nu, nx))) if feedback is None else feedback
        X, U, q = self.provider.rollout(x0, X, U, np.zeros((N, nu)), K, 0.0, R, h, self._lo, self._hi)
        budget = opt.max_iterations if max_iterations is None else max_iterations
        iterations, status, converged, policy = 0, '', False, None
        tolerance = opt.cost_tolerance if not al.active else max(opt.cost_tolerance, opt.first_cost_tolerance)
        for _ in range(opt.max_outer if al.active else 1):
            X, U, q, inner, status, converged, policy = self._inner(x0, X, U, q, R, h, al, budget - iterations,
                                                                    tolerance, policy)
            iterations += inner
            violation = al.violation(X)
            if not np.all(np.isfinite(X)) or not np.all(np.isfinite(U)):
                status, converged = 'diverged (non-finite states or controls)', False
                break
            if converged and violation <= opt.constraint_tolerance and tolerance <= opt.cost_tolerance:
                break
            if iterations >= budget or not converged:
                status = status or f'iteration limit {budget} reached'
                break
            status = ''
            al.update(X)
            tolerance = max(opt.cost_tolerance, tolerance * opt.cost_tolerance_decrease)
        violation = al.violation(X)
        success = converged and violation <= opt.constraint_tolerance and tolerance <= opt.cost_tolerance
        if success:
            status = 'converged'
        elif not status:
            status = f'outer loop limit {opt.max_outer} reached'
        if not success:
            status += f'; largest bound or goal violation {violation:.3g} (tolerance {opt.constraint_tolerance:g})'
        cost = float(np.sum(q))
        u = np.vstack([U, U[-1:]])
        return Trajectory(t=np.linspace(0.0, T, N + 1), x=X, u=u, cost=cost, success=bool(success), status=status,
                          iterations=iterations, solve_time=time.perf_counter() - start,
                          transcription=self.transcription,
                          raw={'violation': violation, 'gains': None if policy is None else policy.K,
                               'tracking_gains': None if policy is None else policy.K_unclamped})

    @staticmethod
    def _total(X, q, al):
        """The objective the inner loop minimizes: stage and terminal costs q (N+1,), and the bounds' term."""
        return float(np.sum(q)) + al.value(X)

    def _inner(self, x0, X, U, q, R, h, al, budget, tolerance, policy):
        """iLQR/DDP iterations at fixed multipliers: (X, U, q, iterations, status, converged, last policy);
        status '' and not converged: ``budget`` (what is left of the solve's) ran out."""
        opt = self.options
        J = self._total(X, q, al)
        rho, delta = 0.0, 1.0
        k_prev = None
        for it in range(max(budget, 0)):
            nominal, terms, w2 = self.provider.nominal(X, U, R, h), al.derivatives(X), 1.0
            while True:
                policy = self.backward(nominal, terms, U, self._lo, self._hi, rho, w2, k_prev)
                if policy is not None:
                    break
                if self.method == 'ddp' and w2:  # DDP's second-order terms made Q_uu indefinite: iLQR's model here
                    w2 = 0.0
                    continue
                delta = max(2.0, 2.0 * delta)
                rho = max(opt.rho_min, rho * delta)
                if rho > opt.rho_max:
                    why = f'regularization exceeded {opt.rho_max:g} (Q_uu not positive definite)'
                    return X, U, q, it, why, False, None
            if -policy.expected(1.0) <= tolerance * (1 + abs(J)):
                return X, U, q, it, '', True, policy
            for alpha in STEP_LENGTHS:
                Xn, Un, qn = self.provider.rollout(x0, X, U, policy.k, policy.K, alpha, R, h, self._lo, self._hi)
                Jn = self._total(Xn, qn, al)
                if np.isfinite(Jn) and (J - Jn) >= -opt.accept * policy.expected(alpha):
                    break
            else:
                delta = max(2.0, 2.0 * delta)
                rho = max(opt.rho_min, rho * delta)
                if rho > opt.rho_max:
                    return X, U, q, it + 1, 'line search failed at the largest regularization', False, policy
                continue
            X, U, q, J, k_prev = Xn, Un, qn, Jn, policy.k
            delta = min(0.5, delta / 2.0)
            rho = rho * delta if rho * delta > opt.rho_min else 0.0
        return X, U, q, max(budget, 0), '', False, policy  # the caller names its whole budget
