"""The nodes' scheduling priority (parameters ``nice`` and ``realtime_priority``, nmpc_ros/priority.py) as real
processes: nmpc_node's threads and its solver process, and sim_node's threads, run at the nice they are given,
nmpc_node's state thread under SCHED_FIFO (its watchdog thread one higher), and a priority a node may not take
is refused with a WARN that says why, while it commands as usual."""
import os
import shutil
import signal
import subprocess

import pytest
from std_msgs.msg import Float64MultiArray

from sensor_msgs.msg import JointState

from rosproc import CARTPOLE_YAML, node_argv

COMMANDS = '/effort_controller/commands'


def task_fields(pid: int, *indices: int) -> dict:
    """{task id: (fields ``indices`` after the name, 0 = state)} of every thread of process ``pid``
    (/proc/<pid>/task/<tid>/stat)."""
    out = {}
    for tid in os.listdir(f'/proc/{pid}/task'):
        try:
            with open(f'/proc/{pid}/task/{tid}/stat') as f:
                fields = f.read().rsplit(')', 1)[1].split()
        except FileNotFoundError:   # the thread ended meanwhile
            continue
        out[int(tid)] = tuple(int(fields[i]) for i in indices)
    return out


def nice_of(pid: int) -> dict:
    """{task id: nice} of every thread of process ``pid`` (stat field 19)."""
    return {tid: nice for tid, (nice,) in task_fields(pid, 16).items()}


def fifo_of(pid: int) -> dict:
    """{task id: real-time priority} of the threads of process ``pid`` under SCHED_FIFO (stat fields 40, 41)."""
    return {tid: prio for tid, (prio, policy) in task_fields(pid, 37, 38).items() if policy == os.SCHED_FIFO}


def children_of(pid: int) -> list:
    return [int(c) for c in subprocess.run(['pgrep', '-P', str(pid)], capture_output=True, text=True).stdout.split()]


def test_the_nodes_threads_and_its_solver_process_run_at_its_nice(ros, spawn):
    spawn(node_argv('sim_node', CARTPOLE_YAML, {}))   # states: the controller solves
    node = spawn(node_argv('nmpc_node', CARTPOLE_YAML, {'nmpc_node:nice': -5, 'nmpc_node:solver': 'fatrop',
                                                         'nmpc_node:realtime_priority': 7}))
    # (fatrop solves in a child process)
    ros.messages(Float64MultiArray, COMMANDS, 1, timeout=60.0)
    node.wait_for_output(r'nice -5', timeout=30.0)
    children = children_of(node.proc.pid)
    assert children, 'the fatrop controller solves in a child process'
    threads = {pid: nice_of(pid) for pid in [node.proc.pid, *children]}
    assert len(threads[node.proc.pid]) > 3 and all(n == -5 for t in threads.values() for n in t.values()), threads
    node.wait_for_output(r'state thread: SCHED_FIFO priority 7( refused)?', timeout=30.0)
    if not node.has_output(r'state thread: SCHED_FIFO priority 7 refused'):   # it, and the watchdog one higher
        node.wait_for_output(r'watchdog thread: SCHED_FIFO priority 8', timeout=10.0)
        assert sorted(fifo_of(node.proc.pid).values()) == [7, 8], fifo_of(node.proc.pid)
    else:
        node.wait_for_output(r'watchdog thread: SCHED_FIFO priority 8 refused', timeout=10.0)
        assert not fifo_of(node.proc.pid)
    # a solver process killed is forked again by the state thread: at the node's nice, not under SCHED_FIFO
    os.kill(children[0], signal.SIGKILL)
    assert ros.spin_until(lambda: set(children_of(node.proc.pid)) - set(children), 60.0), node.output
    again = children_of(node.proc.pid)
    assert all(set(nice_of(c).values()) == {-5} and not fifo_of(c) for c in again), \
        {c: (nice_of(c), fifo_of(c)) for c in again}
    ros.messages(Float64MultiArray, COMMANDS, 5, timeout=30.0)   # and it commands on


def test_the_simulators_threads_run_at_its_nice(ros, spawn):
    sim = spawn(node_argv('sim_node', CARTPOLE_YAML, {'sim_node:nice': -3}))
    ros.messages(JointState, '/joint_states', 1, timeout=60.0)
    sim.wait_for_output(r'nice -3', timeout=30.0)
    threads = nice_of(sim.proc.pid)
    assert len(threads) > 3 and set(threads.values()) == {-3}, threads


@pytest.mark.skipif(shutil.which('setpriv') is None or os.geteuid() != 0,
                    reason='needs root and setpriv (util-linux) to start the node without CAP_SYS_NICE')
def test_a_nice_the_node_may_not_take_is_refused_with_a_warning(ros, spawn):
    node = spawn(['setpriv', '--bounding-set', '-sys_nice', '--inh-caps', '-sys_nice'] +
                 node_argv('nmpc_node', CARTPOLE_YAML, {'nmpc_node:solver': 'rti_split'}))
    ros.messages(Float64MultiArray, COMMANDS, 1, timeout=60.0)
    node.wait_for_output(r'mode at 50.0 Hz', timeout=30.0)
    assert node.has_output(r'\[WARN\].*nice -10 refused \(Permission denied: it needs CAP_SYS_NICE'), node.output
    assert node.has_output(r'nice 0$|nice 0\n'), node.output
    assert set(nice_of(node.proc.pid).values()) == {0}
    for thread, priority in (('state', 10), ('watchdog', 11)):   # (each thread logs its own, when it starts)
        node.wait_for_output(rf'\[WARN\].*{thread} thread: SCHED_FIFO priority {priority} refused \(Operation not '
                             r'permitted: it needs CAP_SYS_NICE.*it runs at nice 0', timeout=10.0)
    assert not fifo_of(node.proc.pid)
