"""The controllers in the core (no ROS), closed around the MuJoCo simulator core: LQR against an
analytic Riccati solution, NMPC swing-up, TVLQR and NMPC tracking on a mismatched plant (where the
open-loop plan fails), and the supervisor's safety rules."""
import warnings

import numpy as np
import pytest

from cases import planner_for, sim_loop
from nmpc_ros import config, problems
from nmpc_ros.control.lqr import care
from nmpc_ros.control.reference import AngleTracker
from nmpc_ros.control.supervisor import ControlLoop, Window
from nmpc_ros.control import settings
from nmpc_ros.solvers import OCPSolver


def nmpc_params(**overrides) -> dict:
    return settings.configured('cartpole', **overrides)


def closed_loop(loop, seconds, pole_mass_scale=1.0, plan_from=None, push=None, allow_errors=False):
    """Run ``loop`` on the MuJoCo cart-pole (cases.sim_loop); push: (time [s], force x on the cart [N])."""
    return sim_loop('cartpole', loop, seconds, {'pole': pole_mass_scale}, plan_from,
                    push and (push[0], 'cart', [push[1], 0, 0]), allow_errors)


def upright_error(theta):
    """|theta - pi| wrapped to [0, pi]: upright is upright whichever way the pole went round."""
    return np.abs((np.asarray(theta) - np.pi + np.pi) % (2 * np.pi) - np.pi)


def upright_after(t, x, tol=0.05):
    """First time after which |theta - pi| < tol (wrapped) for good (None if never)."""
    bad = np.flatnonzero(upright_error(x[:, 1]) >= tol)
    return None if bad.size and bad[-1] == len(t) - 1 else (t[bad[-1] + 1] if bad.size else t[0])


def test_care_matches_the_analytic_double_integrator_solution():
    A, B = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])
    P = care(A, B, np.eye(2), np.eye(1))
    assert np.allclose(P, [[np.sqrt(3), 1], [1, np.sqrt(3)]], atol=1e-12)
    K = B.T @ P  # R = 1
    assert np.all(np.linalg.eigvals(A - B @ K).real < 0)


def test_care_refuses_an_unstabilizable_pair():
    with pytest.raises(ValueError, match='stabiliz'):
        care(np.eye(2), np.zeros((2, 1)), np.eye(2), np.eye(1))


@pytest.fixture(scope='module')
def plan():
    tr = planner_for('cartpole').plan(method='hermite_simpson', knots=50).trajectory
    return tr.dense(201)


@pytest.mark.parametrize('solver', ['fatrop', 'ipopt', 'rti', 'rti_split', 'ilqr'])
def test_nmpc_swings_up_and_balances(solver):
    p = nmpc_params(solver=solver)
    loop = ControlLoop(problems.model_of(p), p)
    t, x, u = closed_loop(loop, 8.0)
    settled = upright_after(t, x)
    print(f'\n{solver}: upright (|theta - pi| < 0.05) from {settled} s, max |u| {np.abs(u).max():.2f} N')
    assert settled is not None and settled < 5.0 and t[-1] - settled >= 3.0
    assert np.all(np.abs(u) <= 20.0) and np.all(np.isfinite(u))


@pytest.mark.parametrize('mode, succeeds', [('open_loop', False), ('tvlqr', True), ('track', True)])
def test_mismatched_plant_needs_feedback(plan, mode, succeeds):
    """The sim's pole 20 % heavier than the model: replaying the plan fails, TVLQR and NMPC tracking hold."""
    p = nmpc_params(mode=mode)
    t, x, u = closed_loop(ControlLoop(problems.model_of(p), p), 7.0, pole_mass_scale=1.2, plan_from=plan)
    settled = upright_after(t, x)
    print(f'\n{mode} on a 1.2x pole: upright from {settled}, final |theta - pi| {upright_error(x[-1, 1]):.3f}')
    if succeeds:
        assert settled is not None and settled < 5.0 and t[-1] - settled >= 2.0
        assert np.all(np.abs(u) <= 20.0)
    else:
        assert settled is None


