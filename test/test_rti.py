"""The real-time iteration split into preparation and feedback (nmpc_ros/control/rti.py): its box QP against
OSQP, its step against the sqpmethod RTI step from the same warm start, the prepared step against the one
prepared on the state's path, and the problems it refuses. (Its closed-loop swing-up: test_control.py.)"""
import math
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from nmpc_ros import problems
from nmpc_ros.control import settings
from nmpc_ros.control.nmpc import NMPC, RTI_OPTIONS
from nmpc_ros.control.rti import box_qp
from nmpc_ros.solvers import OCPSolver, merge


def controller(**overrides) -> NMPC:
    p = settings.configured('cartpole', solver='rti_split', **overrides)
    return NMPC(problems.model_of(p), p, p['horizon_steps'], p['dt'], p['method'])


def balance(ctrl: NMPC, steps: int):
    """``steps`` steps of 0.05 s from a tilt of 0.3 rad, each next state the one the last step predicted;
    (the next state, x_ref, u_ref)."""
    x = np.array([0.0, math.pi - 0.3, 0.0, 0.0])
    x_ref, u_ref = np.tile([0.0, math.pi, 0.0, 0.0], (ctrl.N + 1, 1)), np.zeros((ctrl.N + 1, 1))
    for k in range(steps):
        assert ctrl.step(x, x_ref, u_ref, 0.05 * k).success
        x = ctrl.finish().x[1]
    return x, x_ref, u_ref


def test_the_box_qp_finds_the_solution_osqp_finds():
    rng = np.random.default_rng(1)
    n = 25
    qp = ca.conic('osqp', 'osqp', {'h': ca.Sparsity.dense(n, n), 'a': ca.Sparsity(0, n)},
                  {'osqp': {'verbose': False, 'eps_abs': 1e-11, 'eps_rel': 1e-11, 'max_iter': 100000}})
    actives = 0
    for _ in range(30):
        A = rng.normal(size=(n, n))
        H, c = A @ A.T + 0.1 * np.eye(n), 5 * rng.normal(size=n)
        lo, hi = -np.ones(n), np.ones(n)
        lo[0], hi[1] = -np.inf, np.inf
        x, status, _ = box_qp(H, c, lo, hi)
        expected = np.array(qp(h=H, g=c, lbx=lo, ubx=hi)['x']).ravel()
        assert x == pytest.approx(expected, abs=1e-7)
        factored, _, _ = box_qp(H, c, lo, hi, factor=np.linalg.cholesky(H))  # all free first: by the factor
        assert factored == pytest.approx(expected, abs=1e-7)
        again, _, iterations = box_qp(H, c, lo, hi, status)  # warm: the right active set at once
        assert iterations == 1 and again == pytest.approx(x, abs=1e-12)
        actives += int(np.sum(status != 0))
    assert actives > 100  # the bounds were active: not just unconstrained Newton steps


def test_the_feedback_is_the_sqpmethod_rti_step_from_the_same_warm_start():
    """The prepared QP solved for a state that differs from the one assumed in preparation gives the step
    sqpmethod (one SQP iteration, qrqp, a full step: no line search) takes from the same primal-dual start for
    that state."""
    ctrl = controller()
    x, x_ref, u_ref = balance(ctrl, 4)
    t = 4 * 0.05
    ctrl.prepare(t, x_ref, u_ref)
    _, warm, q, _ = ctrl.prepared
    x_new = x + np.array([0.01, -0.02, 0.05, -0.1])  # a disturbance
    r = ctrl.step(x_new, x_ref, u_ref, t)
    assert r.success and r.status == 'RTI feedback' and q.regularized == 0
    assert np.all(np.abs(x_new - q.x0) > 1e-3)  # the state the QP was prepared for is not the one measured
    mine = ctrl.finish()
    tr = ctrl.solver.transcription
    full_step = merge(RTI_OPTIONS, {'max_iter_ls': 0, 'qpsol_options': {'max_iter': 1000}})  # no line search
    sqp = OCPSolver(tr, 'sqpmethod', full_step).solver
    # lam_g as the Hessian's multipliers; the bound multipliers only seed qrqp's active set (from the shifted
    # ones qrqp stopped at a point that is not this QP's solution), so none
    ref = sqp(x0=warm.w, lam_g0=warm.lam_g, p=tr.parameters(x_new, ctrl.N * ctrl.dt,
              np.hstack([x_ref, u_ref])), lbx=tr.lbw, ubx=tr.ubw, lbg=tr.lbg, ubg=tr.ubg)
    assert sqp.stats()['iter_count'] == 1
    w, lam_g = ref['x'].full().ravel(), ref['lam_g'].full().ravel()
    assert r.u == pytest.approx(w[tr._layout['u'][1][0]], abs=2e-5)  # 1e-6 of the ±20 N range
    assert mine.w == pytest.approx(w, abs=1e-4 * max(1.0, np.abs(w).max()))
    assert mine.lam_g == pytest.approx(lam_g, abs=1e-4 * np.abs(lam_g).max())
    assert mine.cost == pytest.approx(float(ref['f']), rel=1e-6)


