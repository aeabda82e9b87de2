"""Lagrange polynomials on [0, 1]: bases, derivative matrices, quadrature weights, evaluation."""
import numpy as np


def basis(points) -> list:
    """ℓ_j (numpy poly1d) with ℓ_j(points[i]) = δ_ij."""
    points = np.asarray(points, float)
    polys = []
    for j, pj in enumerate(points):
        ell = np.poly1d([1.0])
        for i, pi in enumerate(points):
            if i != j:
                ell *= np.poly1d([1.0, -pi]) / (pj - pi)
        polys.append(ell)
    return polys


def derivatives(points, at) -> np.ndarray:
    """D[j, i] = ℓ_j'(at[i]), shape (len(points), len(at))."""
    return np.array([[ell.deriv()(a) for a in at] for ell in basis(points)])


def weights(points) -> np.ndarray:
    """Interpolatory quadrature weights on [0, 1]: ∫_0^1 ℓ_j dτ, shape (len(points),)."""
    return np.array([ell.integ()(1.0) - ell.integ()(0.0) for ell in basis(points)])


def values(polys, tau) -> np.ndarray:
    """ℓ_j(tau_m) for a basis from ``basis``: shape (len(polys), len(tau))."""
    tau = np.asarray(tau, float)
    return np.array([ell(tau) for ell in polys])
