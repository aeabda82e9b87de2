"""State bounds and the terminal goal as an augmented Lagrangian (as ALTRO does): the inner DDP solves
with the term below added to the cost, the outer loop updates the multipliers, and raises the penalty
only when the violation stops shrinking.

For bounds lb <= x <= ub at a knot (lb = ub: an equality, the goal), with multipliers λ and penalty μ,
the Powell-Hestenes-Rockafellar term is
    ψ(x) = μ/2 |z - Π(z)|² - |λ|²/(2μ),   z = x + λ/μ,   Π = projection onto [lb, ub],
with ∂ψ/∂x = μ (z - Π(z)) (the next multipliers) and ∂²ψ/∂x² = μ on the components where z is outside.
"""
import numpy as np

PENALTY_GROWTH = 10.0
PENALTY_MAX = 1e9
SUFFICIENT_DECREASE = 0.25


class AugmentedLagrangian:
    """Bounds lb, ub (N+1, nx) on the knot states (+-inf: none), multipliers λ (N+1, nx), penalty μ."""

    def __init__(self, lb, ub, penalty: float):
        self.lb, self.ub = lb, ub
        self.active = bool(np.any(np.isfinite(lb)) or np.any(np.isfinite(ub)))
        self.lam = np.zeros(lb.shape)
        self.mu = penalty
        self.last_violation = np.inf

    def violation(self, X) -> float:
        """Largest bound violation over the knots (0 when feasible)."""
        return float(np.max(np.abs(X - np.clip(X, self.lb, self.ub)))) if self.active else 0.0

    def _outside(self, X):
        z = X + self.lam / self.mu
        return z, z - np.clip(z, self.lb, self.ub)

    def value(self, X) -> float:
        if not self.active:
            return 0.0
        _, e = self._outside(X)
        return float(self.mu / 2 * np.sum(e * e) - np.sum(self.lam ** 2) / (2 * self.mu))

    def derivatives(self, X) -> np.ndarray:
        """[gradient, diagonal Hessian] (N+1, 2nx) of ψ at the knot states X (zero without bounds)."""
        if not self.active:
            return np.zeros((len(X), 2 * X.shape[1]))
        _, e = self._outside(X)
        return np.hstack([self.mu * e, self.mu * (e != 0)])

    def update(self, X):
        """New multipliers at X; a larger penalty if the violation did not fall by SUFFICIENT_DECREASE."""
        v = self.violation(X)
        self.lam = self.mu * self._outside(X)[1]
        if v > SUFFICIENT_DECREASE * self.last_violation:
            self.mu = min(self.mu * PENALTY_GROWTH, PENALTY_MAX)
        self.last_violation = v
