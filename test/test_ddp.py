"""iLQR and DDP (nmpc_ros/ddp): the Riccati solution of a linear-quadratic problem, the cart-pole swing-up
against Hermite-Simpson, the MuJoCo-derivative variant replayed in the simulator, and refusals."""
import casadi as ca
import numpy as np
import pytest

from cases import planner_for
from nmpc_ros import config, planner
from nmpc_ros.control.lqr import care
from nmpc_ros.ddp import DDPSolver, Options
from nmpc_ros.models import Model
from nmpc_ros.ocp import OCP, quadratic_cost, quadratic_terminal
from sim_node.sim import Simulator

A = np.array([[0.0, 1.0], [-2.0, -0.5]])  # a damped spring, q'' = -2q - 0.5q' + u
B = np.array([[0.0], [1.0]])
Q, R, QF = np.array([3.0, 1.0]), np.array([0.5]), np.array([10.0, 2.0])


def rk4_lq(h):
    """The RK4 step of x' = Ax + Bu over h with u held, and its quadrature of x'Qx + u'Ru, as matrices on
    z = [x; u]: x+ = Ad x + Bd u, cost z'Wz (written out here, independently of the solver's CasADi)."""
    n, m = B.shape
    S, E = np.hstack([np.eye(n), np.zeros((n, m))]), np.hstack([np.zeros((m, n)), np.eye(m)])
    stages, slopes = [S], []
    for c in (0.5, 0.5, 1.0):
        slopes.append(A @ stages[-1] + B @ E)
        stages.append(S + c * h * slopes[-1])
    slopes.append(A @ stages[-1] + B @ E)
    step = S + h / 6 * (slopes[0] + 2 * slopes[1] + 2 * slopes[2] + slopes[3])
    L = [s.T @ np.diag(Q) @ s + E.T @ np.diag(R) @ E for s in stages]
    W = h / 6 * (L[0] + 2 * L[1] + 2 * L[2] + L[3])
    return step[:, :n], step[:, n:], W


def riccati(Ad, Bd, W, Pf, N):
    """Finite-horizon discrete Riccati recursion: gains K_k (u = K_k x) and P_0 (cost x0'P_0 x0)."""
    n = Ad.shape[0]
    P, gains = Pf, []
    for _ in range(N):
        Huu = W[n:, n:] + Bd.T @ P @ Bd
        Hux = W[n:, :n] + Bd.T @ P @ Ad
        K = -np.linalg.solve(Huu, Hux)
        P = W[:n, :n] + Ad.T @ P @ Ad + Hux.T @ K
        gains.append(K)
    return np.array(gains[::-1]), P


@pytest.mark.parametrize('method', ['ilqr', 'ddp'])
def test_linear_quadratic_converges_in_one_iteration_to_the_riccati_solution(method, record_property):
    model = Model('spring', ('q',), ('u',), lambda x, u: ca.mtimes(ca.DM(A), x) + ca.mtimes(ca.DM(B), u),
                  [-np.inf], [np.inf])
    ocp = OCP(model, quadratic_cost(Q, R), quadratic_terminal(QF), nr=3, terminal_constraint=False)
    N, T, x0 = 40, 2.0, np.array([1.0, -0.5])
    traj = DDPSolver(ocp, N, method).solve(x0, T=T)
    assert traj.success, traj.status
    assert traj.iterations == 1
    gains, P0 = riccati(*rk4_lq(T / N), np.diag(QF), N)
    assert np.max(np.abs(traj.raw['gains'] - gains)) < 1e-8
    uncompiled = DDPSolver(ocp, N, method, jit=False).solve(x0, T=T)  # CasADi's own evaluation: the same
    assert np.max(np.abs(uncompiled.raw['gains'] - traj.raw['gains'])) < 1e-12
    assert traj.cost == pytest.approx(x0 @ P0 @ x0, rel=1e-8, abs=1e-10)
    # the core's continuous-time LQR: the discrete gain of a long horizon tends to it as h -> 0
    long = DDPSolver(OCP(model, quadratic_cost(Q, R), nr=3, terminal_constraint=False), 2000, method).solve(x0, T=20.0)
    K_care = -np.diag(1 / R) @ B.T @ care(A, B, np.diag(Q), np.diag(R))
    error = np.max(np.abs(long.raw['gains'][0] - K_care))
    record_property('figure', f'{method} LQ: max |K - K_riccati| = {np.max(np.abs(traj.raw["gains"] - gains)):.2e}, '
                    f'cost {traj.cost:.10f} vs x0\'P0x0 {x0 @ P0 @ x0:.10f}; |K_0 - K_care| (h = 0.01 s) = {error:.2e}')
    assert error < 0.05 * np.max(np.abs(K_care))


