"""Funnels along a TVLQR-stabilized plan: a time-varying level ρ(t) of V(t, x) = (x − x₀(t))ᵀ S(t) (x − x₀(t)),
estimated backwards from the goal's region by simulation (the sampling-based variant of Tedrake et al. 2010).

At each funnel knot t_k (from the last to the first), starts are sampled in {V(t_k) ≤ ρ_cap} and simulated
under the saturated TVLQR. A start fails when it leaves the funnel at a later time (where ρ is already
fixed) before it reaches the goal's region {V_goal ≤ ρ_goal}, or never reaches it by the plan's end;
ρ(t_k) is the least V of a failed start (times a margin; ρ_cap if none failed). One batched simulation
serves every knot: where a start goes does not depend on ρ. A sampled funnel is an estimate, not a certificate; fresh
samples inside it (verify) measure how often it is wrong.
"""
from dataclasses import dataclass

import numpy as np

from .roa import GoalLQR, wrapped


@dataclass
class Branch:
    """A plan on a uniform grid of step dt [s]: t (N,), x (N, nx), u (N, nu), TVLQR K (N, nu, nx), S (N, nx, nx),
    and the funnel's ρ (N,) (zeros until estimated). It ends at the goal."""

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    K: np.ndarray
    S: np.ndarray
    rho: np.ndarray

    @classmethod
    def from_tvlqr(cls, tvlqr, dt: float) -> 'Branch':
        """Sample a TVLQR (control/tvlqr.py) and its plan every dt seconds."""
        t = np.arange(0.0, tvlqr.plan.T + dt / 2, dt) + tvlqr.plan.t[0]
        x, u = tvlqr.plan.at(t)
        i = np.clip(np.searchsorted(tvlqr.t, t), 0, len(tvlqr.t) - 1)  # nearest Riccati grid point at or after t
        return cls(t - t[0], x, u, tvlqr.K[i], tvlqr.S[i], np.zeros(len(t)))

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0])

    def V(self, i, x, angles) -> np.ndarray:
        """V at grid indices i (B,) for states x (B, nx)."""
        e = wrapped(x - self.x[i], angles)
        return np.einsum('bi,bij,bj->b', e, self.S[i], e)

    def command(self, i, x, angles, u_min, u_max) -> np.ndarray:
        """The saturated TVLQR command (B, nu) at grid indices i (B,) (clipped to the plan) for states x (B, nx)."""
        i = np.clip(i, 0, len(self.t) - 1)
        e = wrapped(x - self.x[i], angles)
        return np.clip(self.u[i] - np.einsum('bij,bj->bi', self.K[i], e), u_min, u_max)


def branch_policy(branch: Branch, goal: GoalLQR):
    """policy(t, x) for the batched simulators: the branch's TVLQR until its end, the goal LQR after."""
    def policy(t, x):
        i = np.rint(t / branch.dt).astype(int)
        u = branch.command(i, x, goal.angles, goal.u_min, goal.u_max)
        after = i >= len(branch.t) - 1
        if np.any(after):
            u[after] = goal.command(x[after])
        return u
    return policy


def sample_ellipsoids(centers, S, rho, rng, radial_power: float) -> np.ndarray:
    """One state per row in {(x − c)ᵀ S (x − c) ≤ ρ}: centers (B, nx), S (B, nx, nx), rho (B,);
    V/ρ is distributed as U^radial_power (2/nx: uniform in volume; 1: uniform in V)."""
    B, nx = centers.shape
    d = rng.standard_normal((B, nx))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d *= np.sqrt(rho * rng.random(B) ** radial_power)[:, None]
    L = np.linalg.cholesky(S)
    return centers + np.linalg.solve(np.transpose(L, (0, 2, 1)), d[:, :, None])[:, :, 0]


def _knots(N: int, every: int) -> np.ndarray:
    return np.unique(np.r_[np.arange(0, N, every), N - 1])


def _runs(simulate, branch, goal, rho_goal, i0, starts):
    """For starts (B, nx) at grid indices i0 (B,): V at every later grid index (B, N) (−inf where the run
    has not started yet or has already reached the goal's region) and whether it reached that region."""
    B, N = len(starts), len(branch.t)
    xs = simulate(branch_policy(branch, goal), starts, branch.t[-1], branch.t[i0])  # (N, B, nx)
    V = np.full((B, N), -np.inf)
    reached = np.zeros(B, bool)
    for s in range(N):
        i = i0 + s
        live = (i < N) & ~reached
        if not np.any(live):
            break
        V[live, i[live]] = branch.V(i[live], xs[s, live], goal.angles)
        reached |= live & (goal.V(xs[s]) <= rho_goal)
    return V, reached


def estimate(branch: Branch, goal: GoalLQR, rho_goal: float, simulate, rng, knot_every: int = 20,
             samples: int = 60, rho_cap: float = None, margin: float = 0.9) -> np.ndarray:
    """Set and return branch.rho (N,), estimated at every knot_every-th grid point (and the end).

    Between knots ρ takes the later knot's value, so a run from knot k is checked at every grid point
    after it against levels already fixed. simulate(policy, x0 (B, nx), T, t0 (B,)) -> states
    (steps + 1, B, nx) on the branch's grid. rho_cap: the largest ρ tried (default 4 ρ_goal). margin: the
    least failed V is scaled by it (sampling misses some of the failures just inside).
    """
    N = len(branch.t)
    knots = _knots(N, knot_every)
    cap = 4 * rho_goal if rho_cap is None else rho_cap
    i0 = np.repeat(knots, samples)
    starts = sample_ellipsoids(branch.x[i0], branch.S[i0], np.full(len(i0), cap), rng, radial_power=1.0)
    V, reached = _runs(simulate, branch, goal, rho_goal, i0, starts)
    rho = np.zeros(N)
    rho[-1] = min(cap, rho_goal * _goal_scale(branch, goal))
    for k in range(len(knots) - 2, -1, -1):
        rho[knots[k] + 1:knots[k + 1]] = rho[knots[k + 1]]
        mine = i0 == knots[k]
        failed = ~reached[mine] | np.any(V[mine][:, knots[k] + 1:] > rho[knots[k] + 1:], axis=1)
        rho[knots[k]] = margin * float(np.min(V[mine][failed, knots[k]])) if np.any(failed) else cap
    branch.rho = rho
    return rho


def _goal_scale(branch, goal) -> float:
    """The largest c with {V_end ≤ c ρ} inside {V_goal ≤ ρ} (1 when S(T) is the goal's S)."""
    return float(np.min(np.linalg.eigvals(np.linalg.solve(goal.S, branch.S[-1])).real))


def verify(branch: Branch, goal: GoalLQR, rho_goal: float, simulate, rng, knot_every: int = 20,
           samples: int = 60):
    """Fresh starts uniform in the funnel's ellipsoids at each knot: (tried, that stayed in the funnel
    until they reached the goal's region)."""
    i0 = np.repeat(_knots(len(branch.t), knot_every), samples)
    starts = sample_ellipsoids(branch.x[i0], branch.S[i0], branch.rho[i0], rng, radial_power=2 / branch.x.shape[1])
    V, reached = _runs(simulate, branch, goal, rho_goal, i0, starts)
    ok = reached & ~np.any(V > branch.rho[None], axis=1)
    return len(starts), int(np.sum(ok))