def test_nmpc_rejects_a_push_while_balancing():
    p = nmpc_params()
    t, x, u = closed_loop(ControlLoop(problems.model_of(p), p), 10.0, push=(5.0, 15.0))
    after = t > 5.0
    assert np.max(upright_error(x[after, 1])) > 0.05  # the push did tip the pole
    assert upright_after(t, x) is not None and upright_after(t, x) < 8.0


def safe_loop(**overrides):
    p = nmpc_params(**overrides)
    return ControlLoop(problems.model_of(p), p)


def test_without_a_state_the_command_is_safe_and_an_error_after_the_start_up_grace():
    loop = safe_loop(startup_grace=2.0)
    cmd = loop.step(0.0, None, 0.0, 0.0)
    assert cmd.level == 'WAIT' and 'no valid state' in cmd.message and np.all(cmd.u == 0)
    late = loop.step(2.5, None, 0.0, 2.5)
    assert late.level == 'ERROR' and 'no valid state' in late.message and np.all(late.u == 0)


def test_a_stale_state_gives_the_safe_command():
    cmd = safe_loop().step(1.0, np.zeros(4), 0.5, 1.5)
    assert cmd.level == 'ERROR' and 'stale state' in cmd.message and np.all(cmd.u == 0)


def test_plan_modes_wait_for_a_plan():
    loop = safe_loop(mode='track', startup_grace=1.0)
    assert loop.step(0.0, np.zeros(4), 0.0, 0.0).level == 'WAIT'
    cmd = loop.step(1.5, np.zeros(4), 0.0, 1.5)
    assert cmd.level == 'ERROR' and 'waiting for a plan' in cmd.message


def test_a_failed_solve_falls_back_to_the_previous_solution_then_to_safe_and_restarts_cold():
    loop = safe_loop(solver='fatrop')   # (replaced below by one limited to an iteration)
    good = loop.step(0.0, np.zeros(4), 0.0, 0.0)
    assert good.level == 'OK'
    solver = loop.nmpc.solver
    # From now on the solver may take a single iteration: from a far-off state it cannot converge.
    loop.nmpc.solver = OCPSolver(solver.transcription, 'fatrop', {'fatrop': {'max_iter': 1}})
    far = np.array([1.5, 2.0, 3.0, -5.0])
    first = loop.step(0.05, far, 0.0, 0.05)
    assert first.level == 'WARN' and 'previous solution' in first.message
    assert first.u == pytest.approx(np.clip(good.prediction[2][1], -20, 20))
    late = loop.step(0.05 * 45, far, 0.0, 0.05 * 45)
    assert late.level == 'ERROR' and 'no previous solution' in late.message and np.all(late.u == 0)
    assert loop.nmpc.previous is None  # the next step starts cold from the state it measures
    loop.nmpc.solver = solver  # a solver that converges again: the very next step commands again
    again = loop.step(0.05 * 46, np.array([0.2, 0.3, 0.0, 0.0]), 0.0, 0.05 * 46)
    assert again.level == 'OK' and np.any(again.u != 0)


@pytest.mark.parametrize('solver', ['fatrop', 'rti_split'])
def test_a_40_newton_push_never_makes_the_controller_give_up(solver):
    """Issue 7.3: after a 40 N push the controller keeps commanding (cold restarts after failed solves)
    and swings the pole back up, the cart staying near the track (no end stops are relied on). rti_split:
    condensing around the spinning pole's warm start overflows, and the step prepares from the cold guess
    (it held the warm start's -20 N instead, and the cart hit the end stop at 2.27 m)."""
    p = nmpc_params(solver=solver)
    loop = ControlLoop(problems.model_of(p), p)
    t, x, u = closed_loop(loop, 16.0, push=(8.0, 40.0), allow_errors=True)
    assert upright_after(t, x) is not None and upright_after(t, x) < 14.0
    assert np.max(np.abs(x[:, 0])) < 2.15 and abs(x[-1, 0]) < 0.05  # never at the end stops (2.2 m)
    assert np.all(np.abs(u) <= 20.0) and np.all(np.isfinite(u))


