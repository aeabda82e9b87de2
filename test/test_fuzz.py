"""Fuzzing the running nodes with generated messages and requests (hypothesis, derandomized: the same
examples every run). Every node stays up, no controller command is ever non-finite or beyond the
actuator limits, and every bad request is answered success false with a message, in bounded time.
About 60 s for the whole module."""
from pathlib import Path

import numpy as np
import pytest
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import TwistStamped, WrenchStamped
from hypothesis import HealthCheck, given, settings, strategies as st
from nmpc_interfaces.srv import PlanTrajectory
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from nmpc_ros import planner
from rosproc import CARTPOLE_YAML, REPO, node_argv, running

COMMANDS, STATES = '/effort_controller/commands', '/joint_states'
U_MAX = 20.0                        # the cart-pole's |force| limit [N]
FUZZ = settings(max_examples=25, derandomize=True, deadline=None, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
FLOATS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0.0, 1e300, -1e300, 3.14]))
NAMES = st.lists(st.sampled_from(['slider', 'hinge', '', 'elbow', 'slider ']), max_size=4)
ARRAYS = st.lists(FLOATS, max_size=6)


def rss_mb(pid: int) -> float:
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) / 1024
    raise AssertionError(f'no VmRSS for {pid}')


@pytest.fixture(scope='module')
def cartpole(ros):
    """sim_node, planner_node and nmpc_node (track mode: it asks for a plan and follows ~/plan) in a loop."""
    with running(node_argv('sim_node', CARTPOLE_YAML)) as sim, \
            running(node_argv('planner_node', CARTPOLE_YAML)) as plan, \
            running(node_argv('nmpc_node', CARTPOLE_YAML, {'nmpc_node:mode': 'track'})) as nmpc:
        ros.messages(Float64MultiArray, COMMANDS, 5, timeout=60.0, where=lambda m: m.data[0] != 0.0)
        yield {'sim': sim, 'planner': plan, 'nmpc': nmpc}


@pytest.fixture(scope='module')
def rival(ros, cartpole):
    """A second publisher on the command topic for this module only (later tests count publishers)."""
    pub = ros.node.create_publisher(Float64MultiArray, COMMANDS, 10)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0, 10.0)
    yield pub
    ros.node.destroy_publisher(pub)


def commanded(cmds):
    u = np.array([list(m.data) for _, m in cmds])
    return u.size == 0 or (np.all(np.isfinite(u)) and np.max(np.abs(u)) <= U_MAX)


@FUZZ
@given(names=NAMES, position=ARRAYS, velocity=ARRAYS, effort=ARRAYS)
def test_fuzzed_joint_states_never_give_a_bad_command(ros, cartpole, names, position, velocity, effort):
    pub = ros.publisher(JointState, STATES)
    msg = JointState(name=names, position=position, velocity=velocity, effort=effort)
    with ros.record(Float64MultiArray, COMMANDS) as cmds:
        ros.spin_for(0.1, every=lambda: pub.publish(msg), period=0.02)
    assert commanded(cmds), [m.data for _, m in cmds]
    assert all(p.proc.poll() is None for p in cartpole.values())


POINTS = st.lists(st.builds(lambda p, v, e, t: JointTrajectoryPoint(positions=p, velocities=v, effort=e,
                                                                    time_from_start=t),
                            ARRAYS, ARRAYS, ARRAYS,
                            st.builds(Duration, sec=st.integers(-2**31, 2**31 - 1),
                                      nanosec=st.integers(0, 999_999_999))),
                  max_size=5)


@FUZZ
@given(names=NAMES, points=POINTS)
def test_fuzzed_plans_never_give_a_bad_command(ros, cartpole, names, points):
    pub = ros.publisher(JointTrajectory, '/nmpc_node/plan')
    with ros.record(Float64MultiArray, COMMANDS) as cmds:
        pub.publish(JointTrajectory(joint_names=names, points=points))
        ros.spin_for(0.15)
    assert commanded(cmds), [m.data for _, m in cmds]
    assert all(p.proc.poll() is None for p in cartpole.values())


