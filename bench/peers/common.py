"""What the benchmark's cases share: the problem as plain numbers, the Kelly (2017) cart-pole equations
written independently of nmpc_ros, the straight-line guess, and the Case protocol (build once, then timed
solves one at a time, so that the runner can interleave the cases and all see the same machine load)."""
import math
import statistics
import time
from collections import defaultdict
from dataclasses import dataclass
from importlib import metadata
from typing import Optional


@dataclass
class Problem:
    """Cart-pole swing-up: move d and invert in T [s], |u| <= u_max [N], |x| <= x_max [m], min ∫u² dt."""

    m_cart: float
    m_pole: float
    length: float
    g: float
    T: float
    u_max: float
    x_max: float
    start: list
    goal: list

    def __str__(self):
        return (f'cart-pole m_cart {self.m_cart:g} kg, m_pole {self.m_pole:g} kg, l {self.length:g} m, g {self.g:g}, '
                f'T {self.T:g} s, |u| <= {self.u_max:g} N, |x| <= {self.x_max:g} m, min ∫u² dt, '
                f'start {[round(v, 6) for v in self.start]}, goal {[round(v, 6) for v in self.goal]}')


def dynamics(p: Problem, x, u, sin, cos) -> list:
    """x' = [q_dot, theta_dot, q_dd, theta_dd] (Kelly 2017, eq. 6.1-6.2; theta = 0 hangs down), on any
    scalar type whose ``sin``/``cos`` are given (CasADi MX, Drake symbolic)."""
    s, c = sin(x[1]), cos(x[1])
    den = p.m_cart + p.m_pole * (1 - c ** 2)
    q_dd = (p.length * p.m_pole * s * x[3] ** 2 + u + p.m_pole * p.g * c * s) / den
    theta_dd = -(p.length * p.m_pole * c * s * x[3] ** 2 + u * c + (p.m_cart + p.m_pole) * p.g * s) / (p.length * den)
    return [x[2], x[3], q_dd, theta_dd]


def straight_line(p: Problem, s: float) -> list:
    """The guess at time s·T (s in [0, 1]): linear from start to goal (the control guess is 0)."""
    return [a + s * (b - a) for a, b in zip(p.start, p.goal)]


def versions(names) -> str:
    """'name version, ...' of the installed distributions among ``names``."""
    found = []
    for name in names:
        try:
            found.append(f'{name} {metadata.version(name)}')
        except metadata.PackageNotFoundError:
            pass
    return ', '.join(found)


def timed(fn, *args):
    """(fn(*args), wall time [s])."""
    t0 = time.perf_counter()
    out = fn(*args)
    return out, time.perf_counter() - t0


@dataclass
class Result:
    """One benchmark row. Times [s]: build = one-time set-up, solve = median solver call on the built
    problem, build_solve = median of set-up plus first solve from scratch (as a script that rebuilds)."""

    impl: str
    method: str
    N: int
    build_s: float
    solve_s: float
    cost: float
    success: bool
    iterations: Optional[int] = None
    build_solve_s: float = math.nan
    dyn_err: float = math.nan
    note: str = ''


class Case:
    """One configuration to time. ``build()`` sets it up once (``build_s``); each ``sample()`` times one
    solve (and whatever else it measures) into ``times[name]``; ``result()`` reports the medians."""

    impl = ''

    def __init__(self, method: str, N: int):
        self.method, self.N = method, N
        self.build_s = math.nan
        self.times = defaultdict(list)

    def median(self, name: str) -> float:
        return statistics.median(self.times[name]) if self.times[name] else math.nan

    def time(self, name: str, fn, *args):
        """fn(*args), its wall time appended to times[name]."""
        out, dt = timed(fn, *args)
        self.times[name].append(dt)
        return out

    def build(self):
        raise NotImplementedError

    def sample(self):
        raise NotImplementedError

    def result(self) -> Result:
        raise NotImplementedError
