"""Linearization (CasADi) and the continuous-time algebraic Riccati equation (numpy)."""
import casadi as ca
import numpy as np


def jacobians(model):
    """A CasADi Function (x, u) -> (A = ∂f/∂x (nx, nx), B = ∂f/∂u (nx, nu))."""
    x, u = ca.SX.sym('x', model.nx), ca.SX.sym('u', model.nu)
    f = model.f(x, u)
    return ca.Function('AB', [x, u], [ca.jacobian(f, x), ca.jacobian(f, u)])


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