def test_each_feedback_is_the_box_qps_solution_found_from_no_guess():
    """Through a swing-up from hanging (the force at its bounds for a part of it), prepared as the loop does,
    each feedback (the prepared unconstrained minimum when no bound is active, else the pivoting from the last
    active set moved with the horizon) is the solution box_qp finds from no guess."""
    ctrl = controller()
    x = np.zeros(4)
    x_ref, u_ref = np.tile([0.0, math.pi, 0.0, 0.0], (ctrl.N + 1, 1)), np.zeros((ctrl.N + 1, 1))
    active = 0
    for k in range(30):
        if k:
            ctrl.prepare(0.05 * k, x_ref, u_ref)
        r = ctrl.step(x, x_ref, u_ref, 0.05 * k)
        assert r.success and (k == 0 or "state's path" not in r.status), r.status   # (prepared beforehand)
        q, x0, dU, _ = ctrl.pending
        expected, status, _ = box_qp(q.Hc, q.c + q.C @ (x0 - q.x0), q.lo, q.hi)
        assert dU == pytest.approx(expected, abs=1e-9 * (1 + np.abs(expected).max()))
        active += bool(status.any())
        x = ctrl.finish().x[1]   # the next state: the one this step predicts
    assert 3 <= active < 30   # both kinds of step were checked


def test_a_step_prepared_beforehand_equals_one_prepared_on_the_states_path():
    ahead, late = controller(), controller()
    for ctrl in (ahead, late):
        x, x_ref, u_ref = balance(ctrl, 3)
    ahead.prepare(0.15, x_ref, u_ref)
    a, b = ahead.step(x, x_ref, u_ref, 0.15), late.step(x, x_ref, u_ref, 0.15)
    assert a.status == 'RTI feedback' and b.status == "RTI feedback (prepared on the state's path)"
    assert a.u == pytest.approx(b.u, abs=1e-12)
    assert ahead.finish().w == pytest.approx(late.finish().w, abs=1e-12)
    ahead.prepare(0.2, x_ref, u_ref)
    assert ahead.step(x, x_ref, u_ref, 0.21).status == 'RTI feedback'  # a late state: the prepared QP still
    ahead.finish()
    ahead.prepare(0.26, x_ref, u_ref)
    other = x_ref.copy()
    other[:, 0] = 0.5   # another reference than prepared for: prepared again, on the state's path
    assert ahead.step(x, other, u_ref, 0.26).status.endswith("(prepared on the state's path)")


def test_a_qp_the_pivoting_cannot_solve_goes_to_qpoases_and_gets_the_optimum_osqp_finds(capfd):
    """An ill-conditioned condensed Hessian (condition 1e10, as a long horizon of an unstable model gives) on
    which the block principal pivoting cycles: the feedback takes qpOASES's solution; and qpOASES's banner is
    kept off stdout."""
    ctrl = controller()
    assert 'qpOASES' not in capfd.readouterr().out
    x, x_ref, u_ref = balance(ctrl, 2)
    ctrl.prepare(0.1, x_ref, u_ref)
    q = ctrl.prepared[2]
    rng, n = np.random.default_rng(3), q.c.size
    basis, _ = np.linalg.qr(rng.normal(size=(n, n)))
    H = basis @ np.diag(np.logspace(-4, 6, n)) @ basis.T
    H = 0.5 * (H + H.T)
    c = 1e3 * rng.normal(size=n)
    hard = replace(q, Hc=H, L=np.linalg.cholesky(H), c=c, C=np.zeros_like(q.C), k=-np.linalg.solve(H, c),
                   K=np.zeros_like(q.K), lo=-np.ones(n), hi=np.ones(n))
    with pytest.raises(RuntimeError, match='box QP'):
        box_qp(hard.Hc, hard.c, hard.lo, hard.hi, max_iter=100)
    split = ctrl.solver.split
    u, dU = split.feedback(hard, hard.x0)
    osqp = ca.conic('osqp', 'osqp', {'h': ca.Sparsity.dense(n, n), 'a': ca.Sparsity(0, n)},
                    {'osqp': {'verbose': False, 'eps_abs': 1e-12, 'eps_rel': 1e-12, 'max_iter': 200000}})
    expected = np.array(osqp(h=hard.Hc, g=hard.c, lbx=hard.lo, ubx=hard.hi)['x']).ravel()
    assert split.solved_by == 'qpOASES' and dU == pytest.approx(expected, abs=1e-8)
    assert 10 < np.sum(np.abs(dU) > 1 - 1e-9) < n  # bounds active and not: a real active-set problem
    assert u == pytest.approx(q.w[split.u0] + dU[:1])
    split.feedback(q, q.x0)  # the next, well-conditioned QP is the pivoting's again
    assert split.solved_by == 'pivoting'


