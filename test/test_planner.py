"""The planner core: the shipped problems, every method and solver, warm starts, request validation."""
import re
import threading

import numpy as np
import pytest

from cases import cartpole_planner, planner_for  # noqa: F401 (fixture)
from nmpc_ros import config, planner, solvers, transcription


def test_cartpole_swing_up_hermite_simpson(cartpole_planner):
    plan = cartpole_planner.plan(method='hermite_simpson', knots=50)
    tr = plan.trajectory
    assert plan.success, plan.message
    assert np.allclose(tr.x[0], [0, 0, 0, 0], atol=1e-9)
    assert np.allclose(tr.x[-1], [1, np.pi, 0, 0], atol=1e-6)
    assert np.max(np.abs(tr.u)) <= 20 + 1e-6
    assert np.max(np.abs(tr.x[:, 0])) <= 2 + 1e-6


@pytest.mark.parametrize('method', list(transcription.METHODS))
def test_every_method_swings_the_cartpole_up(cartpole_planner, method):
    plan = cartpole_planner.plan(method=method, knots=25)
    assert plan.success, plan.message
    assert np.allclose(plan.trajectory.x[-1], [1, np.pi, 0, 0], atol=1e-5)
    # the finest solution (HS / Radau, N = 100) costs 58.81; coarse grids land within a few percent
    assert plan.trajectory.cost == pytest.approx(58.81, rel=0.03)


@pytest.mark.parametrize('robot', ['pendulum', 'quadrotor', 'lander'])
def test_shipped_problems_reach_their_goal_within_bounds(robot):
    pl = planner_for(robot)
    plan = pl.plan()
    tr, ocp = plan.trajectory, pl.solver_for(pl.p['method'], pl.p['knots'], pl.p['free_final_time']).transcription.ocp
    assert plan.success, plan.message
    assert np.allclose(tr.x[-1], pl.goal, atol=1e-5)
    assert np.all(tr.u >= ocp.u_lb - 1e-6) and np.all(tr.u <= ocp.u_ub + 1e-6)
    assert np.all(tr.x >= ocp.x_lb - 1e-6) and np.all(tr.x <= ocp.x_ub + 1e-6)


def test_lander_free_final_time_is_within_its_bounds():
    pl = planner_for('lander')
    plan = pl.plan()  # the config asks for a free final time; horizon 0 = the configured choice
    lo, hi = pl.p['time_bounds']
    assert plan.success and lo < plan.trajectory.T < hi
    assert pl.plan(horizon=0.0).trajectory.T == pytest.approx(plan.trajectory.T, rel=1e-9)


def test_an_empty_request_plans_the_configured_problem(cartpole_planner):
    plan = cartpole_planner.plan(horizon=0.0, knots=0, method='', start=[], goal=[])
    assert plan.success and plan.trajectory.T == pytest.approx(2.0) and len(plan.trajectory.t) == 51
    assert cartpole_planner.plan(robot='cartpole', knots=10).success


def test_quadrotor_flips():
    plan = planner_for('quadrotor').plan()
    theta = plan.trajectory.x[:, 2]
    assert plan.success and theta[-1] == pytest.approx(2 * np.pi, abs=1e-6) and np.all(np.diff(theta) > -0.05)


@pytest.mark.parametrize('solver', ['fatrop', 'sqpmethod'])
def test_other_solvers_find_the_ipopt_optimum(cartpole_planner, solver):
    reference = cartpole_planner.plan(method='multiple_shooting', knots=30).trajectory
    plan = planner_for('cartpole', solver=solver).plan(method='multiple_shooting', knots=30)
    assert plan.success, plan.message
    assert plan.trajectory.cost == pytest.approx(reference.cost, rel=1e-5)
    assert np.allclose(plan.trajectory.x, reference.x, atol=1e-4)