def test_after_the_plan_ends_tvlqr_and_replay_hold_the_goal(plan):
    """Issue 7.2: the plan ends with u != 0 (where its optimizer left it); after its end TVLQR is the
    goal's LQR around the equilibrium control (0 for the upright cart-pole) and replay holds that control."""
    t, x, u = plan
    assert abs(u[-1, 0]) > 0.5
    loop = safe_loop(mode='tvlqr')
    tt, xx, uu = closed_loop(loop, 8.0, plan_from=plan)
    assert np.linalg.norm(xx[-1] - [1.0, np.pi, 0.0, 0.0]) < 0.01, xx[-1]
    replay = safe_loop(mode='open_loop')
    replay.set_plan(t, x, u, start=0.0)
    assert replay.step(t[-1] + 1.0, x[-1], 0.0, t[-1] + 1.0).u == pytest.approx([0.0], abs=1e-9)


def test_weights_change_without_rebuilding_the_solver():
    loop = safe_loop()
    solver = loop.nmpc.solver.solver
    x = np.array([0.3, np.pi - 0.2, 0.0, 0.0])
    base = loop.step(0.0, x, 0.0, 0.0).u
    loop.set_weights('R', [10.0])  # a hundred times dearer control: a gentler command
    loop.nmpc.reset()
    gentle = loop.step(0.02, x, 0.0, 0.02).u
    assert loop.nmpc.solver.solver is solver and abs(gentle[0]) < 0.5 * abs(base[0])
    with pytest.raises(ValueError, match='>= 0'):
        loop.set_weights('Q', [-1.0, 0, 0, 0])
    with pytest.raises(ValueError, match='needs 4 values'):
        loop.set_weights('Q', [1.0])
    loop.set_weights('R', [])   # [] = zeros, as at start-up
    assert loop.nmpc.ocp.weights.get('R').tolist() == [0.0]
    with pytest.raises(ValueError, match='setpoint mode only'):
        safe_loop(mode='tvlqr').set_setpoint([0, np.pi, 0, 0])


def test_commands_are_clamped_and_never_nan(plan):
    loop = safe_loop(mode='open_loop')
    t, x, u = plan
    loop.set_plan(t, x, 100 * u, start=0.0)  # a plan far beyond the force limit
    assert np.all(np.abs(loop.step(0.5, x[50], 0.0, 0.5).u) <= 20.0)
    with pytest.raises(ValueError, match='finite'):
        loop.set_plan(t, x, np.full_like(u, np.nan), start=0.0)


def test_angle_tracker_keeps_angles_continuous_and_recenters_only_far_away():
    track = AngleTracker([1])
    ref = np.array([0.0, np.pi, 0.0, 0.0])
    # swinging about hanging-down: no jump between 0 and 2 pi (wrapping near pi would jump)
    seen = [track(np.array([0.0, a, 0.0, 0.0]), ref)[1] for a in (0.1, -0.1, 0.2, -0.3)]
    assert seen == pytest.approx([0.1, -0.1, 0.2, -0.3])
    # a wrapping encoder (angles in (-pi, pi]) still reads continuously
    assert track(np.array([0.0, -0.3 + 2 * np.pi, 0.0, 0.0]), ref)[1] == pytest.approx(-0.3)
    # after a full extra turn the pole is upright again: recentred near the reference
    fresh = AngleTracker([1])
    assert fresh(np.array([0.0, 3 * np.pi, 0.0, 0.0]), ref)[1] == pytest.approx(np.pi)


def test_an_implausible_state_gets_the_safe_command_without_a_solve():
    cmd = safe_loop().step(0.0, np.array([0.0, 0.0, 1e10, 0.0]), 0.0, 0.0)
    assert cmd.level == 'ERROR' and 'implausible state' in cmd.message and np.all(cmd.u == 0)


