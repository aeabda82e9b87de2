"""planner_node as a real process: the service against the in-process planner, malformed requests,
the latched ~/trajectory and /diagnostics."""
import json

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from nmpc_interfaces.srv import PlanTrajectory
from rclpy.qos import DurabilityPolicy, QoSProfile
from trajectory_msgs.msg import JointTrajectory

from nmpc_ros import config, launch_args
from nmpc_ros.nodes.messages import trajectory_arrays
from rosproc import CARTPOLE_YAML, QUERY_RESEND_S, cli, node_argv, run, running

SERVICE = '/planner_node/plan_trajectory'


@pytest.fixture(scope='module')
def planner_proc(ros):
    with running(node_argv('planner_node', CARTPOLE_YAML)) as p:
        p.wait_for_output('planning for cartpole', timeout=30.0)
        yield p


def request(**fields):
    return PlanTrajectory.Request(**fields)


def test_service_returns_the_in_process_cli_trajectory(ros, planner_proc, tmp_path):
    out, png = tmp_path / 'cli.json', tmp_path / 'cli.png'
    assert run(cli('plan', '--robot', 'cartpole', '--method', 'hermite_simpson', '--knots', 50, '--json', out,
                   '--plot', png)).returncode == 0
    local = json.loads(out.read_text())
    assert local['success'] and local['method'] == 'hermite_simpson' and local['robot'] == 'cartpole'
    assert np.allclose(local['x'][0], [0, 0, 0, 0]) and png.stat().st_size > 10_000
    res = ros.call(PlanTrajectory, SERVICE, request(horizon=2.0, knots=50, method='hermite_simpson'), timeout=60.0,
                   resend=QUERY_RESEND_S)
    assert res.success, res.message
    t, x, u = trajectory_arrays(res.trajectory)
    assert list(res.trajectory.joint_names) == ['slider', 'hinge']
    assert np.allclose(t, local['t'], atol=1e-9)
    assert np.allclose(x, local['x'], atol=1e-7) and np.allclose(u, local['u'], atol=1e-6)
    assert res.cost == pytest.approx(local['cost'], rel=1e-9) and res.iterations == local['iterations']
    assert np.allclose(x[-1], [1, np.pi, 0, 0], atol=1e-6) and np.max(np.abs(u)) <= 20 + 1e-9


def test_cli_service_mode_gives_the_same_json(ros, planner_proc, tmp_path):
    a, b = tmp_path / 'a.json', tmp_path / 'b.json'
    for path, extra in ((a, []), (b, ['--service'])):
        r = run(cli('plan', '--robot', 'cartpole', '--method', 'trapezoidal', '--knots', 30, '--json', path, *extra),
                timeout=90.0)
        assert r.returncode == 0, r.stdout + r.stderr
    ja, jb = json.loads(a.read_text()), json.loads(b.read_text())
    assert ja.keys() == jb.keys()
    assert np.allclose(ja['x'], jb['x'], atol=1e-7) and ja['method'] == jb['method'] == 'trapezoidal'


@pytest.mark.parametrize('fields, words', [
    (dict(horizon=2.0, start=[0.0, 0.0]), 'start: needs 4 values'),
    (dict(horizon=2.0, goal=[float('nan')] * 3), 'goal: needs 4 values'),
    (dict(horizon=2.0, start=[0.0, float('nan'), 0.0, 0.0]), 'start: must be finite'),
    (dict(horizon=-1.0), 'horizon: must be in (0, max_horizon'),
    (dict(free_final_time=True), 'cartpole has no time_bounds'),
    (dict(robot='lander'), 'plans for cartpole, not lander'),
    (dict(horizon=2.0, method='spline'), "unknown 'spline'"),
    (dict(horizon=2.0, knots=1), 'knots: 1 is out of range'),
    (dict(horizon=2.0, knots=100000), 'out of range'),
])
def test_malformed_requests_get_success_false_and_the_node_stays_up(ros, planner_proc, fields, words):
    res = ros.call(PlanTrajectory, SERVICE, request(**fields), timeout=30.0, resend=QUERY_RESEND_S)
    assert not res.success and words in res.message, res.message
    assert not res.trajectory.points
    assert planner_proc.proc.poll() is None
    assert ros.call(PlanTrajectory, SERVICE, request(horizon=2.0, knots=10), timeout=30.0,
                    resend=QUERY_RESEND_S).success


