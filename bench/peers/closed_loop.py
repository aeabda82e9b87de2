"""What the closed-loop NMPC benchmark's controllers share (bench/nmpc_closed_loop.py): the tracking problem
as plain numbers, its stage and terminal costs on CasADi types, one RK4 step, the plant (the Kelly
equations of common.py, RK4 at 1 ms, control held over each period) and the closed-loop outcome check."""
import math
import statistics
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from nmpc_ros.closed_loop import settle_time

from .common import Problem, dynamics

PLANT_STEP = 1e-3  # [s]
TOLERANCE = 0.05   # [rad]: |theta - pi| below this counts as upright


@dataclass
class Tracking(Problem):
    """Cart-pole NMPC to ``goal`` from ``start``: N intervals of dt = T/N [s], running cost
    L = Σ Q_i (x_i - goal_i)² + R u² + penalty · max(0, |x_0| - x_max)² [per s], terminal
    Φ = Σ Qf_i (x_i - goal_i)², |u| <= u_max [N]; ``duration`` [s] of closed loop."""

    Q: list
    R: float
    Qf: list
    N: int
    penalty: float
    duration: float

    @property
    def dt(self) -> float:
        return self.T / self.N

    @property
    def steps(self) -> int:
        return int(round(self.duration / self.dt))

    def __str__(self):
        return (f'cart-pole m_cart {self.m_cart:g} kg, m_pole {self.m_pole:g} kg, l {self.length:g} m, g {self.g:g}; '
                f'NMPC N {self.N}, dt {self.dt:g} s, goal {[round(v, 6) for v in self.goal]}, Q {self.Q}, '
                f'R {self.R:g}, Qf {self.Qf}, |u| <= {self.u_max:g} N, soft |x| <= {self.x_max:g} m '
                f'(+{self.penalty:g}·violation² in L); {self.duration:g} s of closed loop from {self.start}')


def f(p: Problem, x, u):
    """x' (CasADi column) of the Kelly equations."""
    return ca.vertcat(*dynamics(p, x, u, ca.sin, ca.cos))


def stage_cost(p: Tracking, x, u):
    """L(x, u), the running-cost integrand [per s], on CasADi types."""
    err = [x[i] - p.goal[i] for i in range(4)]
    soft = ca.fmax(0, x[0] - p.x_max) ** 2 + ca.fmax(0, -p.x_max - x[0]) ** 2
    return sum(q * e ** 2 for q, e in zip(p.Q, err)) + p.R * u[0] ** 2 + p.penalty * soft


def terminal_cost(p: Tracking, x):
    """Φ(x) on CasADi types."""
    return sum(q * (x[i] - p.goal[i]) ** 2 for i, q in enumerate(p.Qf))


def rk4(rhs, x, u, h):
    """x after one classic RK4 step of length h [s] of x' = rhs(x, u), u held."""
    k1 = rhs(x, u)
    k2 = rhs(x + h / 2 * k1, u)
    k3 = rhs(x + h / 2 * k2, u)
    k4 = rhs(x + h * k3, u)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


class Plant:
    """The simulated cart-pole: ``period`` [s] of RK4 steps of PLANT_STEP on the Kelly equations, the
    command clamped to |u| <= u_max (as MuJoCo's ctrlrange) and held (zero-order hold)."""

    def __init__(self, p: Tracking):
        x, u = ca.SX.sym('x', 4), ca.SX.sym('u')
        step = ca.Function('plant_step', [x, u], [rk4(lambda x_, u_: f(p, x_, u_), x, u, PLANT_STEP)])
        self.n = int(round(p.dt / PLANT_STEP))
        self.fine = step.mapaccum(self.n)
        self.u_max = p.u_max

    def run(self, x, u: float) -> np.ndarray:
        """The states (n, 4) at every plant step of one period from x (4,) under command u [N]."""
        u = min(max(u, -self.u_max), self.u_max)
        return np.array(self.fine(x, ca.repmat(u, 1, self.n))).T


@dataclass
class Record:
    """One closed loop: per control step its wall time [s] (the whole controller call), the solver's own
    time [s] (nan if not reported), iterations, whether it succeeded; commands [N]; plant states."""

    wall: list = field(default_factory=list)
    solver: list = field(default_factory=list)
    iterations: list = field(default_factory=list)
    ok: list = field(default_factory=list)
    u: list = field(default_factory=list)
    t: list = field(default_factory=lambda: [0.0])
    x: list = field(default_factory=list)

    def add(self, wall: float, u, ok, solver_s, iterations):
        """One control step's figures (u: the command, any array-like of one entry)."""
        self.wall.append(wall)
        self.u.append(float(np.asarray(u).ravel()[0]))
        self.ok.append(bool(ok))
        self.solver.append(solver_s)
        self.iterations.append(iterations)


class Controller:
    """One NMPC implementation. ``control(t, x)`` returns (u [N], ok, solver time [s] or nan, iterations
    or None) for the state x (4,) at time t [s]; ``build()`` (timed, ``build_s``) makes a fresh one."""

    name = ''
    note = ''

    def build(self):
        raise NotImplementedError

    def control(self, t: float, x: np.ndarray):
        raise NotImplementedError


class Loop:
    """A controller closed around its own plant, stepped one control period at a time."""

    def __init__(self, controller: Controller, plant: Plant, p: Tracking):
        self.c, self.plant, self.p = controller, plant, p
        t0 = time.perf_counter()
        controller.build()
        self.build_s = time.perf_counter() - t0
        self.rec = Record(x=[np.array(p.start, float)])

    def step(self, k: int):
        """Control step k: the controller's command for the latest state, then one period of the plant."""
        rec, x = self.rec, self.rec.x[-1]
        t0 = time.perf_counter()
        out = self.c.control(k * self.p.dt, x)
        rec.add(time.perf_counter() - t0, *out)
        u = rec.u[-1]
        fine = self.plant.run(x, u) if math.isfinite(u) else np.full((self.plant.n, 4), np.nan)
        rec.x.extend(fine)
        rec.t.extend(k * self.p.dt + PLANT_STEP * np.arange(1, self.plant.n + 1))


def theta_error(x) -> np.ndarray:
    """|theta - pi| wrapped to [0, pi] [rad] for states x (M, 4)."""
    return np.abs((np.asarray(x)[:, 1] - math.pi + math.pi) % (2 * math.pi) - math.pi)


def outcome(rec: Record, u_max: float) -> dict:
    """The closed-loop check: settle time [s] (|theta - pi| < TOLERANCE from then to the end, None if
    not), final |theta - pi| [rad], max |u| [N], any NaN, and whether that is a success."""
    x, u = np.array(rec.x), np.array(rec.u)
    err = theta_error(x)
    nan = bool(not np.all(np.isfinite(x)) or not np.all(np.isfinite(u)))
    settled = None if nan else settle_time(np.array(rec.t), err, TOLERANCE)
    max_u = float(np.max(np.abs(u)))
    return {'settle_s': settled, 'final_err': float(err[-1]), 'max_u': max_u, 'nan': nan,
            'success': settled is not None and max_u <= u_max + 1e-6 and not nan}


def stats_ms(values) -> tuple:
    """(median, p95, max) of ``values`` [s], in ms (nan when empty or not reported)."""
    v = np.array([x for x in values if x is not None and math.isfinite(x)], float)
    if v.size == 0:
        return (math.nan,) * 3
    return 1e3 * statistics.median(v), 1e3 * float(np.percentile(v, 95)), 1e3 * float(v.max())
