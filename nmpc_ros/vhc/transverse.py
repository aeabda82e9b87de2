"""Orbital stabilization of an orbit of the reduced dynamics (reduced.py) by a transverse LQR.

Transverse coordinates z = (I, y, ẏ): the integral of motion I = θ̇² - Y*(θ) (Y*: the orbit's θ̇² as a
function of θ, so I = 0 on the orbit's level set), the constraint error y = x - Φ(θ) and its rate. With
the input chosen so that ÿ = v (partial feedback linearization, Constraint.input_for), the unactuated
equation gives θ̈(θ, θ̇, y, ẏ, v) and İ = 2θ̇ (θ̈ + (βY* + γ)/α). Linearized along the orbit θ*(t):
    ż = A(t) z + B(t) v,  A = [[-2θ̇β/α, 2θ̇ ∂θ̈/∂y, 2θ̇ ∂θ̈/∂ẏ], [0, 0, 1], [0, 0, 0]],  B = [2θ̇ ∂θ̈/∂v, 0, 1],
periodic with the orbit's period T. The periodic Riccati equation -Ṗ = AᵀP + PA + Q - PBR⁻¹BᵀP is
integrated backwards over whole periods until P(0) repeats; v = -R⁻¹BᵀP(τ) z with τ the phase of the
orbit point nearest to the state.
"""
import casadi as ca
import numpy as np

from .reduced import Constraint, Orbit, theta_rate_squared


class TransverseLQR:
    """The controller u(x) for ``orbit`` of ``con``; Q (3,), R (scalar) weigh (I, y, ẏ) and v."""

    def __init__(self, con: Constraint, orbit: Orbit, amplitude: float, Q=(10.0, 10.0, 1.0), R: float = 0.1,
                 periods: int = 30, tol: float = 1e-8):
        Q = np.asarray(Q, float)
        if Q.shape != (3,) or np.any(Q < 0) or not R > 0:
            raise ValueError(f'the transverse LQR needs Q: 3 weights >= 0 (I, y, ẏ) and R > 0; got {Q.tolist()}, {R}')
        self.con, self.orbit, self.R = con, orbit, float(R)
        # Y*(θ) on a grid through the orbit and a margin beyond its turning points
        margin = 0.5
        up = np.linspace(orbit.theta0, orbit.theta0 + margin, 400)
        down = np.linspace(orbit.theta0, con.center - amplitude - margin, 4000)
        self.grid = np.concatenate([down[::-1], up[1:]])
        self.Ystar = np.concatenate([theta_rate_squared(con, down, 0.0)[::-1], theta_rate_squared(con, up, 0.0)[1:]])
        th, dth, y, dy, v = (ca.SX.sym(n) for n in ('th', 'dth', 'y', 'dy', 'v'))
        dd = con.theta_dd(th, dth, y, dy, v)
        jac = ca.Function('transverse_jacobian', [th, dth], [ca.substitute(ca.jacobian(dd, ca.vertcat(y, dy, v)),
                                                          ca.vertcat(y, dy, v), ca.DM.zeros(3))])
        M = len(orbit.t)
        self.A, self.B = np.zeros((M, 3, 3)), np.zeros((M, 3, 1))
        for i, (a, w) in enumerate(zip(orbit.theta, orbit.dtheta)):
            al, be, _ = (float(c) for c in con.abg(a))
            g = np.array(jac(a, w)).ravel()
            self.A[i] = [[-2 * w * be / al, 2 * w * g[0], 2 * w * g[1]], [0, 0, 1], [0, 0, 0]]
            self.B[i] = [[2 * w * g[2]], [0], [1]]
        self.P = self._periodic_riccati(np.diag(Q), periods, tol)
        self.K = np.array([(B.T @ P) / self.R for B, P in zip(self.B, self.P)])  # (M, 1, 3)

    def _periodic_riccati(self, Q, periods, tol):
        """P(t_i) (M, 3, 3) of the periodic solution, by backward RK4 sweeps over the sampled period."""
        h = self.orbit.period / len(self.orbit.t)
        Rinv = 1.0 / self.R

        def rhs(P, A, B):  # dP/d(-t)
            return A.T @ P + P @ A + Q - Rinv * P @ B @ B.T @ P
        M, P = len(self.orbit.t), Q.copy()
        out = np.zeros((M, 3, 3))
        for _ in range(periods):
            start = P.copy()
            for i in range(M, 0, -1):  # from t_i back to t_{i-1} (index M is the period's end = index 0)
                A1, B1 = self.A[i % M], self.B[i % M]
                A0, B0 = self.A[i - 1], self.B[i - 1]
                Am, Bm = (A0 + A1) / 2, (B0 + B1) / 2
                k1 = rhs(P, A1, B1)
                k2 = rhs(P + h / 2 * k1, Am, Bm)
                k3 = rhs(P + h / 2 * k2, Am, Bm)
                k4 = rhs(P + h * k3, A0, B0)
                P = P + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
                out[i - 1] = P
            if np.max(np.abs(P - start)) <= tol * max(1.0, np.max(np.abs(P))):
                return out
        raise ValueError(f'the periodic Riccati equation did not converge in {periods} periods')

    def coordinates(self, x) -> np.ndarray:
        """z = (I, y, ẏ) of the state x (4,)."""
        y, dy = (float(e) for e in self.con.errors(x))
        return np.array([x[3] ** 2 - np.interp(x[1], self.grid, self.Ystar), y, dy])

    def phase(self, x) -> int:
        """Index of the orbit sample nearest to (θ, θ̇) (θ̇ scaled by the period's frequency)."""
        w = 2 * np.pi / self.orbit.period
        return int(np.argmin((self.orbit.theta - x[1]) ** 2 + ((self.orbit.dtheta - x[3]) / w) ** 2))

    def control(self, x, u_lb: float, u_ub: float) -> float:
        """The input [model units] at state x (4,), within [u_lb, u_ub]."""
        v = -float((self.K[self.phase(x)] @ self.coordinates(x))[0])
        u = float(self.con.input_for(x, v))
        return float(np.clip(u, u_lb, u_ub)) if np.isfinite(u) else 0.0
