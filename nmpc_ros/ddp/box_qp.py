"""The box-constrained QP of the backward pass, by projected Newton (Tassa, Mansard, Todorov 2014):

    min_x  ½ x'H x + g'x   s.t.  lo <= x <= hi

written as a CasADi expression (so the whole backward pass is one CasADi function): a fixed number of
Newton steps on the free variables (those the gradient does not hold at a bound), each followed by a
projected Armijo backtracking line search. H restricted to the final free set gives the feedback gain.
"""
import casadi as ca

ARMIJO = 0.1
ITERATIONS = 8        # Newton steps; each one's line search tries step lengths 1, 1/2, ... 1/2**(BACKTRACKS-1)
BACKTRACKS = 8


def _free(x, grad, lo, hi):
    """1 for a variable the gradient does not push against its bound, else 0."""
    return 1 - ca.logic_or(ca.logic_and(x <= lo, grad > 0), ca.logic_and(x >= hi, grad < 0))


def _restricted(H, free):
    """H on the free variables, the identity on the clamped ones."""
    F = ca.diag(free)
    return F @ H @ F + ca.diag(1 - free)


def positive_definite(H):
    """1 if the symmetric H is positive definite (Sylvester: every leading principal minor > 0), else 0."""
    ok = 1
    for n in range(1, H.shape[0] + 1):
        ok = ca.logic_and(ok, ca.det(H[:n, :n]) > 0)
    return ok


def solve(H, g, lo, hi, x0):
    """Symbolic minimizer x of the QP from the start x0 (clipped to the box), the free mask at x, the inverse
    of H on the free variables (identity on the others), and 1 if that restriction is positive definite."""
    value = lambda z: 0.5 * ca.dot(z, H @ z) + ca.dot(g, z)  # noqa: E731
    x = ca.fmin(ca.fmax(x0, lo), hi)
    for _ in range(ITERATIONS):
        grad = g + H @ x
        free = _free(x, grad, lo, hi)
        step = -ca.solve(_restricted(H, free), free * grad)
        chosen, old = x, value(x)
        for j in reversed(range(BACKTRACKS)):
            candidate = ca.fmin(ca.fmax(x + 0.5 ** j * step, lo), hi)
            armijo = value(candidate) - old <= ARMIJO * ca.dot(grad, candidate - x)
            chosen = ca.if_else(armijo, candidate, chosen)
        x = chosen
    free = _free(x, g + H @ x, lo, hi)
    Hf = _restricted(H, free)
    return x, free, ca.inv(Hf), positive_definite(Hf)
