"""LQR-trees (Tedrake et al. 2010): TVLQR-stabilized plans whose funnels cover a box of initial states,
grown from random samples, saved to a file, and run as a controller.

Growth: draw a state from the box; if a funnel (or the goal's region) contains it, it is covered;
otherwise plan from it to the goal (Hermite-Simpson, the project's planner), stabilize the plan with
TVLQR, estimate its funnel (funnel.py) and add the branch. Every branch ends at the goal, whose region
{V_goal ≤ ρ_goal} (the certified ROA of the goal LQR) is the tree's root. Stop when the running fraction of
covered samples reaches the target or the budget of plans is spent.
"""
import time
from dataclasses import dataclass, field

import numpy as np

from .funnel import Branch, estimate
from .roa import GoalLQR

OUTSIDE, GOAL, FOLLOW = 0, 1, 2  # what the controller does for a state: no funnel holds it, goal LQR, a branch


@dataclass
class Tree:
    """The goal LQR with its region level rho_goal, and the branches (plans with TVLQR and funnels)."""

    robot: str
    goal: GoalLQR
    rho_goal: float
    branches: list = field(default_factory=list)

    def locate(self, x):
        """For states x (B, nx): (branch (B,) int, index (B,) int, in_goal (B,) bool). branch −1 where no
        funnel holds x; among the funnels that do, the one with the least time to go."""
        x = np.atleast_2d(x)
        B = len(x)
        best_b, best_i, best_ttg = np.full(B, -1), np.zeros(B, int), np.full(B, np.inf)
        for b, br in enumerate(self.branches):
            e = x[:, None, :] - br.x[None]  # (B, N, nx)
            for a in self.goal.angles:
                e[..., a] = (e[..., a] + np.pi) % (2 * np.pi) - np.pi
            V = np.einsum('bni,nij,bnj->bn', e, br.S, e)
            inside = V <= br.rho[None]
            ttg = np.where(inside, br.t[-1] - br.t[None], np.inf)
            i = np.argmin(ttg, axis=1)
            t = ttg[np.arange(B), i]
            better = t < best_ttg
            best_b[better], best_i[better], best_ttg[better] = b, i[better], t[better]
        return best_b, best_i, self.goal.V(x) <= self.rho_goal

    def save(self, path):
        """Write the tree to an .npz file (branches concatenated; ``offsets`` separate them)."""
        if not self.branches:
            raise ValueError('an LQR-tree without branches: nothing to save')
        g = self.goal
        branches = {n: np.concatenate([getattr(b, n) for b in self.branches]) for n in ('t', 'x', 'u', 'K', 'S', 'rho')}
        np.savez_compressed(path, robot=self.robot, x_goal=g.x_goal, u_goal=g.u_goal, S_goal=g.S, K_goal=g.K,
                            u_min=g.u_min, u_max=g.u_max, angles=np.asarray(g.angles, int), rho_goal=self.rho_goal,
                            offsets=np.cumsum([0] + [len(b.t) for b in self.branches]), **branches)

    @classmethod
    def load(cls, path) -> 'Tree':
        """Read a tree written by save; raises FileNotFoundError, or ValueError for a malformed file."""
        try:
            with np.load(path) as d:
                goal = GoalLQR(d['x_goal'], d['u_goal'], d['S_goal'], d['K_goal'], d['u_min'], d['u_max'],
                               tuple(int(a) for a in d['angles']))
                off = d['offsets']
                branches = [Branch(*(d[n][off[j]:off[j + 1]] for n in ('t', 'x', 'u', 'K', 'S', 'rho')))
                            for j in range(len(off) - 1)]
                tree = cls(str(d['robot']), goal, float(d['rho_goal']), branches)
        except (KeyError, OSError, ValueError, EOFError) as e:   # (EOFError: an empty file)
            if isinstance(e, FileNotFoundError):
                raise
            raise ValueError(f'{path}: not an LQR-tree file ({e})') from e
        nx = len(goal.x_goal)
        for b in branches:
            if b.x.shape[1:] != (nx,) or b.S.shape[1:] != (nx, nx) or len(b.t) < 2 or not np.all(np.isfinite(b.rho)):
                raise ValueError(f'{path}: malformed branch in the LQR-tree file')
        return tree


