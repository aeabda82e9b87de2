"""The NMPC the way a course writes it: casadi.Opti (MX), multiple shooting with one RK4 step per interval
(the running cost integrated along with the state), ipopt with its default options (printing off, timing recorded),
opti.solve() every control step, warm-started by opti.set_initial with the previous solution shifted by
one interval (primal only)."""
import casadi as ca
import numpy as np

from .closed_loop import Controller, Tracking, f, rk4, stage_cost, terminal_cost


def declare(p: Tracking):
    """(opti, X (4, N+1), U (1, N), x0 parameter) of the NMPC problem, not yet solved."""
    opti = ca.Opti()
    X, U, x0 = opti.variable(4, p.N + 1), opti.variable(1, p.N), opti.parameter(4)
    augmented = lambda z, u: ca.vertcat(f(p, z[:4], u), stage_cost(p, z[:4], u))  # noqa: E731 (x', L)
    J = 0
    opti.subject_to(X[:, 0] == x0)
    for k in range(p.N):
        z = rk4(augmented, ca.vertcat(X[:, k], 0), U[:, k], p.dt)
        opti.subject_to(X[:, k + 1] == z[:4])
        J += z[4]
    opti.subject_to(opti.bounded(-p.u_max, U, p.u_max))
    opti.minimize(J + terminal_cost(p, X[:, p.N]))
    opti.solver('ipopt', {'print_time': False, 'record_time': True}, {'print_level': 0, 'sb': 'yes'})
    return opti, X, U, x0


def shifted(v: np.ndarray) -> np.ndarray:
    """Columns moved one earlier, the last repeated."""
    v = np.atleast_2d(v)
    return np.hstack([v[:, 1:], v[:, -1:]])


class OptiNMPC(Controller):
    name = 'opti ipopt'
    note = 'textbook casadi.Opti (MX): RK4 multiple shooting, ipopt defaults, primal warm start (shifted)'

    def __init__(self, p: Tracking):
        self.p = p

    def build(self):
        self.opti, self.X, self.U, self.x0 = declare(self.p)
        self.opti.set_initial(self.X, np.tile(np.reshape(self.p.start, (4, 1)), self.p.N + 1))

    def control(self, t, x):
        opti = self.opti
        opti.set_value(self.x0, x)
        try:
            sol, ok = opti.solve(), True
        except RuntimeError:  # ipopt did not converge: what the course does, take the last iterate
            sol, ok = opti.debug, False
        opti.set_initial(self.X, shifted(sol.value(self.X)))
        opti.set_initial(self.U, shifted(sol.value(self.U)))
        stats = sol.stats()
        return sol.value(self.U[0, 0]), ok, stats.get('t_wall_total', np.nan), stats.get('iter_count')
