"""A control step is bounded in time whatever the solver does (issue 14, defect 1; no ROS).

fatrop 1.1.8 (CasADi 3.8.2) does not return from the cart-pole NMPC's solve from STALL, an ordinary state
the pole passes when it falls under late commands (found by closing the loop on MuJoCo with late, irregular
steps, as under load): its restoration phase takes a step to an iterate of ~1e13, where the KKT matrix
overflows, and its inertia correction retries the factorization for ever (IpSearchDirImpl::
compute_search_dir has no upper limit; seen in gdb: solve_in_place returns INDEFINITE thousands of times
within one call). No fatrop option bounds it, so the solve runs in a child process that is killed at the
deadline (nmpc_ros/solver_process.py).
"""
import gc
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from nmpc_ros import problems
from nmpc_ros.control import settings
from nmpc_ros.control.supervisor import ControlLoop
from nmpc_ros.solver_process import SolveAbandoned, SolverProcess

# [slider, hinge, slider_dot, hinge_dot]: the pole 1.48 rad past upright, turning at 4.4 rad/s. Solved cold
# (no warm start) toward the upright setpoint.
STALL = np.array([0.4620785569118053, 4.626661303674107, -0.769112892697518, 4.357507452597595])


@pytest.fixture(scope='module')
def loop():
    p = settings.configured('cartpole', solver='fatrop')  # JIT, max_iter 50; deadline: state_timeout = 0.2 s
    loop = ControlLoop(problems.model_of(p), p)
    loop.warm_up()
    yield loop
    loop.close()


def timed_step(loop, t, x):
    start = time.perf_counter()
    c = loop.step(t, x, 0.0, t)
    return c, time.perf_counter() - start


def test_fatrop_does_not_return_from_the_stall_state(loop):
    """The upstream fault itself: the same solve given 5 s (it normally takes milliseconds) is abandoned."""
    tr = loop.nmpc.solver.transcription
    ref = np.tile(np.r_[loop.setpoint.x_ref, 0.0], (tr.N + 1, 1))
    args = dict(x0=tr.initial_guess([0.0, 2.0], np.vstack([STALL, ref[-1, :4]]), [[0.0], [0.0]], 2.0),
                p=tr.parameters(STALL, 2.0, ref, None), lbx=tr.lbw, ubx=tr.ubw, lbg=tr.lbg, ubg=tr.ubg)
    slow = SolverProcess(loop.nmpc.solver.solver.function, deadline=5.0)
    with pytest.raises(SolveAbandoned, match='no answer within 5 s'):
        slow(**args)


def test_a_step_from_the_stall_state_is_bounded_and_the_next_one_solves(loop):
    c, _ = timed_step(loop, 0.0, np.array([0.0, 3.0, 0.0, 0.0]))
    assert c.level == 'OK', c.message
    loop.nmpc.reset()  # STALL stalls from a cold start (and an abandoned step leaves no warm start)
    deadline = loop.p['state_timeout']
    for k in range(1, 4):  # the same stall every time, and every time bounded
        c, took = timed_step(loop, 0.02 * k, STALL)
        print(f'\nstep from STALL: {took:.3f} s, {c.level}: {c.message}')
        assert took < deadline + 0.5, took
        assert 'abandoned' in c.message and c.level == 'WARN'  # the previous solution, shifted
        assert np.all(np.isfinite(c.u)) and np.all(np.abs(c.u) <= 20.0)
    c, took = timed_step(loop, 0.1, np.array([0.0, 3.0, 0.0, 0.0]))
    assert c.level == 'OK' and took < deadline, (c.message, took)


def test_without_a_previous_solution_the_abandoned_step_commands_the_safe_value(loop):
    loop.restart()
    c, took = timed_step(loop, 10.0, STALL)
    assert c.level == 'ERROR' and 'abandoned' in c.message and list(c.u) == [0.0], c.message
    assert took < loop.p['state_timeout'] + 0.5


class Sleeper:
    """A solver stand-in that takes ``x0[0]`` seconds."""

    def __call__(self, **args):
        time.sleep(float(args['x0'][0]))
        return {'x': args['x0']}

    def stats(self):
        return {'success': True}


def test_solver_process_answers_abandons_and_starts_again():
    proc = SolverProcess(Sleeper(), deadline=0.5)
    assert proc(x0=[0.0, 1.0])['x'].tolist() == [0.0, 1.0] and proc.stats()['success'] is True
    first = proc._pid
    with pytest.raises(SolveAbandoned, match='no answer within 0.5 s'):
        proc(x0=[30.0])
    assert not running(first), 'the abandoned child is gone (killed and reaped)'
    assert proc(x0=[0.0, 2.0])['x'].tolist() == [0.0, 2.0] and proc._pid != first
    os.kill(proc._pid, signal.SIGKILL)  # a child killed from outside
    with pytest.raises(SolveAbandoned, match='died'):
        proc(x0=[0.0])
    assert proc(x0=[0.0, 2.0])['x'].tolist() == [0.0, 2.0]
    proc.close()
    assert proc._pid is None


def test_stop_from_another_thread_ends_a_running_call_at_once_and_every_later_one():
    """Planner.stop's means (a node stopping during a fatrop solve): the call ends SolveAbandoned, the child
    reaped by the calling thread; a later call is refused without forking."""
    proc = SolverProcess(Sleeper(), deadline=60.0)
    proc(x0=[0.0])
    child = proc._pid
    threading.Timer(0.3, proc.stop).start()
    started = time.monotonic()
    with pytest.raises(SolveAbandoned, match='died'):
        proc(x0=[30.0])
    assert time.monotonic() - started < 5.0 and not running(child)
    with pytest.raises(SolveAbandoned, match='stopped'):
        proc(x0=[0.0])
    assert proc._pid is None
    proc.stop()   # (again, no child: nothing to do)


def running(pid: int) -> bool:
    """True if process ``pid`` exists and is not a zombie (a container's init may reap late)."""
    try:
        return open(f'/proc/{pid}/stat').read().rsplit(')', 1)[1].split()[0] != 'Z'
    except FileNotFoundError:
        return False


def test_a_dropped_solver_process_takes_its_child_along():
    proc = SolverProcess(Sleeper(), deadline=1.0)
    proc(x0=[0.0, 1.0])
    child = proc._pid
    del proc
    gc.collect()
    assert not running(child)


def test_the_child_dies_with_its_parent():
    """A caller killed (kill -9) during a solve leaves no child spinning."""
    code = ('import sys, time; sys.path.insert(0, sys.argv[1]); from test_solve_bound import Sleeper; '
            'from nmpc_ros.solver_process import SolverProcess; '
            'p = SolverProcess(Sleeper(), 60.0); p(x0=[0.0]); print(p._pid, flush=True); p(x0=[60.0])')
    caller = subprocess.Popen([sys.executable, '-c', code, os.path.dirname(__file__)], stdout=subprocess.PIPE,
                              text=True)
    child = int(caller.stdout.readline())
    assert running(child)
    caller.kill()
    caller.wait()
    deadline = time.monotonic() + 5.0
    while running(child) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not running(child)