@pytest.mark.parametrize('robot', ['cartpole', 'quadrotor'])
def test_the_stage_recursions_condense_as_the_dense_products_do(robot):
    """The condensed QP of the stage recursions (rti.condense, on the stages' own derivatives) against the dense
    computation from the whole NLP's exact Hessian and Jacobian (CasADi's, of the transcription's NLP): dX =
    JX^-1 (residual + G Δx0 - JU dU) by a triangular solve (the recovery's state increments too), Hc = T'H T with
    T = [M; I], and its gradient terms; at random points and multipliers (two controls on the quadrotor)."""
    from scipy.linalg import solve_triangular
    p = settings.configured(robot, solver='rti_split', **{'solver_options.rti_split.jit': False})
    ctrl = NMPC(problems.model_of(p), p, p['horizon_steps'], p['dt'], p['method'])
    split, tr = ctrl.solver.split, ctrl.solver.transcription
    nlp, lam = tr.nlp, ca.SX.sym('lam', tr.lbg.size)
    derivatives = ca.Function('d', [nlp['x'], nlp['p'], lam], [ca.jacobian(nlp['g'], nlp['x']), ca.hessian(
        nlp['f'] + ca.dot(lam, nlp['g']), nlp['x'])[0], ca.gradient(nlp['f'], nlp['x'])])
    g = ca.Function('g', [nlp['x'], nlp['p']], [nlp['g']])
    rng = np.random.default_rng(4)
    X, U = split.X, split.U
    for _ in range(3):
        w, lam_g = rng.normal(size=tr.lbw.size), rng.normal(size=tr.lbg.size)
        q = split.prepare(w, lam_g, tr.parameters(rng.normal(size=ctrl.model.nx), ctrl.N * ctrl.dt,
                                                   rng.normal(size=(ctrl.N + 1, ctrl.model.nx + ctrl.model.nu))))
        J, H, grad = (v.full() for v in derivatives(q.w, q.p, lam_g))
        grad = grad.ravel()
        rhs = np.column_stack([tr.lbg - g(q.w, q.p).full().ravel(), split.G, -J[:, U]])
        Z = solve_triangular(J[:, X], rhs, lower=True)
        d, D, M = Z[:, 0], Z[:, 1:1 + split.nx], Z[:, 1 + split.nx:]
        T = np.zeros((w.size, U.size))
        T[X], T[U] = M, np.eye(U.size)
        s = np.zeros(w.size)
        s[X] = d
        scale = 1e-12 * (1 + np.abs(T.T @ H @ T).max())
        assert np.abs(q.d - d).max() < 1e-12 * (1 + np.abs(d).max())
        dx0, dU = rng.normal(size=split.nx), rng.normal(size=U.size)   # the recovery's dX = d + D Δx0 + M dU
        dX = split.expand(q, q.x0 + dx0, dU)[0][X] - q.w[X]
        assert np.abs(dX - (d + D @ dx0 + M @ dU)).max() < 1e-12 * (1 + np.abs(M).max() + np.abs(D).max())
        Hc = q.Hc - q.regularized * np.eye(U.size)   # (random multipliers: often lifted to positive definite)
        assert np.abs(Hc - T.T @ H @ T).max() < scale and np.abs(q.Hc - q.Hc.T).max() == 0
        assert np.abs(q.c - T.T @ (H @ s + grad)).max() < 1e-12 * (1 + np.abs(q.c).max())
        assert np.abs(q.C - (H @ T)[X].T @ D).max() < 1e-12 * (1 + np.abs(q.C).max())


def test_problems_it_cannot_condense_are_refused():
    with pytest.raises(ValueError, match='initial state'):
        controller(method='single_shooting')
    with pytest.raises(ValueError, match='hard state bounds'):
        controller(state_bound_penalty=0.0)


def test_a_horizon_too_long_to_condense_fails_its_steps_with_the_reason_never_a_nan_command():
    # 4 s of an unstable pole: sensitivities beyond double precision
    ctrl = controller(horizon_steps=80)
    x = np.array([0.0, math.pi - 0.3, 0.0, 0.0])
    x_ref, u_ref = np.tile([0.0, math.pi, 0.0, 0.0], (81, 1)), np.zeros((81, 1))
    failed, cold = [], []   # (a step whose warm start does not condense prepares from the cold guess: a WARN)
    for k in range(12):
        r = ctrl.step(x, x_ref, u_ref, 0.05 * k)
        assert r.success == bool(np.all(np.isfinite(r.u)))
        if r.success:
            x = ctrl.finish().x[1]
            if not r.converged:
                cold.append(r.status)
        else:
            failed.append(r.status)
    assert failed + cold and all('condensing overflowed' in s or 'box QP' in s for s in failed), failed
    assert all('from the cold guess: condensing around the warm start overflowed' in s for s in cold), cold
