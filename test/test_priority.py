"""The nodes' scheduling priority (parameters ``nice`` and ``realtime_priority``, nmpc_ros/priority.py) as real
processes: nmpc_node's threads and its solver process, and sim_node's threads, run at the nice they are given,
nmpc_node's state thread alone under SCHED_FIFO, and a priority a node may not take is refused with a WARN
that says why, while it commands as usual."""
import os
import shutil
import subprocess

import pytest
from std_msgs.msg import Float64MultiArray

from sensor_msgs.msg import JointState

from rosproc import CARTPOLE_YAML, node_argv

COMMANDS = '/effort_controller/commands'


def task_field(pid: int, index: int) -> dict:
    """{task id: field ``index`` (0 = state) after the name} of every thread of process ``pid``
    (/proc/<pid>/task/<tid>/stat)."""
    out = {}
    for tid in os.listdir(f'/proc/{pid}/task'):
        with open(f'/proc/{pid}/task/{tid}/stat') as f:
            out[int(tid)] = int(f.read().rsplit(')', 1)[1].split()[index])
    return out


def nice_of(pid: int) -> dict:
    """{task id: nice} of every thread of process ``pid`` (stat field 19)."""
    return task_field(pid, 16)


def fifo_of(pid: int) -> dict:
    """{task id: real-time priority} of the threads of process ``pid`` under SCHED_FIFO (stat fields 40, 41)."""
    policy = task_field(pid, 38)
    return {tid: prio for tid, prio in task_field(pid, 37).items() if policy[tid] == os.SCHED_FIFO}


def test_the_nodes_threads_and_its_solver_process_run_at_its_nice(ros, spawn):
    node = spawn(node_argv('nmpc_node', CARTPOLE_YAML, {'nmpc_node:nice': -5, 'nmpc_node:solver': 'fatrop',
                                                         'nmpc_node:realtime_priority': 7}))
    # (fatrop solves in a child process)
    ros.messages(Float64MultiArray, COMMANDS, 1, timeout=60.0)
    node.wait_for_output(r'nice -5', timeout=30.0)
    children = [int(c) for c in subprocess.run(['pgrep', '-P', str(node.proc.pid)], capture_output=True,
                                               text=True).stdout.split()]
    assert children, 'the fatrop controller solves in a child process'
    threads = {pid: nice_of(pid) for pid in [node.proc.pid, *children]}
    assert len(threads[node.proc.pid]) > 3 and all(n == -5 for t in threads.values() for n in t.values()), threads
    if os.geteuid() == 0:   # the state thread alone, and nothing of the solver process, under SCHED_FIFO
        assert node.has_output(r'state thread: SCHED_FIFO priority 7'), node.output
        assert list(fifo_of(node.proc.pid).values()) == [7], fifo_of(node.proc.pid)
        assert not any(fifo_of(c) for c in children)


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
    assert node.has_output(r'\[WARN\].*realtime_priority 10 refused \(Operation not permitted: it needs CAP_SYS_NICE'), \
        node.output
    assert not fifo_of(node.proc.pid)
