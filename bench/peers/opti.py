"""The swing-up the way a course writes it: casadi.Opti (MX), one variable per knot and midpoint, one
``subject_to`` per interval constraint and per bound, ipopt with its default options (printing off);
optionally with ``expand=True`` (the MX graph expanded to SX before ipopt is built, a one-word change)."""
import casadi as ca

from .common import Case, Problem, Result, dynamics, straight_line

METHODS = ('trapezoidal', 'hermite_simpson')


def declare(p: Problem, method: str, N: int, expand: bool = False) -> ca.Opti:
    """A fresh Opti holding the transcribed problem and the straight-line guess (not yet solved)."""
    opti = ca.Opti()
    h = p.T / N
    X = [knot(opti, p, k / N) for k in range(N + 1)]
    U = [control(opti, p) for _ in range(N + 1)]
    opti.subject_to(X[0] == p.start)
    opti.subject_to(X[N] == p.goal)
    interval = trapezoidal if method == 'trapezoidal' else hermite_simpson
    opti.minimize(sum(interval(opti, p, X, U, k, h, N) for k in range(N)))
    opti.solver('ipopt', {'print_time': False, 'expand': expand}, {'print_level': 0, 'sb': 'yes'})
    return opti


def knot(opti, p, s):
    """A state variable at time s·T with |cart position| <= x_max, its guess on the straight line."""
    x = opti.variable(4)
    opti.subject_to(opti.bounded(-p.x_max, x[0], p.x_max))
    opti.set_initial(x, straight_line(p, s))
    return x


def control(opti, p):
    """A control variable with |u| <= u_max, its guess 0."""
    u = opti.variable()
    opti.subject_to(opti.bounded(-p.u_max, u, p.u_max))
    opti.set_initial(u, 0)
    return u


def f(p, x, u):
    return ca.vertcat(*dynamics(p, x, u, ca.sin, ca.cos))


def trapezoidal(opti, p, X, U, k, h, N):
    """Trapezoidal defect of interval k; returns its cost (trapezoid rule)."""
    opti.subject_to(X[k + 1] == X[k] + h / 2 * (f(p, X[k], U[k]) + f(p, X[k + 1], U[k + 1])))
    return h / 2 * (U[k] ** 2 + U[k + 1] ** 2)


def hermite_simpson(opti, p, X, U, k, h, N):
    """Hermite-Simpson, separated form: midpoint state and control, interpolation and Simpson defects;
    returns the interval's cost (Simpson's rule)."""
    xm, um = knot(opti, p, (k + 0.5) / N), control(opti, p)
    f0, fm, f1 = f(p, X[k], U[k]), f(p, xm, um), f(p, X[k + 1], U[k + 1])
    opti.subject_to(xm == (X[k] + X[k + 1]) / 2 + h / 8 * (f0 - f1))
    opti.subject_to(X[k + 1] == X[k] + h / 6 * (f0 + 4 * fm + f1))
    return h / 6 * (U[k] ** 2 + 4 * um ** 2 + U[k + 1] ** 2)


def iterations(sol) -> int:
    return int(sol.stats()['iter_count'])


class OptiCase(Case):
    """Times opti.solve() two ways: re-solving one Opti whose ipopt the first solve built (``solve``;
    same guess each time, Opti does not warm-start by itself), and a fresh Opti declared and solved per
    sample, as a script run from the top (``build_solve``)."""

    def __init__(self, problem: Problem, method: str, N: int, expand: bool = False):
        super().__init__(method, N)
        self.problem, self.expand = problem, expand
        self.impl = 'opti+expand' if expand else 'opti'

    def build(self):
        self.opti = self.time('declare', declare, self.problem, self.method, self.N, self.expand)
        self.build_s = self.median('declare')
        self.first = self.time('first_solve', self.opti.solve)

    def sample(self):
        self.sol = self.time('solve', self.opti.solve)
        self.time('build_solve', lambda: declare(self.problem, self.method, self.N, self.expand).solve())

    def result(self) -> Result:
        sol = self.sol
        note = (f'first opti.solve() {self.median("first_solve") * 1e3:.0f} ms (builds ipopt); '
                f'{iterations(self.first)} iterations in the first solve, {iterations(sol)} in re-solves')
        return Result(self.impl, self.method, self.N, self.build_s, self.median('solve'), float(sol.value(self.opti.f)),
                      bool(sol.stats()['success']), iterations(sol), self.median('build_solve'), note=note)


def cases(problem: Problem, knots, methods=METHODS) -> list:
    """Both variants (plain, expand) of every method in ``methods`` that this peer has, at every N."""
    return [OptiCase(problem, m, N, expand) for expand in (False, True) for m in METHODS if m in methods
            for N in knots]
