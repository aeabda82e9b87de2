"""The optimal control problem, declared once, independent of how it is transcribed.

    min   Φ(x(T), r_N) + ∫_0^T L(x, u, r(t)) dt
    s.t.  x' = f(x, u),  x(0) = x0,  x(T) ∈ [goal_lb, goal_ub] (optional),
          x_lb <= x <= x_ub,  u_lb <= u <= u_ub,  lb <= c(x, u) <= ub (path constraints),
          T fixed, or free within T_bounds.

x0, T (when fixed), the goal bounds, the reference r and the cost weights are given at solve time, so
one transcribed and built (or compiled) solver serves every request of the same structure, whatever its
weights. r(t) is piecewise constant: r_k on interval k, r_N for the terminal cost.
"""
from dataclasses import dataclass, field
from typing import Callable, Optional

import casadi as ca
import numpy as np

from .models import Model


@dataclass
class PathConstraint:
    """lb <= fn(x, u) <= ub at every knot; fn returns a CasADi column of the size of lb."""

    fn: Callable
    lb: np.ndarray
    ub: np.ndarray


@dataclass(eq=False)
class OCP:
    """See the module docstring. Bounds are arrays of shape (nx,) or (nu,); +-inf means unbounded.

    stage_cost: (x, u, r) -> scalar integrand L; terminal_cost: (x, r) -> scalar Φ, or None.
    nr: size of the reference r fed to the costs (0 if they ignore it).
    terminal_constraint: whether x(T) is bounded (the goal); NMPC problems usually rely on Φ instead.
    state_bound_penalty: 0 keeps the state bounds hard; w > 0 makes them soft, adding
    w·Σ(max(0, x - x_ub)² + max(0, x_lb - x)²) to L (NMPC: a disturbed state never makes it infeasible).
    weights: the CasADi symbols the costs read their weights from (an NLP parameter, see Weights), or None.
    """

    model: Model
    stage_cost: Callable
    terminal_cost: Optional[Callable] = None
    nr: int = 0
    x_lb: Optional[np.ndarray] = None
    x_ub: Optional[np.ndarray] = None
    u_lb: Optional[np.ndarray] = None
    u_ub: Optional[np.ndarray] = None
    path: list = field(default_factory=list)
    terminal_constraint: bool = True
    free_time: bool = False
    T_bounds: tuple = (0.0, np.inf)
    state_bound_penalty: float = 0.0
    weights: Optional['Weights'] = None

    def __post_init__(self):
        m = self.model
        self.x_lb = _vec(self.x_lb, m.nx, -np.inf)
        self.x_ub = _vec(self.x_ub, m.nx, np.inf)
        self.u_lb = np.maximum(_vec(self.u_lb, m.nu, -np.inf), m.u_min)
        self.u_ub = np.minimum(_vec(self.u_ub, m.nu, np.inf), m.u_max)
        if self.state_bound_penalty < 0:
            raise ValueError('state_bound_penalty must be >= 0')
        if self.free_time and not 0 < self.T_bounds[0] < self.T_bounds[1] < np.inf:
            raise ValueError(f'free final time needs finite bounds 0 < T_min < T_max, got {self.T_bounds}')


def _vec(v, n, fill) -> np.ndarray:
    if v is None:
        return np.full(n, fill)
    v = np.asarray(v, dtype=float).reshape(-1)
    if v.size != n:
        raise ValueError(f'bound has {v.size} entries, expected {n}')
    return v


class Weights:
    """Named blocks of cost weights that enter the NLP as a parameter, not as constants: changing them
    needs neither a new transcription nor a compile. ``sizes``: {name: length} in order; ``values``:
    {name: (length,) numbers}, the defaults every solve uses unless told otherwise."""

    def __init__(self, sizes: dict, values: dict):
        self.names, self.slices, start = list(sizes), {}, 0
        for name, n in sizes.items():
            self.slices[name], start = slice(start, start + n), start + n
        self.sym = ca.SX.sym('weights', start)
        self.values = np.zeros(start)
        self.set(values)

    def __getitem__(self, name) -> ca.SX:
        return self.sym[self.slices[name]]

    def set(self, values: dict):
        """Change some blocks ({name: (length,) numbers}); raises ValueError for an unknown block or size."""
        new = self.values.copy()
        for name, v in values.items():
            if name not in self.slices:
                raise ValueError(f'{name}: not a weight of this problem (weights: {", ".join(self.names)})')
            v = np.asarray(v, float).reshape(-1)
            if v.size != self.slices[name].stop - self.slices[name].start:
                raise ValueError(f'{name}: needs {self.slices[name].stop - self.slices[name].start} values, got {v.size}')
            new[self.slices[name]] = v
        new.flags.writeable = False   # (replaced, never changed in place: a controller may keep what it saw)
        self.values = new

    def get(self, name) -> np.ndarray:
        return self.values[self.slices[name]].copy()


def quadratic_cost(Q, R, c=None):
    """L(x, u, r) = (x - x_r)' Q (x - x_r) + (u - u_r)' R (u - u_r) + c' u, with r = [x_r; u_r].

    Q (nx,), R (nu,), c (nu,): diagonal weights and a linear control weight (e.g. fuel = thrust), as
    numbers or CasADi symbols (then parameters of the NLP, see Weights).
    """
    Q, R = _weight(Q), _weight(R)
    c = ca.DM.zeros(R.numel()) if c is None else _weight(c)
    nx = Q.numel()

    def L(x, u, r):
        ex, eu = x - r[:nx], u - r[nx:]
        return ca.dot(Q * ex, ex) + ca.dot(R * eu, eu) + ca.dot(c, u)
    return L


def quadratic_terminal(Qf):
    """Φ(x, r) = (x - x_r)' Qf (x - x_r), with r = [x_r; u_r] as for ``quadratic_cost``."""
    Qf = _weight(Qf)

    def phi(x, r):
        e = x - r[:Qf.numel()]
        return ca.dot(Qf * e, e)
    return phi


def _weight(w):
    return w if isinstance(w, (ca.SX, ca.MX)) else ca.DM(np.asarray(w, float))


def bound_violation(x, lb, ub):
    """Σ max(0, x - ub)² + max(0, lb - x)² over the finite bounds (a CasADi scalar)."""
    total = 0
    for i in np.flatnonzero(np.isfinite(ub)):
        total += ca.fmax(0, x[int(i)] - ub[i]) ** 2
    for i in np.flatnonzero(np.isfinite(lb)):
        total += ca.fmax(0, lb[i] - x[int(i)]) ** 2
    return total
