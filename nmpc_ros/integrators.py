"""Fixed-step integrators on CasADi expressions, with a running-cost quadrature alongside the state.

Each takes ``rhs(x, u) -> (x', q')`` (state derivative and integrand), a state x (nx,), a control u held
constant, a step length h [s] and a number of sub-steps, and returns (x(h), ∫_0^h q' dt).
"""


def _steps(method, rhs, x, u, h, steps):
    dt = h / steps
    q = 0
    for _ in range(steps):
        dx, dq = method(rhs, x, u, dt)
        x, q = x + dx, q + dq
    return x, q


def _rk4(rhs, x, u, dt):
    k1, l1 = rhs(x, u)
    k2, l2 = rhs(x + dt / 2 * k1, u)
    k3, l3 = rhs(x + dt / 2 * k2, u)
    k4, l4 = rhs(x + dt * k3, u)
    return dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4), dt / 6 * (l1 + 2 * l2 + 2 * l3 + l4)


def _midpoint(rhs, x, u, dt):
    k1, _ = rhs(x, u)
    k2, l2 = rhs(x + dt / 2 * k1, u)
    return dt * k2, dt * l2


def _euler(rhs, x, u, dt):
    k1, l1 = rhs(x, u)
    return dt * k1, dt * l1


def rk4(rhs, x, u, h, steps=1):
    """Classic 4th-order Runge-Kutta."""
    return _steps(_rk4, rhs, x, u, h, steps)


def midpoint(rhs, x, u, h, steps=1):
    """Explicit midpoint rule (2nd order)."""
    return _steps(_midpoint, rhs, x, u, h, steps)


def euler(rhs, x, u, h, steps=1):
    """Explicit Euler (1st order)."""
    return _steps(_euler, rhs, x, u, h, steps)


INTEGRATORS = {'rk4': rk4, 'midpoint': midpoint, 'euler': euler}


def get(name: str):
    """The integrator called ``name``; ValueError names the known ones."""
    if name not in INTEGRATORS:
        raise ValueError(f'unknown integrator {name!r}; known: {", ".join(INTEGRATORS)}')
    return INTEGRATORS[name]
