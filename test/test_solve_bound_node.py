"""nmpc_node with real processes over DDS: a solve that never returns does not stall the node (issue 14,
defect 1), and the node stops on SIGINT/SIGTERM within about a second even when a callback is stuck."""
import os
import signal
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from rosproc import CARTPOLE_YAML, node_argv
from test_solve_bound import STALL

COMMANDS, STATES = '/effort_controller/commands', '/joint_states'


def joint_state(x) -> JointState:
    return JointState(name=['slider', 'hinge'], position=[float(x[0]), float(x[1])],
                      velocity=[float(x[2]), float(x[3])])


def control_messages(diags) -> list:
    return [(s.level, s.message) for _, d in diags for s in d.status if s.name == 'nmpc_node: control']


def test_the_node_keeps_stepping_through_solves_that_never_return(ros, spawn):
    """Fed STALL (from which fatrop never returns), every step is abandoned at its deadline: the node keeps
    commanding (the safe value, ERROR "abandoned"), its watchdog never reports a stalled loop, and from
    hanging rest it solves and commands again; then Ctrl-C stops it cleanly."""
    nmpc = spawn(node_argv('nmpc_node', CARTPOLE_YAML, {'nmpc_node:solver': 'fatrop'}))  # (its full solves)
    pub = ros.publisher(JointState, STATES, timeout=30.0)
    stall = joint_state(STALL)
    with ros.record(Float64MultiArray, COMMANDS) as cmds, ros.record(DiagnosticArray, '/diagnostics') as diags:
        ros.spin_until(lambda: any('abandoned' in m for _, m in control_messages(diags)), 30.0,
                       every=lambda: pub.publish(stall), period=0.01)
        start = len(cmds)
        ros.spin_for(3.0, every=lambda: pub.publish(stall), period=0.01)
        stalled = len(cmds) - start
        ros.spin_for(2.0, every=lambda: pub.publish(joint_state([0.0, 0.0, 0.0, 0.0])), period=0.01)
    messages = control_messages(diags)
    print(f'\n{stalled} commands in 3 s from STALL; messages: {sorted({m[:60] for _, m in messages})}')
    assert any(level == b'\x02' and 'abandoned' in m for level, m in messages), messages
    assert not any('control loop stalled' in m for _, m in messages), messages
    assert stalled >= 6, stalled  # a step every ~0.25 s (deadline 0.2 s), not one stuck for ever
    assert all(abs(m.data[0]) <= 20.0 for _, m in cmds)
    assert any(abs(m.data[0]) > 1.0 for _, m in cmds[-50:]), 'solving again from hanging rest'
    started = time.monotonic()
    assert nmpc.interrupt(timeout=5.0) == 0
    assert time.monotonic() - started < 2.0


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_a_node_stuck_in_a_callback_stops_on_a_signal_within_a_second(ros, spawn, sig):
    """The test hook blocks a control step for ever (as a solve in C code would): stepped on a state, on
    nmpc_node's state thread, the node stops without it 0.5 s after the signal (nmpc_node.STATE_THREAD_STOP_S);
    stepped by the timer, in an executor callback, the runner's own thread stops the node 0.8 s after the
    signal (runner.STOP_GRACE_S). Either way it exits with code 1."""
    env = dict(os.environ, NMPC_ROS_TEST_STALL_AFTER_STEPS='5')
    nmpc = spawn(node_argv('nmpc_node', CARTPOLE_YAML), env=env)
    pub = ros.publisher(JointState, STATES, timeout=30.0)
    ros.spin_until(lambda: nmpc.has_output('this step blocks for ever'), 30.0,
                   every=lambda: pub.publish(joint_state([0.0, 0.3, 0.0, 0.0])), period=0.01)
    ros.spin_for(0.5)
    started = time.monotonic()
    nmpc.proc.send_signal(sig)
    assert nmpc.wait(timeout=5.0) == 1
    took = time.monotonic() - started
    print(f'\nstopped {took:.2f} s after {signal.Signals(sig).name}')
    assert took < 1.5, took
    assert ('a control step has not returned 0.5 s after the stop' in nmpc.output or
            'a callback has not returned 0.8 s after the signal' in nmpc.output)
