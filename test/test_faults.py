"""The fault matrix (README "Bad input"), each with real processes over DDS: a node killed and restarted,
a solve that never returns, a planner killed during a solve, two controllers on one robot, two ROS
domains on one machine, a hang in the interpreter's finalization. The test hooks
NMPC_ROS_TEST_STALL_AFTER_STEPS (nmpc_node) and NMPC_ROS_TEST_SLOW_ITERATION_S (planner_node) are
documented in those nodes."""
import math
import os
import time

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from diagnostic_msgs.msg import DiagnosticArray
from nmpc_interfaces.action import PlanTrajectory as PlanAction
from nmpc_interfaces.srv import PlanTrajectory
from nmpc_ros.nodes.planner_node import MAX_WAITING
from rclpy.action import ActionClient
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

import conftest
import rosproc
from rosproc import CARTPOLE_YAML, cli, node_argv, run

COMMANDS, STATES = '/effort_controller/commands', '/joint_states'
SIM_TIME = {'use_sim_time': 'true'}  # as nmpc-ros launch runs the controller beside the simulator


def nmpc_argv(**params):
    return node_argv('nmpc_node', CARTPOLE_YAML, {f'nmpc_node:{k}': v for k, v in params.items()})


def upright(msg) -> bool:
    theta = msg.position[list(msg.name).index('hinge')]
    return abs(math.remainder(theta - math.pi, 2 * math.pi)) < 0.1


def statuses(got, name='nmpc_node: control'):
    return [s for _, d in got for s in d.status if s.name == name]


def errors(got, words, name='nmpc_node: control'):
    return [s for s in statuses(got, name) if s.level == b'\x02' and words in s.message]


def test_a_step_that_never_returns_still_gets_the_safe_command(ros, spawn):
    """The steady-clock watchdog runs on its own thread: the 30th commanding step blocks for ever (test
    hook), and once it has run for 1 s (STUCK_STEP_S) the safe command (0 N) comes every state_timeout
    with ERROR on /diagnostics, and the log shows where the step is stuck."""
    env = dict(os.environ, NMPC_ROS_TEST_STALL_AFTER_STEPS='30')
    nmpc = spawn(nmpc_argv(), env=env)
    pub = ros.publisher(JointState, STATES, timeout=30.0)
    state = JointState(name=['slider', 'hinge'], position=[0.0, 0.3], velocity=[0.0, 0.0])
    nmpc.wait_for_output('this step blocks for ever', timeout=30.0)
    with ros.record(Float64MultiArray, COMMANDS) as cmds, ros.record(DiagnosticArray, '/diagnostics') as diags:
        ros.spin_for(3.0, every=lambda: pub.publish(state), period=0.01)
    assert len(cmds) >= 5, len(cmds)   # 1/state_timeout = 5 per second, after the first second
    assert all(list(m.data) == [0.0] for _, m in cmds), [m.data for _, m in cmds]
    assert errors(diags, 'control loop stalled'), [s.message for s in statuses(diags)]
    # the log says where the step is stuck, once: the test hook's wait inside control_step
    where = nmpc.wait_for_output(r'the step running for [\d.]+ s is at:\n(?:.*\n)*?.*threading.Event\(\).wait\(\)',
                                 timeout=1.0)
    assert 'in control_step' in where.group(0) and nmpc.output.count('is at:') == 1, nmpc.output
    assert nmpc.proc.poll() is None
    nmpc.proc.kill()  # its executor is blocked for ever: Ctrl-C would only be seen after the step


def test_a_second_publisher_on_the_command_topic_is_reported(ros, spawn):
    spawn(nmpc_argv())
    ros.messages(Float64MultiArray, COMMANDS, 1, timeout=30.0)
    other = ros.node.create_publisher(Float64MultiArray, COMMANDS, 10)  # a second controller
    try:
        with ros.record(DiagnosticArray, '/diagnostics') as diags:
            found = ros.spin_until(lambda: errors(diags, 'other publisher(s) on /effort_controller/commands',
                                                  'nmpc_node: command topic'), 10.0)
    finally:
        ros.node.destroy_publisher(other)
    assert found, [s.message for _, d in diags for s in d.status]