def test_warm_start_from_a_previous_solution_needs_fewer_iterations(cartpole_planner):
    solver = cartpole_planner.solver_for('hermite_simpson', 30, False)
    cold = cartpole_planner.plan(method='hermite_simpson', knots=30).trajectory
    warm = solver.solve([0, 0, 0, 0], T=2.0, goal_lb=[1, np.pi, 0, 0], goal_ub=[1, np.pi, 0, 0],
                        reference=np.zeros(5), guess=(cold.t, cold.x, cold.u, cold.T))
    assert warm.success and warm.iterations < cold.iterations
    assert warm.cost == pytest.approx(cold.cost, rel=1e-6)


def test_dense_samples_follow_the_method_interpolation(cartpole_planner):
    plan = cartpole_planner.plan(method='hermite_simpson', knots=20, dense_samples=101)
    t, x, u = plan.dense
    assert t.shape == (101,) and x.shape == (101, 4) and u.shape == (101, 1)
    assert np.allclose(x[[0, -1]], plan.trajectory.x[[0, -1]], atol=1e-9)


@pytest.mark.parametrize('request_, words', [
    (dict(start=[0, 0]), 'start: needs 4 values'),
    (dict(start=[0, np.nan, 0, 0]), 'start: must be finite'),
    (dict(goal=[1, 2, 3]), 'goal: needs 4 values'),
    (dict(goal=[1, np.inf, 0, 0]), 'goal: must be finite or NaN'),
    (dict(horizon=-1.0), 'horizon: must be in'),
    (dict(horizon=float('nan')), 'horizon: must be in'),
    (dict(horizon=1e9), 'horizon: must be in (0, max_horizon = 60.0] s'),
    (dict(free_final_time=True), 'cartpole has no time_bounds'),
    (dict(robot='lander'), 'this planner plans for cartpole, not lander'),
    (dict(method='collocation'), "method: unknown 'collocation'"),
    (dict(knots=1), 'knots: 1 is out of range'),
    (dict(knots=100000), 'out of range'),
    (dict(dense_samples=-1), 'dense_samples'),
])
def test_malformed_requests_are_refused_with_a_reason(cartpole_planner, request_, words):
    with pytest.raises(planner.PlanRequestError, match=re.escape(words)):
        cartpole_planner.plan(**request_)


def test_fatrop_with_a_collocation_method_is_refused():
    with pytest.raises(planner.PlanRequestError, match='fatrop needs'):
        planner_for('cartpole', solver='fatrop').plan(method='trapezoidal', knots=10)


@pytest.mark.parametrize('robot', ['cartpole', 'pendulum', 'acrobot', 'quadrotor'])
def test_fatrop_on_hermite_simpson_finds_the_ipopt_optimum_of_every_fixed_time_plan(robot):
    """fatrop solves the stage-wise form of Hermite-Simpson; ipopt the separated form (the default)."""
    reference = planner_for(robot).plan().trajectory
    plan = planner_for(robot, solver='fatrop').plan()
    assert plan.success, plan.message
    assert plan.trajectory.cost == pytest.approx(reference.cost, rel=1e-6)
    assert np.allclose(plan.trajectory.x, reference.x, atol=1e-4)
    assert np.allclose(plan.trajectory.raw['Xm'], reference.raw['Xm'], atol=1e-4)


def test_fatrop_leaves_a_free_goal_component_free(cartpole_planner):
    """A NaN goal component: that terminal row is unbounded, which fatrop skips (decided per solve)."""
    reference = cartpole_planner.plan(goal=[np.nan, np.pi, 0, 0], knots=30).trajectory
    plan = planner_for('cartpole', solver='fatrop').plan(goal=[np.nan, np.pi, 0, 0], knots=30)
    assert plan.success and plan.trajectory.cost == pytest.approx(reference.cost, rel=1e-6)


def test_fatrop_with_a_free_final_time_is_refused():
    with pytest.raises(planner.PlanRequestError, match='needs a fixed final time'):
        planner_for('lander', solver='fatrop').plan()