class TreeController:
    """Runs a Tree for B states at once; a followed branch advances by the time between calls (rounded to
    its grid step; at least one step).

    A state in the goal's region gets the goal LQR. A state following a branch keeps following it while
    its funnel holds it; otherwise the funnel holding it with the least time to go is chosen. A state in
    no funnel gets the goal LQR and mode OUTSIDE (the node falls back to NMPC there).
    """

    def __init__(self, tree: Tree, B: int = 1):
        self.tree = tree
        self.branch, self.index = np.full(B, -1), np.zeros(B, int)
        self.last_t = None

    def __call__(self, t, x):
        """Commands (B, nu) for states x (B, nx); sets self.mode (B,) to OUTSIDE, GOAL or FOLLOW."""
        tree, g = self.tree, self.tree.goal
        x = np.atleast_2d(x)
        u = g.command(x)
        in_goal = g.V(x) <= tree.rho_goal
        keep = np.zeros(len(x), bool)
        t = float(np.max(t))
        elapsed = 0.0 if self.last_t is None else t - self.last_t
        self.last_t = t
        for b, br in enumerate(tree.branches):  # still inside the funnel being followed, that much later?
            mine = (self.branch == b) & ~in_goal
            if np.any(mine):
                i = np.minimum(self.index[mine] + max(1, int(round(elapsed / br.dt))), len(br.t) - 1)
                ok = br.V(i, x[mine], g.angles) <= br.rho[i]
                rows = np.flatnonzero(mine)[ok]
                keep[rows], self.index[rows] = True, i[ok]
        lost = ~keep & ~in_goal
        if np.any(lost):
            b, i, _ = tree.locate(x[lost])
            self.branch[lost], self.index[lost] = b, i
        self.branch[in_goal] = -1
        follow = (self.branch >= 0) & ~in_goal
        for b, br in enumerate(tree.branches):
            mine = follow & (self.branch == b)
            if np.any(mine):
                u[mine] = br.command(self.index[mine], x[mine], g.angles, g.u_min, g.u_max)
        self.mode = np.where(in_goal, GOAL, np.where(follow, FOLLOW, OUTSIDE))
        return u


def grow(tree: Tree, plan_branch, simulate, box, rng, coverage: float = 0.95, budget: int = 50, window: int = 300,
         max_samples: int = 5000, log=print) -> dict:
    """Add branches to ``tree`` until ``window`` consecutive samples are covered at the ``coverage`` rate,
    ``budget`` plans were tried, or ``max_samples`` were drawn. Returns the growth statistics.

    plan_branch(x0 (nx,)) -> Branch (rho unset) or None when the planner fails; simulate as in funnel.estimate;
    box (lower (nx,), upper (nx,)).
    """
    lo, hi = box
    covered, plans, failed, start = [], 0, 0, time.perf_counter()
    while plans < budget and len(covered) < max_samples:
        x0 = lo + (hi - lo) * rng.random(len(lo))
        b, _, in_goal = tree.locate(x0[None])
        hit = bool(in_goal[0] or b[0] >= 0)
        covered.append(hit)
        if len(covered) >= window and np.mean(covered[-window:]) >= coverage:
            break
        if hit:
            continue
        plans += 1
        branch = plan_branch(x0)
        if branch is None:
            failed += 1
            continue
        estimate(branch, tree.goal, tree.rho_goal, simulate, rng, knot_every=20, samples=60)
        tree.branches.append(branch)
        recent = np.mean(covered[-window:])
        log(f'branch {len(tree.branches)} from {np.round(x0, 2).tolist()}: funnel ρ(0) = {branch.rho[0]:.3g}; '
            f'{recent:.0%} of the last {min(window, len(covered))} samples covered')
    return {'samples': len(covered), 'plans_tried': plans, 'plans_failed': failed, 'branches': len(tree.branches),
            'window_coverage': float(np.mean(covered[-window:])), 'seconds': time.perf_counter() - start}