def test_planner_killed_during_a_solve(ros, spawn):
    """The CLI's action goal is being solved (slowed by the test hook) and the controller's request waits
    behind it; the planner is killed (-9). The CLI fails with a message within the 4 s DDS lease, the
    controller says why, keeps commanding 0 N and stays up."""
    planner = spawn(node_argv('planner_node', CARTPOLE_YAML),
                    env=dict(os.environ, NMPC_ROS_TEST_SLOW_ITERATION_S='1.0'))
    planner.wait_for_output('planning for cartpole', timeout=30.0)
    caller = spawn(cli('plan', '--service', '--robot', 'cartpole', '--progress', 0))
    caller.wait_for_output('iteration 0', timeout=30.0)
    nmpc = spawn(nmpc_argv(mode='track', startup_grace=0.0))
    pub = ros.publisher(JointState, STATES, timeout=30.0)
    state = JointState(name=['slider', 'hinge'], position=[0.0, 0.0], velocity=[0.0, 0.0])
    ros.spin_for(3.0, every=lambda: pub.publish(state), period=0.01)  # its request is out, waiting
    planner.proc.kill()
    killed = time.monotonic()
    with ros.record(Float64MultiArray, COMMANDS) as cmds:
        ros.spin_until(lambda: caller.proc.poll() is not None and nmpc.has_output('planner lost'), 15.0,
                       every=lambda: pub.publish(state), period=0.01)
    assert caller.wait(1.0) == 1, caller.output
    assert 'went away before answering' in caller.output and 'Traceback' not in caller.output, caller.output
    assert time.monotonic() - killed < 15.0
    nmpc.wait_for_output('planner lost: /planner_node/plan_trajectory went away during the solve', timeout=1.0)
    assert cmds and all(list(m.data) == [0.0] for _, m in cmds)
    assert nmpc.proc.poll() is None


def test_a_flood_of_plan_requests_is_bounded_and_the_planner_stays_responsive(ros, spawn):
    """A solving goal (slowed by the test hook) and MAX_WAITING goals waiting behind it: one more request
    is refused at once ("planner busy"), a parameter read and a cancel are still answered, and the waiting
    goals are served in turn (each, cancelled, stops after its first iteration)."""
    planner = spawn(node_argv('planner_node', CARTPOLE_YAML),
                    env=dict(os.environ, NMPC_ROS_TEST_SLOW_ITERATION_S='0.5'))
    planner.wait_for_output('ready: ', timeout=30.0)   # the start-up build holds the solver's turn until then
    name = '/planner_node/plan_trajectory'
    client = ActionClient(ros.node, PlanAction, name)
    try:
        assert ros.spin_until(client.server_is_ready, 30.0), planner.output
        feedback = [[] for _ in range(MAX_WAITING + 1)]
        sent = [client.send_goal_async(PlanAction.Goal(horizon=2.0, knots=20),
                                       feedback_callback=lambda m, f=f: f.append(m.feedback)) for f in feedback]
        assert ros.spin_until(lambda: all(s.done() for s in sent) and any(feedback), 30.0), planner.output
        handles = [s.result() for s in sent]
        assert all(h.accepted for h in handles)
        ros.spin_for(0.5)   # the waiting goals' executions have begun (each holds an executor thread)
        started = time.monotonic()
        refused = ros.call(PlanTrajectory, name, PlanTrajectory.Request(horizon=2.0, knots=20), timeout=10.0,
                           resend=1.0)   # a refusal at once can beat the server's discovery of this fresh client
        assert not refused.success and refused.message.startswith('planner busy'), refused
        assert ros.parameters('planner_node', ['knots'], timeout=5.0) == {'knots': 50}
        assert time.monotonic() - started < 5.0
        results = [h.get_result_async() for h in handles]
        for h in handles:
            h.cancel_goal_async()
        assert ros.spin_until(lambda: all(r.done() for r in results), 30.0), planner.output
    finally:
        client.destroy()
    assert [r.result().status for r in results] == [GoalStatus.STATUS_CANCELED] * len(results)
    counts = sorted(len(f) for f in feedback)   # the waiting ones served in turn, each stopped at once
    assert counts[:-1] == [1] * MAX_WAITING and counts[-1] >= 1, counts
    assert planner.proc.poll() is None


