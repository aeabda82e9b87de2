"""Linearization (CasADi) and the continuous-time algebraic Riccati equation (numpy)."""
import casadi as ca
import numpy as np


def jacobians(model):
    """A CasADi Function (x, u) -> (A = ∂f/∂x (nx, nx), B = ∂f/∂u (nx, nu))."""
    x, u = ca.SX.sym('x', model.nx), ca.SX.sym('u', model.nu)
    f = model.f(x, u)
    return ca.Function('AB', [x, u], [ca.jacobian(f, x), ca.jacobian(f, u)])


def equilibrium_control(model, x, u_guess, u_lb=None, u_ub=None, iterations: int = 20) -> np.ndarray:
    """The control u (nu,) that best holds state x (nx,) still: min |f(x, u)|² by Gauss-Newton from
    u_guess, within [u_lb, u_ub]. (The cart-pole upright: 0; a hovering quadrotor: half its weight per
    rotor.) Where x is no equilibrium for any u, the least-squares u."""
    AB = jacobians(model)
    u = np.asarray(u_guess, float).copy()
    lo = model.u_min if u_lb is None else u_lb
    hi = model.u_max if u_ub is None else u_ub
    for _ in range(iterations):
        B = np.array(AB(x, u)[1])
        step = np.linalg.lstsq(B, -model.xdot(x, u), rcond=None)[0]
        u = np.clip(u + step, lo, hi)
        if np.linalg.norm(step) < 1e-12:
            break
    return u


def care(A, B, Q, R) -> np.ndarray:
    """The stabilizing solution P of A'P + PA - P B R⁻¹ B' P + Q = 0, from the stable invariant subspace
    of the Hamiltonian matrix. Raises ValueError if (A, B) cannot be stabilized."""
    n = A.shape[0]
    Rinv = np.linalg.inv(R)
    H = np.block([[A, -B @ Rinv @ B.T], [-Q, -A.T]])
    w, V = np.linalg.eig(H)
    stable = V[:, w.real < 0]
    if stable.shape[1] != n or np.linalg.cond(stable[:n]) > 1e12:
        raise ValueError('no stabilizing Riccati solution (is the linearization stabilizable?)')
    P = np.real(stable[n:] @ np.linalg.inv(stable[:n]))
    P = (P + P.T) / 2
    if np.any(np.linalg.eigvals(A - B @ Rinv @ B.T @ P).real >= 0):
        raise ValueError('no stabilizing Riccati solution (is the linearization stabilizable?)')
    return P