def test_a_fatrop_solve_not_answered_within_solve_timeout_is_abandoned():
    pl = planner_for('cartpole', solver='fatrop', solve_timeout=1e-4)  # no child answers that fast
    plan = pl.plan(knots=20)
    assert not plan.success and 'fatrop: no answer within 0.0001 s: solve abandoned' in plan.message
    assert np.all(np.isfinite(plan.trajectory.x)) and np.all(np.isfinite(plan.trajectory.u))
    assert 1e-4 < plan.trajectory.solve_time < 5.0   # the wait it gave up after (it was solve_timeout itself)
    pl.solver_for('hermite_simpson', 20, False).solver.deadline = 30.0  # the next solve: a new child
    assert pl.plan(knots=20).success


def test_goal_components_can_be_left_free(cartpole_planner):
    plan = cartpole_planner.plan(goal=[np.nan, np.pi, 0, 0], knots=30)
    assert plan.success and plan.trajectory.cost < cartpole_planner.plan(knots=30).trajectory.cost


def test_bad_configuration_is_refused_at_start_up():
    values = config.node_values(config.robot_file('cartpole'), 'planner_node')
    with pytest.raises(config.ParameterError, match="unknown parameter 'knotz'"):
        config.validate(planner.SCHEMA, dict(values, knotz=3))
    with pytest.raises(config.ParameterError, match='solver: must be one of'):
        config.validate(planner.SCHEMA, dict(values, solver='snopt'))
    with pytest.raises(config.ParameterError, match='Q: needs 4 values'):
        planner.Planner(config.validate(planner.SCHEMA, dict(values, Q=[1.0])))
    with pytest.raises(config.ParameterError, match='start: needs 4 values'):
        planner.Planner(config.validate(planner.SCHEMA, dict(values, start=[0.0])))
    with pytest.raises(config.ParameterError, match=re.escape('horizon: must be <= max_horizon = 1.5 s, got 2.0')):
        planner.Planner(config.validate(planner.SCHEMA, dict(values, max_horizon=1.5)))
    with pytest.raises(config.ParameterError, match=re.escape('time_bounds: T_max must be <= max_horizon = 5.0 s')):
        planner.Planner(config.validate(planner.SCHEMA, dict(values, max_horizon=5.0, time_bounds=[1.0, 6.0])))


def test_stop_ends_a_running_ipopt_solve_at_its_next_iteration_and_every_later_one():
    """Planner.stop from another thread (planner_node stopping): the running solve ends with success False
    at its next iteration; a later one does not start, also on a solver built after the stop."""
    pl = planner_for('cartpole')
    iterations = []

    def listener(iteration, *_):
        iterations.append(iteration)
        if iteration == 2:
            stopper = threading.Thread(target=pl.stop)
            stopper.start()
            stopper.join()
        return False

    plan = pl.plan(knots=20, listener=listener)
    assert not plan.success and 'User_Requested_Stop' in plan.message and iterations == [0, 1, 2], plan.message
    for knots in (20, 10):   # (10: a solver the stop did not see)
        plan = pl.plan(knots=knots)
        assert not plan.success and plan.message == 'ipopt: the planner was stopped', plan.message


def test_a_stopped_fatrop_plan_reports_the_time_it_ran_not_the_solve_timeout():
    pl = planner_for('cartpole', solver='fatrop')   # (solve_timeout 30 s)
    pl.stop()
    plan = pl.plan(knots=10)
    assert not plan.success and plan.message == 'fatrop: the planner was stopped', plan.message
    assert plan.trajectory.solve_time < 1.0, plan.trajectory.solve_time


def test_a_failed_plan_from_a_start_outside_the_state_bounds_says_so(cartpole_planner):
    """A start beyond the bounds is planned (a plan may lead back inside); when none is found, the answer
    names the bound the start breaks."""
    plan = cartpole_planner.plan(start=[3.0, 0.0, 0.0, 0.0], knots=20)
    assert not plan.success and plan.message.endswith(
        'the start is outside the state bounds (state_lower/state_upper): slider 3 not in [-2, 2]'), plan.message
    assert cartpole_planner.plan(knots=20).message.startswith('hermite_simpson, N = 20: cost')


