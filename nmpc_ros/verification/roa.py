"""Region of attraction of the saturated LQR at an equilibrium: a sound certificate and a simulated estimate.

The controller u = sat(u* − K(x − x*)) with K, S from the continuous-time Riccati equation at (x*, u*);
V(x) = (x − x*)ᵀ S (x − x*). A level ρ is a region of attraction when V̇ < 0 on {0 < V ≤ ρ}: the
sublevel set is then invariant and every start in it converges to x*.

Certificate (sound for the true trigonometric, saturated dynamics). In z = Lᵀ(x − x*) (S = L Lᵀ), V = |z|².
- Inner ball |z|² ≤ ρ_in: the saturation is inactive there (checked exactly from K), V̇(0) = 0 and
  ∇V̇(0) = 0, so V̇(z) = ½ zᵀ H(ξ) z for some ξ in the ball (Taylor). An interval enclosure [H] of the
  Hessian over the ball's bounding box with λ_max(mid [H]) + ‖rad [H]‖₂ < 0 makes every such H negative
  definite (Weyl), hence V̇ < 0 on the ball except at 0.
- Shell ρ_in ≤ |z|² ≤ ρ: branch and bound over boxes in z. A box is cleared when the interval enclosure
  of V̇ (natural enclosure intersected with the mean-value form, both sound — see interval.py) is < 0,
  or when it lies outside the shell; otherwise it is bisected along its widest side. A box that is still
  uncleared at the smallest width bounds ρ from above by its least V (at least ρ_in: the inner ball is
  proven already). The certified ρ is the least such
  V (or the searched ρ_max): every point with V below it has V̇ < 0.
Both use floating point with outward-widened intervals, so rounding cannot turn a true bound false.
"""
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..control.lqr import care, jacobians
from .interval import IntervalFunction

METHOD = ('interval branch-and-bound on V̇ over the shell ρ_in ≤ V ≤ ρ (natural ∩ mean-value enclosures of the '
          'true saturated trigonometric dynamics), interval-Hessian negativity on the inner ball V ≤ ρ_in')


@dataclass
class GoalLQR:
    """u = sat(u_goal − K(x − x_goal)) with V = (x − x_goal)ᵀ S (x − x_goal); angle errors wrapped to (−π, π].

    x_goal (nx,), u_goal (nu,), S (nx, nx), K (nu, nx), u_min/u_max (nu,), angles: state indices.
    """

    x_goal: np.ndarray
    u_goal: np.ndarray
    S: np.ndarray
    K: np.ndarray
    u_min: np.ndarray
    u_max: np.ndarray
    angles: tuple = ()

    def error(self, x) -> np.ndarray:
        """x − x_goal (B, nx) for x (B, nx), angle components wrapped to (−π, π]."""
        return wrapped(np.atleast_2d(x) - self.x_goal, self.angles)

    def V(self, x) -> np.ndarray:
        e = self.error(x)
        return np.einsum('bi,ij,bj->b', e, self.S, e)

    def command(self, x) -> np.ndarray:
        """The saturated command (B, nu) for states x (B, nx)."""
        return np.clip(self.u_goal - self.error(x) @ self.K.T, self.u_min, self.u_max)


def wrapped(e, angles) -> np.ndarray:
    """e (B, nx) with the components ``angles`` moved to (−π, π]."""
    e = np.array(e, float)
    if len(angles):
        a = list(angles)
        e[:, a] = (e[:, a] + np.pi) % (2 * np.pi) - np.pi
    return e


def goal_lqr(model, x_goal, Q, R, u_goal=None, angles=()) -> GoalLQR:
    """The LQR (Q (nx,), R (nu,) diagonal weights) at the equilibrium (x_goal, u_goal = 0 by default).

    Raises ValueError when (x_goal, u_goal) is not an equilibrium or is outside the actuator limits.
    """
    x_goal = np.asarray(x_goal, float)
    u_goal = np.zeros(model.nu) if u_goal is None else np.asarray(u_goal, float)
    if np.max(np.abs(model.xdot(x_goal, u_goal))) > 1e-9:
        raise ValueError(f'x_goal {x_goal.tolist()}, u_goal {u_goal.tolist()} is not an equilibrium of {model.name}')
    if np.any(u_goal <= model.u_min) or np.any(u_goal >= model.u_max):
        raise ValueError(f'u_goal {u_goal.tolist()} is not strictly inside the actuator limits')
    A, B = (np.array(M) for M in jacobians(model)(x_goal, u_goal))
    Rm = np.diag(np.asarray(R, float))
    S = care(A, B, np.diag(np.asarray(Q, float)), Rm)
    return GoalLQR(x_goal, u_goal, S, np.linalg.solve(Rm, B.T @ S), model.u_min, model.u_max, tuple(angles))


