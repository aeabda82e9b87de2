"""sim_node as a real process with config/cartpole.yaml, observed over DDS from this test process.

One sim_node serves the whole module; every test that commands, pushes or resets the cart starts from
``at_rest`` (a reset), so the tests do not depend on their order.
"""
import math
import re

import numpy as np
import pytest
from geometry_msgs.msg import WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from nmpc_ros.config import node_values
from nmpc_ros.nodes.messages import seconds
from rosproc import CARTPOLE_YAML, node_argv, run, running

CONFIG = node_values(CARTPOLE_YAML, 'sim_node')
INITIAL = CONFIG['initial_qpos'] + CONFIG['initial_qvel']
COMMANDS, STATES = '/effort_controller/commands', '/joint_states'


@pytest.fixture(scope='module')
def sim(ros):
    """The module's sim_node process, once it publishes /joint_states."""
    with running(node_argv('sim_node', CARTPOLE_YAML)) as p:
        ros.messages(JointState, STATES, 1, timeout=20.0)
        yield p


def state(msg) -> list:
    """[positions..., velocities...] of a JointState."""
    return list(msg.position) + list(msg.velocity)


def at_initial(msg) -> bool:
    return np.allclose(state(msg), INITIAL, atol=1e-9)


@pytest.fixture
def at_rest(ros, sim):
    """Reset the sim and wait until /joint_states shows the initial state."""
    assert ros.call(Trigger, '/sim_node/reset').success
    ros.messages(JointState, STATES, 1, where=at_initial)
    return sim


def command_for(ros, values, duration):
    """Publish ``values`` on the command topic at 50 Hz for ``duration`` s; returns what /joint_states showed."""
    pub = ros.publisher(Float64MultiArray, COMMANDS)
    with ros.record(JointState, STATES) as got:
        ros.spin_for(duration, every=lambda: pub.publish(Float64MultiArray(data=list(values))))
    return [m for _, m in got]


def test_joint_states_at_configured_rate(ros, sim, record_property):
    configured = CONFIG['publish_rate']
    with ros.record(JointState, STATES) as got:
        ros.spin_for(3.0)
    arrivals = [t for t, _ in got]
    stamps = [seconds(m.header.stamp) for _, m in got]
    assert arrivals[-1] - arrivals[0] >= 2.0
    wall_rate = (len(got) - 1) / (arrivals[-1] - arrivals[0])
    stamp_rate = (len(got) - 1) / (stamps[-1] - stamps[0])
    figure = (f'/joint_states rate: {wall_rate:.1f} Hz by arrival time, {stamp_rate:.1f} Hz by sim-time stamps '
              f'({len(got)} messages over {arrivals[-1] - arrivals[0]:.2f} s; configured {configured:g} Hz)')
    print(figure)
    record_property('figure', figure)
    assert wall_rate == pytest.approx(configured, rel=0.1)
    assert stamp_rate == pytest.approx(configured, rel=0.1)
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    assert all(list(m.name) == ['slider', 'hinge'] for _, m in got)


def test_clock_is_published_and_matches_stamps(ros, sim):
    clocks = [seconds(m.clock) for m in ros.messages(Clock, '/clock', 20)]
    assert all(b >= a for a, b in zip(clocks, clocks[1:])) and clocks[-1] > clocks[0]
    stamp = seconds(ros.messages(JointState, STATES, 1)[0].header.stamp)
    assert abs(stamp - clocks[-1]) < 1.0


def test_positive_command_moves_cart_forward_then_times_out(ros, at_rest):
    seen = command_for(ros, [5.0], 1.0)
    assert any(m.effort[0] == pytest.approx(5.0) for m in seen)
    last = seen[-1]
    assert last.position[0] > 0.1 and last.velocity[0] > 0
    # No more commands: after command_timeout the effort drops to zero.
    ros.messages(JointState, STATES, 1, timeout=CONFIG['command_timeout'] + 5.0, where=lambda m: m.effort[0] == 0.0)


def test_command_beyond_ctrlrange_is_clipped(ros, at_rest):
    seen = command_for(ros, [100.0], 0.5)
    efforts = [m.effort[0] for m in seen]
    assert max(efforts) == pytest.approx(20.0)
    assert any(e == pytest.approx(20.0) for e in efforts[-5:])


@pytest.mark.parametrize('bad, warning', [([math.nan], r'rejected command: command is not finite for cart_force'),
                                          ([1.0, 2.0], r'rejected command: command has 2 values, the model has 1')])
def test_bad_command_rejected_while_node_keeps_publishing(ros, at_rest, bad, warning):
    pub = ros.publisher(Float64MultiArray, COMMANDS)
    mark = len(at_rest.output)

    def send():
        pub.publish(Float64MultiArray(data=bad))

    with ros.record(JointState, STATES) as got:
        # The warning is throttled (once a second), so keep sending until it shows.
        assert ros.spin_until(lambda: at_rest.has_output(warning, since=mark), timeout=10.0, every=send), \
            at_rest.output[mark:]
        ros.spin_for(0.5, every=send)
    assert at_rest.proc.poll() is None
    stamps = [seconds(m.header.stamp) for _, m in got]
    assert len(got) > 30 and stamps[-1] - stamps[0] > 0.4
    assert all(at_initial(m) and not any(m.effort) for _, m in got)