def test_a_goal_waiting_behind_another_is_said_to_wait(spawn):
    """plan --service whose goal waits behind a slow solve says so after 5 s instead of printing nothing.
    Ctrl-C to the planner then stops the running solve and refuses the waiting goal: it exits within
    seconds (it had waited for the slowed solve, ~20 s), and both goals get their results before it goes
    (they got none: each client said the planner went away before answering)."""
    planner = spawn(node_argv('planner_node', CARTPOLE_YAML), env=dict(os.environ, NMPC_ROS_TEST_SLOW_ITERATION_S='1.0'))
    planner.wait_for_output('ready: ', timeout=30.0)
    first = spawn(cli('plan', '--service', '--robot', 'cartpole', '--progress', 0))
    first.wait_for_output('iteration 0', timeout=30.0)
    second = spawn(cli('plan', '--service', '--robot', 'cartpole', '--progress', 0))
    second.wait_for_output('the planner took the goal 5 s ago and has reported no iteration yet', timeout=30.0)
    assert 'iteration 0' not in second.output and second.proc.poll() is None, second.output
    started = time.monotonic()
    assert planner.interrupt(timeout=10.0) == 0, planner.output
    assert 'planner stopping: the node is shutting down' in planner.output, planner.output
    assert time.monotonic() - started < 5.0   # (an iteration of the slowed solve takes 1 s)
    assert first.wait(10.0) == 1 and 'ipopt did not converge (User_Requested_Stop)' in first.output, first.output
    assert second.wait(10.0) == 1 and 'planner stopping: the node is shutting down' in second.output, second.output
    assert 'went away before answering' not in first.output + second.output


def test_simulator_killed_and_restarted(ros, spawn):
    """sim_node killed (-9) while the controller swings the pole up: /clock stops, the watchdog commands
    0 N with ERROR; a new sim_node (from the hanging start) is swung up and balanced again."""
    sim = spawn(node_argv('sim_node', CARTPOLE_YAML))
    nmpc = spawn(nmpc_argv(**SIM_TIME))
    ros.messages(Float64MultiArray, COMMANDS, 50, timeout=60.0, where=lambda m: m.data[0] != 0.0)
    sim.proc.kill()
    with ros.record(Float64MultiArray, COMMANDS) as cmds, ros.record(DiagnosticArray, '/diagnostics') as diags:
        ros.spin_for(2.0)
    late = [m.data[0] for t, m in cmds if t > cmds[0][0] + 0.5]
    assert late and all(u == 0.0 for u in late), late
    assert errors(diags, 'control loop stalled'), [s.message for s in statuses(diags)]
    spawn(node_argv('sim_node', CARTPOLE_YAML))
    ros.messages(JointState, STATES, 50, timeout=30.0, where=upright)  # swung up again
    assert nmpc.has_output('time went back'), nmpc.output


def test_controller_killed_and_restarted(ros, spawn):
    """nmpc_node killed (-9) while balancing: the simulator's command_timeout (0.5 s) zeroes the effort;
    a new nmpc_node starts from the state it finds and balances the pole again."""
    spawn(node_argv('sim_node', CARTPOLE_YAML))
    nmpc = spawn(nmpc_argv(**SIM_TIME))
    ros.messages(JointState, STATES, 100, timeout=60.0, where=upright)
    nmpc.proc.kill()
    ros.spin_for(1.0)
    efforts = [m.effort[list(m.name).index('slider')] for m in ros.messages(JointState, STATES, 20)]
    assert np.all(np.array(efforts) == 0.0), efforts
    spawn(nmpc_argv(**SIM_TIME))
    ros.messages(Float64MultiArray, COMMANDS, 1, timeout=30.0)
    ros.messages(JointState, STATES, 100, timeout=30.0, where=upright)


def test_two_domains_do_not_see_each_other(ros, spawn):
    """A sim_node on another ROS_DOMAIN_ID publishes there and is invisible here."""
    other = dict(os.environ, ROS_DOMAIN_ID=str(conftest.claim_domain_id()))
    spawn(node_argv('sim_node', CARTPOLE_YAML), env=other)
    there = run(cli('echo', STATES, '--count', 1, '--wait', 20), timeout=60.0, env=other)
    assert there.returncode == 0 and 'hinge' in there.stdout, there.stdout + there.stderr
    with ros.record(JointState, STATES) as here:
        ros.spin_for(2.0)
    assert not here
    assert [i.node_name for i in ros.node.get_publishers_info_by_topic(STATES)
            if i.node_name != ros.node.get_name()] == []  # (this process may hold a publisher of its own)


