"""Time-varying LQR along a planned trajectory: the cheap closed loop around an open-loop plan.

Linearize x' = f(x, u) along the plan, A(t) = ∂f/∂x, B(t) = ∂f/∂u, integrate the Riccati equation
    -S' = Q + A'S + S A - S B R⁻¹ B' S
backwards from S(T) = S_f, and apply u = u_ff(t) + K(t)(x_ref(t) - x) with K = R⁻¹ B' S. S_f is the
infinite-horizon LQR solution at the plan's goal (its final state with the control that holds it,
plan.u_end), and after the plan ends the controller is that LQR: u = u_end + K_f (x_goal - x).
"""
import numpy as np

from .lqr import care, jacobians
from .reference import PlanReference, wrap_near


class TVLQR:
    """Gains along ``plan`` (a PlanReference) for ``model``; Q (nx,), R (nu,) diagonal weights.

    angles: indices of state components whose error is wrapped to (-π, π]. dt: Riccati step [s], made
    coarser for plans longer than max_steps · dt.
    """

    def __init__(self, model, plan: PlanReference, Q, R, angles=(), dt: float = 1e-3, max_steps: int = 20_000):
        self.plan, self.angles = plan, list(angles)
        self.Q, self.R = np.diag(np.asarray(Q, float)), np.diag(np.asarray(R, float))
        self.Rinv = np.linalg.inv(self.R)
        n = min(max(1, int(np.ceil((plan.T - plan.t[0]) / dt))), max_steps)  # a long plan: coarser steps
        self.t = np.linspace(plan.t[0], plan.T, n + 1)
        # A, B on the grid and at the half steps (index 2i = t_i, 2i + 1 = midpoint), in one call.
        x, u = plan.at(np.linspace(plan.t[0], plan.T, 2 * n + 1))
        A, B = jacobians(model).map(2 * n + 1)(x.T, u.T)
        A = np.array(A).reshape(model.nx, 2 * n + 1, model.nx).transpose(1, 0, 2)
        B = np.array(B).reshape(model.nx, 2 * n + 1, model.nu).transpose(1, 0, 2)
        BRB = B @ self.Rinv @ B.transpose(0, 2, 1)
        A_f, B_f = (np.array(M) for M in jacobians(model)(plan.x[-1], plan.u_end))
        S = care(A_f, B_f, self.Q, self.R)
        self.K_goal = self.Rinv @ B_f.T @ S
        rhs = lambda j, S: self.Q + A[j].T @ S + S @ A[j] - S @ BRB[j] @ S  # noqa: E731  dS/d(-t)
        self.K = np.empty((n + 1, model.nu, model.nx))
        self.S = np.empty((n + 1, model.nx, model.nx))  # the cost-to-go Hessian on the grid (funnels use it)
        self.K[n], self.S[n] = self.Rinv @ B[2 * n].T @ S, S
        h = self.t[1] - self.t[0]
        for i in range(n, 0, -1):  # RK4 backwards in time
            k1 = rhs(2 * i, S)
            k2 = rhs(2 * i - 1, S + h / 2 * k1)
            k3 = rhs(2 * i - 1, S + h / 2 * k2)
            k4 = rhs(2 * i - 2, S + h * k3)
            S = S + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            S = (S + S.T) / 2
            self.K[i - 1], self.S[i - 1] = self.Rinv @ B[2 * i - 2].T @ S, S

    def gain(self, t) -> np.ndarray:
        """K(t) (nu, nx), linearly interpolated; the goal's LQR gain after the plan ends."""
        if t > self.t[-1]:
            return self.K_goal
        i = np.clip(np.searchsorted(self.t, t) - 1, 0, len(self.t) - 2)
        a = np.clip((t - self.t[i]) / (self.t[i + 1] - self.t[i]), 0.0, 1.0)
        return (1 - a) * self.K[i] + a * self.K[i + 1]

    def command(self, t: float, x) -> np.ndarray:
        """u = u_ff(t) + K(t) (x_ref(t) - x) at plan time t [s] (unclipped)."""
        x_ref, u_ff = self.plan.at(t)
        x = wrap_near(x, x_ref[0], self.angles)
        return u_ff[0] + self.gain(t) @ (x_ref[0] - x)