def test_reset_returns_to_initial_state(ros, at_rest):
    moved = command_for(ros, [-8.0], 0.6)[-1]
    assert moved.position[0] < -0.05
    ros.spin_for(0.1)
    before = seconds(moved.header.stamp)
    response = ros.call(Trigger, '/sim_node/reset')
    assert response.success and 'reset to the initial state' in response.message
    # From the reset on, with no command and the pole hanging, the state stays at the initial one.
    first = ros.messages(JointState, STATES, 1, where=at_initial)[0]
    after = ros.messages(JointState, STATES, 20)
    assert all(at_initial(m) for m in after)
    assert seconds(first.header.stamp) > before    # sim time keeps running through a reset


def push_x(ros, force: float):
    """Ask sim_node for a push of ``force`` [N] along x."""
    msg = WrenchStamped()
    msg.wrench.force.x = force
    ros.publisher(WrenchStamped, '/sim_node/push').publish(msg)


def test_push_moves_cart(ros, at_rest):
    push_x(ros, 20.0)
    at_rest.wait_for_output(r'push on cart: force \[20.0, 0.0, 0.0\] N')
    moved = ros.messages(JointState, STATES, 1, where=lambda m: m.position[0] > 0.05)[0]
    assert moved.velocity[0] > 0 and not any(moved.effort)


def test_a_push_too_strong_for_the_model_restarts_it_and_says_so(ros, at_rest):
    push_x(ros, 1e12)
    at_rest.wait_for_output(r'the simulation became unstable at [\d.]+ s .*restarted from the initial state')
    later = ros.messages(JointState, STATES, 5)
    assert all(np.all(np.isfinite(m.position)) for m in later)


@pytest.mark.parametrize('extra, problem', [(['-p', 'sim_node:publish_rate:=-1.0'], r'publish_rate: must be > 0'),
                                            (['-p', 'bogus_rate:=2.0'], r"unknown parameter 'bogus_rate'"),
                                            (['-p', 'mjcf:=models/nosuch.xml'], r'mjcf: no such file .*nosuch\.xml'),
                                            # config/cartpole.yaml's sim_node entry (publish_rate: 100.0) wins
                                            (['-p', 'publish_rate:=50.0'], r'-p publish_rate:=50.0 does not take '
                                             r'effect: .* give it for this node: -p sim_node:publish_rate:=50.0'),
                                            # another type than the file's entry: rcl keeps the file's
                                            (['-p', 'sim_node:publish_rate:=abc'], r'-p sim_node:publish_rate:=abc '
                                             r'does not take effect: sim_node has publish_rate: 100.0'),
                                            (['-r', '__ns:=/robot1', '-p', 'sim_node:publish_rate:=50.0'],
                                             r'does not reach /robot1/sim_node: .* give it in a params file '
                                             r'under /robot1/sim_node:'),
                                            (['-r', '__node:=sim2', '-p', 'sim_node:publish_rate:=50.0'],
                                             r'does not reach sim2: the node is renamed .* give it for this node: '
                                             r'-p sim2:publish_rate:=50.0'),
                                            # a rule rcl cannot parse (every node's runner): no traceback
                                            (['-p', 'publish_rate=50.0'], r"\[FATAL\] invalid ROS arguments: Couldn't "
                                             r"parse parameter override rule: '-p publish_rate=50.0'.* \(a parameter "
                                             r"is -p name:=value")])
def test_bad_parameter_exits_2_naming_it(extra, problem):
    result = run(node_argv('sim_node', CARTPOLE_YAML, None, *extra), timeout=30.0)
    assert result.returncode == 2, result.stdout + result.stderr
    assert re.search(problem, result.stderr), result.stderr
    assert 'Traceback' not in result.stderr and '.c:' not in result.stderr, result.stderr


def test_sigint_stops_node_cleanly(ros):
    """Ctrl-C while stepping flat out (real_time_factor 0): prompt exit, code 0, no traceback."""
    # Renamed (so the module's sim_node keeps its services), hence the wildcard -p applies.
    argv = node_argv('sim_node', CARTPOLE_YAML, {'real_time_factor': 0.0}, '-r', '__node:=sim_node_fast',
                     '-r', '/joint_states:=/fast/joint_states', '-r', '/clock:=/fast/clock')
    with running(argv) as p:
        p.wait_for_output(r'real_time_factor 0\.0', timeout=20.0)
        ros.messages(JointState, '/fast/joint_states', 50, timeout=20.0)
        code = p.interrupt(timeout=10.0)
    assert code == 0, p.output
    assert 'Traceback' not in p.output, p.output


def test_each_kind_of_bad_command_is_reported_even_right_after_another(ros, at_rest):
    """Issue 7.13: the once-a-second limit is per kind: a NaN right after a wrong length is still said."""
    pub = ros.publisher(Float64MultiArray, COMMANDS)
    mark = len(at_rest.output)
    pub.publish(Float64MultiArray(data=[1.0, 2.0]))
    ros.spin_for(0.05)
    pub.publish(Float64MultiArray(data=[math.nan]))
    assert ros.spin_until(lambda: at_rest.has_output('command is not finite', since=mark), timeout=5.0), \
        at_rest.output[mark:]
    assert at_rest.has_output('command has 2 values', since=mark)
