"""The reduced dynamics α(θ)θ̈ + β(θ)θ̇² + γ(θ) = 0 of a robot with configuration q = (x, θ) and one
input acting through q̈ = a(q, q̇) + b(q) u, on the constraint x = Φ(θ) = Σ c_k (θ - θ_c)^k; its integral
of motion and its periodic orbits. Everything from the CasADi model (Model.f), nothing by hand.

The unactuated combination n(q)·q̈ = n(q)·a with n ⟂ b is free of u; with ẋ = Φ'θ̇, ẍ = Φ'θ̈ + Φ''θ̇² it
reads α θ̈ + β θ̇² + γ = 0: α = n_x Φ' + n_θ, β = n_x Φ'' - c₂, γ = -c₀ where n·a(q, θ̇(Φ', 1)) = c₂θ̇² + c₀
(a mechanical system's a is quadratic in the rates). θ̇² = Y(θ) then solves the linear equation
Y' = -(2β/α) Y - 2γ/α, whence the integral of motion (Shiriaev et al. 2005)
    I(θ, θ̇; θ₀, θ̇₀) = θ̇² - ψ(θ₀, θ) θ̇₀² + ∫_{θ₀}^{θ} ψ(s, θ) 2γ(s)/α(s) ds,  ψ(a, b) = exp(-2∫_a^b β/α).
"""
from dataclasses import dataclass

import casadi as ca
import numpy as np


class Constraint:
    """x = Φ(θ) = Σ_k coefficients[k] (θ - center)^k on ``model`` (states [x, θ, ẋ, θ̇], one input)."""

    def __init__(self, model, coefficients, center: float = np.pi):
        if model.nx != 4 or model.nu != 1:
            raise ValueError(f'a VHC x = Φ(θ) needs two degrees of freedom and one input; {model.name} has '
                             f'{model.nx} states, {model.nu} inputs')
        self.model, self.coefficients, self.center = model, [float(c) for c in coefficients], float(center)
        if not self.coefficients:
            raise ValueError('the constraint needs at least one coefficient')
        th, dth, y, dy, v = (ca.SX.sym(n) for n in ('theta', 'dtheta', 'y', 'dy', 'v'))
        phi = sum(c * (th - center) ** k for k, c in enumerate(self.coefficients))
        d1, d2 = ca.jacobian(phi, th), ca.jacobian(ca.jacobian(phi, th), th)
        self.phi = ca.Function('phi', [th], [phi, d1, d2])

        def accel(q, dq, u):  # q̈ (2,) of the model
            return model.f(ca.vertcat(q, dq), u)[2:]
        q, dq = ca.vertcat(phi + y, th), ca.vertcat(d1 * dth + dy, dth)
        rest = ca.DM.zeros(2)
        a, b = accel(q, dq, 0), accel(q, rest, 1) - accel(q, rest, 0)  # b(q): control-affine mechanics
        n = ca.vertcat(b[1], -b[0])          # n ⟂ b: the unactuated combination
        # on the constraint (y = ẏ = 0): n·a = c₂θ̇² + c₀
        na = ca.substitute(ca.dot(n, a), ca.vertcat(y, dy), ca.DM.zeros(2))
        n0 = ca.substitute(n, ca.vertcat(y, dy), ca.DM.zeros(2))
        c0 = ca.substitute(na, dth, 0)
        c2 = ca.substitute(na, dth, 1) - c0
        alpha, beta, gamma = n0[0] * d1 + n0[1], n0[0] * d2 - c2, -c0
        self.abg = ca.Function('abg', [th], [alpha, beta, gamma])
        # off the constraint: ẍ = Φ'θ̈ + Φ''θ̇² + ÿ with ÿ = v; n·q̈ = n·a fixes θ̈ (the full dynamics)
        ddth = (ca.dot(n, a) - n[0] * (d2 * dth ** 2 + v)) / (n[0] * d1 + n[1])
        self.theta_dd = ca.Function('theta_dd', [th, dth, y, dy, v], [ddth])
        # the input that makes ÿ = v: ÿ = ẍ - Φ'θ̈ - Φ''θ̇² is affine in u
        xs, us = ca.SX.sym('x', 4), ca.SX.sym('u')
        acc = model.f(xs, us)[2:]
        p0, p1, p2 = (ca.substitute(e, th, xs[1]) for e in (phi, d1, d2))
        ydd = acc[0] - p1 * acc[1] - p2 * xs[3] ** 2
        ydd0 = ca.substitute(ydd, us, 0)
        self.errors = ca.Function('errors', [xs], [xs[0] - p0, xs[2] - p1 * xs[3]])
        self.input_for = ca.Function('input_for', [xs, v], [(v - ydd0) / (ca.substitute(ydd, us, 1) - ydd0)])

    def reduced_rhs(self, theta, Y):
        """dY/dθ of Y = θ̇² on the constraint."""
        al, be, ga = (float(v) for v in self.abg(theta))
        return -2.0 * (be * Y + ga) / al


