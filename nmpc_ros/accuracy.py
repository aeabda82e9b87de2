"""How well a trajectory satisfies the dynamics between its knots: integrate x' = f(x, u(t)) finely under
the trajectory's own interpolated control and compare with its interpolated state."""
import casadi as ca
import numpy as np


def dynamics_error(traj, model, dt: float = 1e-4) -> float:
    """max_t ||x_fine(t) - x_traj(t)||_inf [state units], x_fine from RK4 steps of ``dt`` [s] starting at
    traj.x[0], with u(t) sampled at each step's start, midpoint and end."""
    n = max(1, int(round(traj.T / dt)))
    h = traj.T / n
    t = np.linspace(0.0, traj.T, n + 1)
    x_traj, u = traj.sample(t)
    _, u_mid = traj.sample(t[:-1] + h / 2)
    x, u0, um, u1 = (ca.SX.sym(s, k) for s, k in (('x', model.nx), ('u0', model.nu), ('um', model.nu),
                                                   ('u1', model.nu)))
    k1 = model.f(x, u0)
    k2 = model.f(x + h / 2 * k1, um)
    k3 = model.f(x + h / 2 * k2, um)
    k4 = model.f(x + h * k3, u1)
    step = ca.Function('rk4_step', [x, u0, um, u1], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    x_fine = np.array(step.mapaccum(n)(traj.x[0], u[:-1].T, u_mid.T, u[1:].T)).T
    return float(np.max(np.abs(x_fine - x_traj[1:])))