@dataclass
class Certificate:
    """rho: certified level; rho_inner: the inner ball proven by the Hessian; rho_max: the searched cap;
    boxes: boxes evaluated; seconds: wall time; exhausted: the box budget ended the search."""

    rho: float
    rho_inner: float
    rho_max: float
    boxes: int
    seconds: float
    exhausted: bool = False   # the box budget ran out first: rho is still sound, only less tight
    method: str = METHOD


def _vdot(model, lqr, saturated: bool):
    """V̇ as an SX expression of z = Lᵀ(x − x*), and z."""
    L = np.linalg.cholesky(lqr.S)
    Lit = np.linalg.inv(L.T)
    z = ca.SX.sym('z', model.nx)
    e = ca.mtimes(ca.DM(Lit), z)
    u = ca.DM(lqr.u_goal) - ca.mtimes(ca.DM(lqr.K), e)
    if saturated:
        # if_else rather than fmin/fmax: CasADi differentiates it into branch selections the interval
        # arithmetic encloses (both branches where the comparison is undecided), so the gradient is sound.
        u = ca.vertcat(*[ca.if_else(u[j] > hi, hi, ca.if_else(u[j] < lo, lo, u[j]))
                         for j, (lo, hi) in enumerate(zip(lqr.u_min, lqr.u_max))])
    return 2 * ca.dot(z, ca.mtimes(ca.DM(L.T), model.f(ca.DM(lqr.x_goal) + e, u))), z, Lit


def angle_cap(lqr) -> float:
    """The largest ρ whose sublevel set keeps every angle error within ±π (so that wrapping is moot)."""
    Sinv = np.linalg.inv(lqr.S)
    return float(min((np.pi ** 2 / Sinv[i, i] for i in lqr.angles), default=np.inf))


def inner_level(model, lqr, rho_max: float, halvings: int = 40, refinements: int = 12) -> float:
    """The largest ρ_in ≤ min(r_sat², rho_max) found (halving, then bisection) on which the unsaturated
    Hessian test proves V̇ < 0; r_sat is the radius in z where the saturation starts."""
    vdot, z, Lit = _vdot(model, lqr, saturated=False)
    H = IntervalFunction(ca.Function('H', [z], [ca.vec(ca.hessian(vdot, z)[0])]))
    KL = lqr.K @ Lit
    room = np.minimum(lqr.u_max - lqr.u_goal, lqr.u_goal - lqr.u_min)
    r = min(float(np.min(room / np.linalg.norm(KL, axis=1))), np.sqrt(rho_max))
    n = model.nx

    def proven(r):
        lo, hi = H(-r * np.ones((1, n)), r * np.ones((1, n)))
        lo, hi = lo.reshape(n, n), hi.reshape(n, n)
        mid, rad = (lo + hi) / 2, (hi - lo) / 2
        return bool(np.all(np.isfinite(lo)) and
                    np.max(np.linalg.eigvalsh((mid + mid.T) / 2)) + np.linalg.norm(rad, 2) < 0)

    if proven(r):
        return r * r
    for _ in range(halvings):
        bad, r = r, r / 2
        if proven(r):
            for _ in range(refinements):
                mid = (r + bad) / 2
                r, bad = (mid, bad) if proven(mid) else (r, mid)
            return r * r
    raise ValueError('could not prove V̇ < 0 near the goal (is the LQR stabilizing?)')