def theta_rate_squared(con: Constraint, theta, Y0):
    """Y = θ̇² at the grid ``theta`` (M,) from Y(theta[0]) = Y0, RK4 in θ on that grid."""
    Y = np.empty(len(theta))
    Y[0] = Y0
    f = con.reduced_rhs
    for i in range(len(theta) - 1):
        h, t, y = theta[i + 1] - theta[i], theta[i], Y[i]
        k1 = f(t, y)
        k2 = f(t + h / 2, y + h / 2 * k1)
        k3 = f(t + h / 2, y + h / 2 * k2)
        k4 = f(t + h, y + h * k3)
        Y[i + 1] = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return Y


def integral_of_motion(con: Constraint, theta, dtheta, theta0, dtheta0, points: int = 2001) -> float:
    """I(θ, θ̇; θ₀, θ̇₀): θ̇² minus the θ̇² the reduced dynamics reaches at θ from (θ₀, θ̇₀) (zero on that
    solution), by RK4 in θ on ``points`` nodes."""
    Y = theta_rate_squared(con, np.linspace(theta0, theta, points), dtheta0 ** 2)
    return float(dtheta ** 2 - Y[-1])


@dataclass
class Orbit:
    """A periodic solution of the reduced dynamics: t (M,) [s] over one period T [s], θ, θ̇ (M,), and the
    turning point (θ₀, θ̇₀ = 0) its integral of motion is taken from."""

    t: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    period: float
    theta0: float


def oscillation(con: Constraint, amplitude: float, samples: int = 400) -> Orbit:
    """The oscillation about the center θ_c from rest at θ_c + amplitude: the reduced dynamics integrated
    in time (RK4, 0.2 ms steps) until it is back at rest on the starting side; ``samples`` points of it.
    Raises ValueError if α vanishes on the way (the constraint is singular there) or the motion is not an
    oscillation about θ_c."""
    if amplitude <= 0:
        raise ValueError('amplitude must be > 0')
    theta0 = con.center + amplitude
    grid = np.linspace(theta0, con.center - amplitude, 4001)
    al = np.array([float(con.abg(t)[0]) for t in grid])
    if np.any(np.sign(al) != np.sign(al[0])) or np.any(np.abs(al) < 1e-9):
        raise ValueError(f'α(θ) vanishes within ±{amplitude} rad of θ_c: the constraint is singular there')
    Y = theta_rate_squared(con, grid, 0.0)
    if np.any(Y[1:-1] <= 0) or abs(Y[-1]) > 1e-6 * max(Y.max(), 1e-12):
        raise ValueError(f'from rest at θ_c + {amplitude} the reduced motion does not swing symmetrically '
                         f'to θ_c - {amplitude} (θ̇² at the far end {Y[-1]:.2e}): no oscillation about θ_c')

    def rhs(s):
        th, w = s
        al_, be, ga = (float(v) for v in con.abg(th))
        return np.array([w, -(be * w * w + ga) / al_])
    h, steps = 2e-4, 200000
    s, ts, traj = np.array([theta0, 0.0]), [0.0], [np.array([theta0, 0.0])]
    for k in range(steps):
        k1 = rhs(s)
        k2 = rhs(s + h / 2 * k1)
        k3 = rhs(s + h / 2 * k2)
        k4 = rhs(s + h * k3)
        s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        traj.append(s)
        ts.append((k + 1) * h)
        if traj[-2][1] > 0 >= s[1]:  # back at rest on the starting side: one period
            break
    traj = np.array(traj)
    # the period: where θ̇ crosses zero from below, interpolated
    w0, w1 = traj[-2, 1], traj[-1, 1]
    period = ts[-2] + h * (-w0) / (w1 - w0)
    t = np.linspace(0.0, period, samples, endpoint=False)
    return Orbit(t, np.interp(t, ts, traj[:, 0]), np.interp(t, ts, traj[:, 1]), float(period), theta0)