def test_configured_control_limits_hold_in_every_mode(plan):
    t, x, u = plan
    for mode in ('open_loop', 'tvlqr'):
        loop = safe_loop(mode=mode, control_lower=[-5.0], control_upper=[5.0])
        loop.set_plan(t, x, u, start=0.0)
        assert np.abs(loop.step(0.3, x[30] + 0.5, 0.0, 0.3).u[0]) <= 5.0


def test_parameters_that_do_not_fit_the_model_are_refused():
    with pytest.raises(config.ParameterError, match='safe_command: needs 1 values'):
        safe_loop(safe_command=[0.0, 0.0])
    with pytest.raises(config.ParameterError, match='tvlqr mode needs tvlqr_Q'):
        safe_loop(mode='tvlqr', tvlqr_Q=[])


def test_diagnostics_figures_state_their_unit_in_the_key():
    """Issue 7.12: one unit per figure, named in its key (ms for times, Hz for rates)."""
    loop = safe_loop()
    for k in range(3):
        loop.step(0.02 * k, np.zeros(4), 0.0, 0.02 * k)
    report = loop.report()
    assert {'solve_times_ms', 'solve_time_median_ms', 'solve_time_max_ms', 'rate_hz'} <= set(report)
    assert 0 < report['solve_time_median_ms'] < 1000 and report['rate_hz'] == pytest.approx(50.0)


def test_the_soft_track_bound_holds_in_a_swing_up_beside_it():
    """Issue 7.4: a swing-up from x = 1.8 m (the bound is |x| <= 2 m; the end stops at 2.2 m) keeps the
    cart within 1 cm of the bound, though its unconstrained swing would run the cart past it."""
    p = nmpc_params(setpoint=[1.8, np.pi, 0.0, 0.0])
    loop = ControlLoop(problems.model_of(p), p)
    from sim_node.sim import Simulator
    sim = Simulator(config.resolve(p['mjcf']), initial_qpos=[1.8, 0.0], command_timeout=1.0)
    steps, xs = int(round(loop.period / sim.timestep)), []
    for _ in range(int(round(7.0 / loop.period))):
        s = sim.state()
        x = np.concatenate([s.position, s.velocity])
        sim.set_command(loop.step(s.t, x, 0.0, s.t).u)
        sim.step(steps)
        xs.append(x)
    xs = np.array(xs)
    assert xs[:, 0].max() < 2.01 and upright_error(xs[-1, 1]) < 0.05


def test_an_iteration_limit_changes_while_running_without_a_compile():
    """Issue 8.4: the JIT solver is rebuilt in the background with the new limit (its objects come from
    ccache: seconds, no compile) and used from the next step once ready; other options are refused."""
    import threading
    loop = safe_loop(solver='fatrop')
    x = np.array([0.0, 0.4, 0.0, 0.0])
    assert loop.step(0.0, x, 0.0, 0.0).iterations > 3
    ready, outcome = threading.Event(), []
    loop.set_iteration_limit('fatrop.max_iter', 3, lambda error: (outcome.append(error), ready.set()))
    assert ready.wait(300.0) and outcome == [None]
    loop.nmpc.reset()
    assert loop.step(0.02, x, 0.0, 0.02).iterations <= 4
    with pytest.raises(ValueError, match='not an iteration limit'):
        loop.set_iteration_limit('fatrop.tol', 1)
    with pytest.raises(ValueError, match='>= 1'):
        loop.set_iteration_limit('fatrop.max_iter', 0)


def test_a_window_whose_steps_share_one_clock_time_reports_rate_zero_without_a_warning():
    """Steps at one controller-clock time (a paused simulation clock): rate 0, not inf and a numpy warning."""
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        assert Window(step_times=[3.0, 3.0, 3.0]).summary()['rate_hz'] == 0.0
        assert Window(step_times=[3.0]).summary()['rate_hz'] == 0.0
        assert Window(step_times=[0.0, 0.02, 0.04]).summary()['rate_hz'] == pytest.approx(50.0)