def certify(model, lqr, rho_max: float = np.inf, min_width: float = 2.0 ** -8, batch: int = 20_000,
            max_boxes: int = 3_000_000) -> Certificate:
    """The certified ρ ≤ min(rho_max, angle_cap) for ``lqr`` on ``model`` (see the module docstring).

    min_width: smallest box side, relative to the box's distance √V from the goal. After max_boxes boxes
    the search stops with the least V of the boxes left (still sound).
    """
    start = time.perf_counter()
    rho_max = min(rho_max, angle_cap(lqr))
    if not np.isfinite(rho_max):
        raise ValueError('certify needs a finite rho_max when no state is an angle')
    rho_in = inner_level(model, lqr, rho_max)
    vdot, z, _ = _vdot(model, lqr, saturated=True)
    F = IntervalFunction(ca.Function('Vdot', [z], [vdot]))
    G = IntervalFunction(ca.Function('dVdot', [z], [ca.gradient(vdot, z)]))
    n, R = model.nx, np.sqrt(rho_max)
    lo, hi = -R * np.ones((1, n)), R * np.ones((1, n))
    best, evaluated, exhausted = rho_max, 0, False
    while len(lo):
        v_lo = np.sum(np.where((lo <= 0) & (hi >= 0), 0.0, np.minimum(lo ** 2, hi ** 2)), axis=1)
        v_hi = np.sum(np.maximum(lo ** 2, hi ** 2), axis=1)
        keep = (v_lo < best) & (v_hi > rho_in)
        lo, hi, v_lo = lo[keep], hi[keep], v_lo[keep]
        order = np.argsort(v_lo)
        lo, hi, v_lo = lo[order], hi[order], v_lo[order]
        blo, bhi, bv, lo, hi = lo[:batch], hi[:batch], v_lo[:batch], lo[batch:], hi[batch:]
        if not len(blo):
            break
        evaluated += len(blo)
        if evaluated > max_boxes:  # out of budget: every box left still bounds ρ by its least V
            best = min(best, max(float(np.min(np.r_[bv, v_lo[batch:]])), rho_in))
            exhausted = True
            break
        c = (blo + bhi) / 2
        natural = F(blo, bhi)[1].ravel()
        g_lo, g_hi = G(blo, bhi)  # mean-value form: V̇(c) + Σ [g]ᵢ [−dᵢ, dᵢ]
        mean_value = F(c, c)[1].ravel() + np.sum(np.maximum(np.abs(g_lo), np.abs(g_hi)) * (bhi - blo) / 2, axis=1)
        upper = np.minimum(natural, mean_value)
        open_ = upper >= 0
        blo, bhi, bv = blo[open_], bhi[open_], bv[open_]
        width = bhi - blo
        finest = np.max(width, axis=1) <= min_width * np.sqrt(np.maximum(bv, rho_in))
        if np.any(finest):  # its points with V̇ ≥ 0, if any, lie outside the proven inner ball
            best = min(best, max(float(np.min(bv[finest])), rho_in))
        blo, bhi, width = blo[~finest], bhi[~finest], width[~finest]
        axis = np.argmax(width, axis=1)
        rows = np.arange(len(blo))
        mid = (blo[rows, axis] + bhi[rows, axis]) / 2
        left_hi, right_lo = bhi.copy(), blo.copy()
        left_hi[rows, axis], right_lo[rows, axis] = mid, mid
        lo = np.concatenate([lo, blo, right_lo])
        hi = np.concatenate([hi, left_hi, bhi])
    return Certificate(float(best), float(rho_in), float(rho_max), evaluated, time.perf_counter() - start, exhausted)


def sample_level_set(lqr, rho: float, n: int, rng) -> np.ndarray:
    """n states (n, nx) uniformly distributed in the ellipsoid {V ≤ rho}."""
    nx = len(lqr.x_goal)
    d = rng.standard_normal((n, nx))
    d *= (rng.random(n) ** (1 / nx) / np.linalg.norm(d, axis=1))[:, None]
    L = np.linalg.cholesky(lqr.S)
    return lqr.x_goal + np.sqrt(rho) * np.linalg.solve(L.T, d.T).T


def converged(lqr, x, tol: float = 1e-2) -> np.ndarray:
    """Whether each state (B, nx) is within tol (state units) of the goal in every component."""
    return np.max(np.abs(lqr.error(x)), axis=1) <= tol


def simulated_rho(lqr, starts, ok) -> float:
    """The largest ρ for which every sampled start with V < ρ converged: the least V of a failed start
    (inf if none failed). starts (B, nx), ok (B,) bool."""
    return float(np.min(lqr.V(starts[~ok]))) if not np.all(ok) else np.inf