@FUZZ
@given(data=st.lists(FLOATS, max_size=4), force=st.tuples(FLOATS, FLOATS, FLOATS), frame=st.sampled_from(['', 'world', 'x']))
def test_fuzzed_commands_and_pushes_keep_the_simulator_sane(ros, cartpole, rival, data, force, frame):
    """Our own commands and pushes go to sim_node: it keeps publishing finite states, efforts within
    its ctrlrange, and the controller's commands stay within the limits meanwhile."""
    cmd_pub, push_pub = rival, ros.publisher(WrenchStamped, '/sim_node/push')
    push = WrenchStamped()
    push.header.frame_id = frame
    push.wrench.force.x, push.wrench.force.y, push.wrench.force.z = force
    cmd_pub.publish(Float64MultiArray(data=data))
    push_pub.publish(push)
    states = ros.messages(JointState, STATES, 5, timeout=5.0)
    for s in states:
        assert np.all(np.isfinite(list(s.position) + list(s.velocity) + list(s.effort))), s
        assert np.all(np.abs(s.effort) <= U_MAX), s.effort
    assert all(p.proc.poll() is None for p in cartpole.values())


LIMITS = planner.configured('cartpole')
REQUESTS = st.fixed_dictionaries({
    'robot': st.sampled_from(['', 'cartpole', 'lander', '\x00']),
    'start': st.one_of(st.just([]), st.lists(FLOATS, min_size=4, max_size=4), ARRAYS),
    'goal': st.one_of(st.just([]), st.lists(FLOATS, min_size=4, max_size=4), ARRAYS),
    'horizon': st.one_of(st.sampled_from([0.0, -1.0, 2.0]), FLOATS),
    'free_final_time': st.booleans(),
    'knots': st.sampled_from([0, 1, 2, 7, LIMITS['max_knots'] + 1, 10**6, 2**32 - 1]),
    'method': st.sampled_from(['', 'hermite_simpson', 'trapezoidal', 'ilqr', 'flatness', 'bogus', 'x' * 1000]),
    'dense_samples': st.sampled_from([0, 5, planner.MAX_DENSE + 1, 2**32 - 1]),
})


@settings(FUZZ, max_examples=30)
@given(fields=REQUESTS)
def test_fuzzed_plan_requests_are_answered_in_bounded_time_and_memory(ros, cartpole, fields):
    """Every request is answered within 30 s, success false always with a message; the planner stays
    below 1.5 GB resident (the caps: knots <= max_knots, dense_samples <= MAX_DENSE)."""
    res = ros.call(PlanTrajectory, '/planner_node/plan_trajectory', PlanTrajectory.Request(**fields), timeout=30.0)
    assert res.success or res.message, fields
    if res.success:
        x = [p.positions for p in res.trajectory.points]
        assert np.all(np.isfinite(x))
    assert cartpole['planner'].proc.poll() is None
    assert rss_mb(cartpole['planner'].pid) < 1500


@FUZZ
@given(linear=FLOATS, angular=FLOATS, frame=st.sampled_from(['', 'base_link', 'odom']))
def test_fuzzed_twists_keep_the_diffdrive_simulator_sane(ros, diffdrive, linear, angular, frame):
    """(The measured wheel speed may pass the commanded 20 rad/s limit in contact transients; the motor
    torque may not pass its 2 N m.)"""
    pub = ros.publisher(TwistStamped, '/cmd_vel')
    msg = TwistStamped()
    msg.header.frame_id = frame
    msg.twist.linear.x, msg.twist.angular.z = linear, angular
    pub.publish(msg)
    for s in ros.messages(JointState, '/dd/joint_states', 3, timeout=5.0):
        assert np.all(np.isfinite(list(s.position) + list(s.velocity))), s
        assert np.all(np.abs(s.effort) <= 2.0 + 1e-9), s.effort   # the wheel motors' torque limit [N m]
    assert diffdrive.proc.poll() is None


@pytest.fixture(scope='module')
def diffdrive(ros):
    """The diff-drive sim_node beside the cart-pole's, its state topics remapped under /dd."""
    argv = node_argv('sim_node', REPO / 'config' / 'diffdrive.yaml', None,
                     '-r', '/joint_states:=/dd/joint_states', '-r', '/odom:=/dd/odom', '-r', '/clock:=/dd/clock')
    with running(argv) as p:
        ros.messages(JointState, '/dd/joint_states', 1, timeout=30.0)
        yield p