def test_plans_are_latched_on_trajectory_and_reported_on_diagnostics(ros, planner_proc):
    def ours(msg):  # (published just after the answer: an earlier answer's report may still come)
        return 'N = 20' in msg.status[0].message

    with ros.record(DiagnosticArray, '/diagnostics', where=ours) as diags:
        assert ros.call(PlanTrajectory, SERVICE, request(horizon=2.0, knots=20), timeout=30.0,
                        resend=QUERY_RESEND_S).success
        ros.spin_until(lambda: diags, 5.0)
    assert diags and diags[-1][1].status[0].level == b'\x00'
    latched = []  # a subscriber that arrives after the plan still gets it
    sub = ros.node.create_subscription(JointTrajectory, '/planner_node/trajectory', latched.append,
                                       QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    try:
        assert ros.spin_until(lambda: latched, 10.0)
    finally:
        ros.node.destroy_subscription(sub)
    t, x, _ = trajectory_arrays(latched[0])
    assert len(t) == 201 and np.allclose(x[-1], [1, np.pi, 0, 0], atol=1e-5)  # trajectory_samples: 201


def test_an_empty_request_plans_the_configured_problem(ros, planner_proc):
    """Issue 8.5: every field's zero/empty value means "as configured", horizon included; the node built
    that problem's solver at start-up, before any request."""
    planner_proc.wait_for_output(r'ready: hermite_simpson, N = 50 with ipopt: solver built, defaults solved once in '
                                 r'\d+ ms \(\d', timeout=30.0)
    res = ros.call(PlanTrajectory, SERVICE, request(), timeout=60.0, resend=QUERY_RESEND_S)
    assert res.success and res.robot == 'cartpole' and len(res.trajectory.points) == 51, res.message
    assert seconds_of(res.trajectory.points[-1].time_from_start) == pytest.approx(2.0)


def test_defaults_that_cannot_be_solved_are_said_at_start_and_other_requests_still_plan(ros, tmp_path):
    """A configured default the solver refuses (fatrop has no stage structure for trapezoidal): a warning
    when the node starts, the same reason in the answer to an empty request, and a request for a method
    fatrop takes is planned."""
    values = dict(config.node_values(CARTPOLE_YAML, 'planner_node'), solver='fatrop', method='trapezoidal')
    argv = node_argv('planner_node', launch_args.node_file('/trap/planner_node', values, tmp_path), None,
                     '-r', '__ns:=/trap')
    with running(argv) as p:
        p.wait_for_output(r'the configured defaults cannot be planned \(fatrop needs the stage structure', timeout=30.0)
        res = ros.call(PlanTrajectory, '/trap' + SERVICE, request(), timeout=60.0, resend=2.0)  # fast answers
        assert not res.success and 'fatrop needs the stage structure' in res.message, res.message
        res = ros.call(PlanTrajectory, '/trap' + SERVICE, request(method='hermite_simpson'), timeout=60.0, resend=2.0)
        assert res.success and 'cost 58.8076' in res.message, res.message


@pytest.mark.parametrize('solve_timeout, answer', [(30.0, 'cost 58.8076'), (1e-4, 'fatrop: no answer within')])
def test_fatrop_plans_in_a_bounded_child_of_the_node(ros, tmp_path, solve_timeout, answer):
    """solver fatrop: the stage-wise Hermite-Simpson solved in a child process that the service's thread
    forks; a solve not answered within solve_timeout is answered success false, and the node stays up."""
    values = dict(config.node_values(CARTPOLE_YAML, 'planner_node'), solver='fatrop', solve_timeout=solve_timeout)
    argv = node_argv('planner_node', launch_args.node_file('/fatrop/planner_node', values, tmp_path), None,
                     '-r', '__ns:=/fatrop')
    with running(argv) as p:
        p.wait_for_output('planning for cartpole', timeout=30.0)
        for _ in range(2):
            res = ros.call(PlanTrajectory, '/fatrop' + SERVICE, request(), timeout=60.0, resend=QUERY_RESEND_S)
            assert res.success == (solve_timeout > 1) and answer in res.message, res.message
            assert p.proc.poll() is None


def test_solver_options_the_solver_refuses_are_refused_at_start_up():
    """CasADi's refusal, without its source locations, with its closest suggestion; exit code 2."""
    for option, words in (('ipopt.ipopt.max_itr', 'solver_options.ipopt: No such IPOPT option: max_itr'),
                          ('ipopt.jitt', 'solver_options.ipopt: Unknown option: jitt (did you mean jit?)')):
        r = run(node_argv('planner_node', CARTPOLE_YAML, {f'planner_node:solver_options.{option}': 'true'}),
                timeout=60.0)
        assert r.returncode == 2 and words in r.stderr and 'Traceback' not in r.stderr, r.stderr


def seconds_of(duration):
    return duration.sec + duration.nanosec * 1e-9


@pytest.mark.parametrize('args, words', [
    (['--knots', 1], 'knots: 1 is out of range'),
    (['--knots', -5], "knots: must be within [2, the planner's max_knots], got -5"),   # (the request's uint32)
    (['--knots', 5000000000], "knots: must be within [2, the planner's max_knots], got 5000000000"),
    (['--horizon', -1], 'horizon: must be > 0'),
    (['--horizon', 1e9], 'horizon: must be in (0, max_horizon = 60.0] s'),   # (the node's refusal)
    (['--start', 1, 2], 'start: needs 4 values'),
    (['--robot', 'lander'], 'this planner plans for cartpole, not lander'),
])
def test_cli_service_mode_passes_the_planners_refusal_on(ros, planner_proc, args, words):
    """Issue 7.6/7.7: the planner's own message, exit code 1, no traceback; a robot mismatch is refused."""
    r = run(cli('plan', '--service', *(['--robot', 'cartpole'] if '--robot' not in args else []), *args),
            timeout=60.0)
    assert r.returncode == 1 and words in r.stderr, r.stderr
    assert 'Traceback' not in r.stderr and 'reshape' not in r.stderr


def test_cli_shows_the_progress_of_a_long_plan(ros, planner_proc):
    """Issue 8: a solve running past --progress seconds prints its iterations (here from the start),
    through the planner's action."""
    r = run(cli('plan', '--service', '--robot', 'cartpole', '--progress', 0), timeout=60.0)
    assert r.returncode == 0 and 'iteration 0: objective' in r.stderr and 'constraint violation' in r.stderr, \
        r.stderr


def test_an_empty_list_in_a_params_file_is_taken(ros, tmp_path):
    """`time_bounds: []` (its default, written out): rcl reads an empty list as a value of no type, and
    rclpy's automatic declaration refused it for the whole node ([FATAL] "Cannot declare a statically
    typed parameter with default value of type PARAMETER_NOT_SET"); it is [] now."""
    extra = tmp_path / 'empty.yaml'
    extra.write_text('planner_node:\n  ros__parameters:\n    time_bounds: []\n')
    with running(node_argv('planner_node', CARTPOLE_YAML, None, '--params-file', extra)) as p:
        p.wait_for_output('planning for cartpole', timeout=30.0)
        assert ros.parameters('planner_node', ['time_bounds']) == {'time_bounds': []}