def test_a_plan_that_starts_far_from_the_state_is_refused(ros, spawn):
    """A restarted controller is not led off by a stale plan: one handed on ~/plan that starts 2 m from
    the measured state is refused with the reason, and the command stays 0 N."""
    nmpc = spawn(nmpc_argv(mode='track', startup_grace=0.0))
    states = ros.publisher(JointState, STATES, timeout=30.0)
    state = JointState(name=['slider', 'hinge'], position=[0.0, 0.0], velocity=[0.0, 0.0])
    ros.spin_for(1.0, every=lambda: states.publish(state), period=0.01)
    far = JointTrajectory(joint_names=['slider', 'hinge'], points=[
        JointTrajectoryPoint(positions=[2.0, 0.0], velocities=[0.0, 0.0], effort=[0.0]),
        JointTrajectoryPoint(positions=[2.0, 0.0], velocities=[0.0, 0.0], effort=[0.0])])
    far.points[1].time_from_start.sec = 1
    plans = ros.publisher(JointTrajectory, '/nmpc_node/plan', timeout=30.0)
    with ros.record(Float64MultiArray, COMMANDS) as cmds:
        plans.publish(far)
        ros.spin_for(1.0, every=lambda: states.publish(state), period=0.01)
    nmpc.wait_for_output('rejected plan: it starts 2 from the current state', timeout=1.0)
    assert cmds and all(list(m.data) == [0.0] for _, m in cmds)


def with_sitecustomize(folder, source: str) -> dict:
    """The environment with ``source`` as the ``sitecustomize`` module every Python process imports at start
    (written to ``folder``, put first on PYTHONPATH): a fault injected into a real node process."""
    (folder / 'sitecustomize.py').write_text(source)
    return dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (str(folder), os.environ.get('PYTHONPATH')) if p))


SLOW_FINALIZER = """import time
class _Slow:
    def __del__(self):
        time.sleep(60)
_slow = _Slow()
"""


LEASE_S = 4.0   # [s] the DDS lease of config/dds/loopback.xml: a participant never heard leaving goes after it


@pytest.mark.parametrize('node, ready', [('sim_node', 'real_time_factor'), ('planner_node', 'ready: '),
                                         ('nmpc_node', 'active: commanding')])
def test_a_stopped_node_leaves_at_once_whatever_its_finalization_does(spawn, tmp_path, node, ready):
    """Ctrl-C: exit code 0 though an object's finalizer sleeps 60 s at interpreter exit (a sitecustomize on
    PYTHONPATH; in one CI run nmpc_node hung there, in the DDS participant's deletion, until the launcher's
    SIGTERM), and the node has left the ROS graph by then, not only when its DDS lease (4 s) ran out
    (nmpc_node's lifecycle state machine held its participant until the finalization). The graph is seen
    by an observer of this test's own, so no entry another test's node left in the session client's graph
    can stand for this node (one CI run failed with such an entry, or with this node's goodbye unheard)."""
    observer = rosproc.RosClient(f'observer_{os.getpid()}')
    try:
        names = observer.node.get_node_names
        assert observer.spin_until(lambda: node not in names(), LEASE_S + 2.0), f'another {node} runs: {names()}'
        p = spawn(node_argv(node, CARTPOLE_YAML), env=with_sitecustomize(tmp_path, SLOW_FINALIZER))
        p.wait_for_output(ready, timeout=60.0)
        assert observer.spin_until(lambda: node in names(), 30.0)   # (discovered)
        assert p.interrupt(timeout=10.0) == 0, p.output
        if not observer.spin_until(lambda: node not in names(), 2.5):
            late = observer.spin_until(lambda: node not in names(), LEASE_S + 2.0)
            pytest.fail(f'{node} was still in the graph 2.5 s after its exit; '
                        + ('it went within its lease: its goodbye was not heard' if late else
                           f'it was still there after its lease ({LEASE_S:g} s)') + f'\n{p.output}')
    finally:
        observer.close()


STUCK_DESTROY = """import ctypes
import rclpy.node
rclpy.node.Node.destroy_node = lambda self: ctypes.PyDLL(None).sleep(60)   # (holding the GIL)
"""


def test_a_middleware_teardown_that_does_not_return_ends_with_exit_code_1(ros, spawn, tmp_path):
    """The executor's, node's and context's teardown is bounded (runner.MIDDLEWARE_STOP_S, 2 s) by a timer
    that needs no GIL (Fast DDS 2.14 can spin in the participant's deletion inside a call holding it): a
    destroy_node that sleeps 60 s holding the GIL (sitecustomize) ends in exit code 1, with the stacks
    showing where."""
    p = spawn(node_argv('sim_node', CARTPOLE_YAML), env=with_sitecustomize(tmp_path, STUCK_DESTROY))
    p.wait_for_output('real_time_factor', timeout=60.0)
    assert p.interrupt(timeout=10.0) == 1, p.output
    assert 'Timeout' in p.output and 'in _bounded' in p.output, p.output