def test_prepare_loads_a_cached_jit_solver_and_leaves_a_compile_to_the_first_request(tmp_path, monkeypatch, capfd):
    """The start-up build (planner_node's "ready:") solves the defaults once; a JIT fatrop that is not in the
    cache is not compiled there (a compile would compete with what starts beside the planner), one that is
    is loaded."""
    monkeypatch.setenv('NMPC_ROS_CACHE', str(tmp_path))
    jit = {'solver': 'fatrop', 'knots': 10, 'solver_options.fatrop.jit': True,
           'solver_options.fatrop.compiler': 'shell', 'solver_options.fatrop.jit_options.flags': ['-O0']}
    pl = planner_for('pendulum', **jit)
    assert 'not in the cache yet: the first request compiles it' in pl.prepare()
    assert not list(tmp_path.glob('*.so')) and not pl._solvers
    first = pl.plan()   # compiles
    entry, = tmp_path.glob('*.so')
    assert first.success and capfd.readouterr().err.count('[nmpc_ros] compiling') == 1
    stamp = entry.stat().st_mtime_ns
    fresh = planner_for('pendulum', **jit)
    said = fresh.prepare()
    assert entry.stat().st_mtime_ns == stamp and 'compiling' not in capfd.readouterr().err   # loaded
    assert said.startswith(f"{fresh.p['method']}, N = 10 with fatrop: solver built, defaults solved once in"), said
    assert fresh.plan().trajectory.cost == pytest.approx(first.trajectory.cost, rel=1e-9)
    assert 'defaults solved once in' in planner_for('pendulum', knots=10).prepare()   # ipopt: built, solved


def test_a_jit_compiler_the_cache_cannot_take_is_refused_at_start_up_and_per_request(tmp_path, monkeypatch):
    """Issue 13: compiled solvers are cached as shared libraries, which only CasADi's shell compiler writes:
    another compiler plugin is refused with the reason (planner_node's start-up warning, a request's answer)."""
    monkeypatch.setenv('NMPC_ROS_CACHE', str(tmp_path))
    pl = planner_for('pendulum', solver='fatrop', knots=10, **{'solver_options.fatrop.jit': True,
                                                               'solver_options.fatrop.compiler': 'clang'})
    with pytest.raises(ValueError, match="compiler: 'clang': compiled solvers are cached as shared libraries"):
        pl.prepare()
    with pytest.raises(planner.PlanRequestError, match='needs compiler: shell'):
        pl.plan()
    assert not list(tmp_path.glob('*.so'))


def test_the_flatness_refusal_names_the_flat_robots_by_their_config_names():
    with pytest.raises(planner.PlanRequestError, match=r'needs a flat robot \(quadrotor, diffdrive\), not cartpole'):
        planner.Planner(planner.configured('cartpole')).plan(method='flatness')


def test_a_goal_outside_the_hard_state_bounds_is_refused_naming_the_component_a_start_is_not():
    """config/cartpole.yaml bounds the cart to |x| <= 2 m: no plan can end beyond (a NaN goal component stays
    free). x(0) is given, not bounded: a measured state just outside (after a push) is planned from."""
    pl = planner.Planner(planner.configured('cartpole'))
    with pytest.raises(planner.PlanRequestError, match=r'goal: outside the state bounds .*slider 3 not in \[-2, 2\]'):
        pl.plan(goal=[3.0, np.pi, 0.0, 0.0])
    assert pl.plan(goal=[np.nan, np.pi, 0.0, 0.0]).success
    assert pl.plan(start=[2.01, 0.0, -1.0, 0.0]).success   # (moving back in before the first knot)


def test_an_option_fatrop_refuses_at_its_first_solve_is_refused_by_name():
    pl = planner.Planner(planner.configured('cartpole', solver='fatrop', **{'solver_options.fatrop.fatrop.max_itr': 5}))
    with pytest.raises(solvers.SolverOptionError, match=r'^solver_options.fatrop: Fatrop option not supported: max_itr$'):
        pl.plan()