@pytest.fixture(scope='module')
def hermite_simpson():
    return planner_for('cartpole').plan(method='hermite_simpson')


@pytest.mark.parametrize('method', ['ilqr', 'ddp'])
def test_cartpole_swing_up_matches_hermite_simpson(method, hermite_simpson, record_property):
    plan = planner_for('cartpole').plan(method=method, dense_samples=201)
    tr, hs = plan.trajectory, hermite_simpson.trajectory
    assert plan.success, plan.message
    assert len(tr.t) == len(hs.t) == 51
    assert np.max(np.abs(tr.x[-1] - [1.0, np.pi, 0.0, 0.0])) < 1e-4
    assert np.max(np.abs(tr.u)) <= 20 + 1e-9
    assert tr.cost == pytest.approx(hs.cost, rel=0.01)
    t, x, u = plan.dense
    assert x.shape == (201, 4) and np.allclose(x[-1], tr.x[-1], atol=1e-9)  # the RK4 rollout through the knots
    record_property('figure', f'cart-pole swing-up N = 50: {method} cost {tr.cost:.4f} ({tr.iterations} iterations, '
                    f'{tr.solve_time * 1e3:.0f} ms), hermite_simpson {hs.cost:.4f} ({hs.solve_time * 1e3:.0f} ms)')


def replay(mjcf, plan):
    """The plan's controls held knot by knot in the simulator core; the final state (nx,)."""
    sim = Simulator(mjcf)
    tr = plan.trajectory
    steps = int(round((tr.t[1] - tr.t[0]) / sim.timestep))
    for u in tr.u[:-1]:
        sim.set_command(u)
        sim.step(steps)
    s = sim.state()
    return np.concatenate([s.position, s.velocity])


@pytest.mark.slow   # `make test-slow` (CI runs it)
def test_mujoco_derivatives_plan_the_swing_up_the_simulator_follows(record_property):
    """The slow test of this file: ~10 s on a quiet machine (~200 iLQR iterations of 2000 mjd_transitionFD calls)."""
    casadi = planner_for('cartpole').plan(method='ddp')
    mujoco_plan = planner_for('cartpole', ddp_derivatives='mujoco').plan(method='ilqr')
    assert mujoco_plan.success, mujoco_plan.message
    mjcf = config.resolve(planner.configured('cartpole')['mjcf'])
    drift = abs(replay(mjcf, mujoco_plan)[1] - np.pi)
    drift_casadi = abs(replay(mjcf, casadi)[1] - np.pi)
    cost, cost_casadi = mujoco_plan.trajectory.cost, casadi.trajectory.cost
    record_property('figure', f'swing-up replayed open loop in MuJoCo: |theta(2 s) - pi| = {drift:.2e} rad (mujoco '
                    f'derivatives, ilqr), {drift_casadi:.2e} rad (casadi, ddp); cost {cost:.4f} vs {cost_casadi:.4f} '
                    f'({100 * (cost / cost_casadi - 1):+.3f} %), {mujoco_plan.trajectory.iterations} iterations, '
                    f'{mujoco_plan.trajectory.solve_time:.1f} s')
    assert drift < 0.1
    assert cost == pytest.approx(cost_casadi, rel=0.02)


def test_no_convergence_is_a_clear_failure():
    pl = planner_for('cartpole')
    ocp = pl.solver_for('ddp', 50, False).transcription.ocp
    traj = DDPSolver(ocp, 50, 'ddp', options=Options(max_iterations=3)).solve(
        pl.start, T=2.0, goal_lb=pl.goal, goal_ub=pl.goal, reference=pl._reference(pl.goal))
    assert not traj.success
    assert 'iteration limit 3 reached' in traj.status and 'goal violation' in traj.status
    assert np.all(np.isfinite(traj.x)) and np.all(np.isfinite(traj.u))
    # the budget runs out in a later outer (augmented Lagrangian) loop: the status names the whole budget
    traj = DDPSolver(ocp, 50, 'ddp', options=Options(max_iterations=20)).solve(
        pl.start, T=2.0, goal_lb=pl.goal, goal_ub=pl.goal, reference=pl._reference(pl.goal))
    assert traj.iterations == 20 and traj.status.startswith('iteration limit 20 reached;'), traj.status


def test_requests_the_methods_cannot_serve_are_refused():
    with pytest.raises(planner.PlanRequestError, match='free final time'):
        planner_for('lander').plan(method='ddp', horizon=0)
    with pytest.raises(planner.PlanRequestError, match='second derivatives'):
        planner_for('cartpole', ddp_derivatives='mujoco').plan(method='ddp')
    with pytest.raises(planner.PlanRequestError, match='unknown'):
        planner_for('cartpole').plan(method='ddq')
