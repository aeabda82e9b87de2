"""A CasADi function (an nlpsol) called in a forked child process, so that a call can be abandoned: one
that has not answered within its deadline is given up and the child killed; the next call forks a new one.

Why: fatrop (1.1.8, in CasADi 3.8.2) can loop for ever inside one solve (its inertia correction has no
upper limit: README "Bad input"), and a call into C code cannot be interrupted from Python; a process can
be killed. The child is a fork of the caller, so it holds the loaded (e.g. JIT-compiled) function at no
cost and starts in milliseconds; arguments and results travel over a socket pair as pickled dicts of
float arrays. The child dies with the thread that forked it (PR_SET_PDEATHSIG: fork from a thread that
lives as long as the caller, e.g. the control loop's), ignores SIGINT (a terminal's Ctrl-C reaches the
whole process group; the caller decides when the child stops) and leaves the caller's signal wake-up fd
alone. A fork can inherit a lock held by another thread of the caller; a child stuck on one is killed at
the deadline like a stuck solve.
"""
import ctypes
import os
import signal
import socket
import threading
from multiprocessing.connection import Connection

import casadi as ca
import numpy as np

from .buffered import NamedCall

STATS = ('success', 'return_status', 'iter_count')   # the entries of stats() passed back to the caller
_PR_SET_PDEATHSIG = 1


class SolveAbandoned(RuntimeError):
    """The call did not answer within its deadline (the child was killed), or the child died."""


class SolverProcess:
    """``function`` callable as CasADi's — ``solver(**args)`` returns its outputs (float arrays, squeezed) and
    ``stats()`` those of the last call (STATS) — run in a child process and abandoned after ``deadline``
    seconds: SolveAbandoned, the child killed; the next call forks a fresh one."""

    def __init__(self, function, deadline: float):
        self.function, self.deadline = function, deadline
        self._pid, self._conn, self._stats, self._stopped = None, None, {}, False
        self._lock = threading.Lock()   # the child's pid: forked, killed and reaped under it (stop: any thread)

    def __call__(self, **args) -> dict:
        with self._lock:
            if self._stopped:
                raise SolveAbandoned('the solver process was stopped')
            if self._pid is None:
                self._fork()
        try:
            self._conn.send({k: np.asarray(v, float) for k, v in args.items()})
            answered = self._conn.poll(self.deadline)
            out, self._stats = self._conn.recv() if answered else (None, {})
        except (OSError, EOFError) as e:  # the child died (killed from outside, or with its forking thread)
            self.close()
            raise SolveAbandoned(f'the solver process died ({type(e).__name__}); the next solve starts a new one')
        if not answered:
            self.close()
            raise SolveAbandoned(f'no answer within {self.deadline:g} s: solve abandoned, solver process killed')
        if out is None:
            raise RuntimeError(f'the solver raised: {self._stats["error"]}')
        return out

    def stats(self) -> dict:
        return self._stats

    def close(self):
        """Kill the child, if any (the next call forks a new one)."""
        with self._lock:
            if self._pid is not None:
                os.kill(self._pid, signal.SIGKILL)
                os.waitpid(self._pid, 0)
                self._conn.close()
                self._pid, self._conn = None, None

    def stop(self):
        """From any thread, for good: kill the child, so that a call running meanwhile ends at once (the calling
        thread reaps it), and refuse every later call (SolveAbandoned)."""
        with self._lock:
            self._stopped = True
            if self._pid is not None:
                os.kill(self._pid, signal.SIGKILL)

    __del__ = close  # a solver dropped without close() (e.g. a test's controller) takes its child along

    def _fork(self):
        ours, theirs = socket.socketpair()
        parent, nice = os.getpid(), os.getpriority(os.PRIO_PROCESS, 0)
        pid = os.fork()
        if pid == 0:
            try:
                ours.close()
                try:  # the caller's nice: forked by a SCHED_FIFO thread (SCHED_RESET_ON_FORK), it starts at 0
                    os.setpriority(os.PRIO_PROCESS, 0, nice)
                except PermissionError:
                    pass
                _serve(self.function, theirs, parent)
            finally:
                os._exit(0)  # never the caller's atexit handlers or finalizers (ROS, DDS)
        theirs.close()
        self._pid, self._conn = pid, Connection(ours.detach())


def _serve(function, sock, parent: int):
    """The child: answer every call with (outputs, stats) until the caller closes the socket."""
    ctypes.CDLL(None).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent:  # the caller died before prctl
        return
    signal.set_wakeup_fd(-1)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    conn = Connection(sock.detach())
    call = NamedCall(function) if isinstance(function, ca.Function) else function
    while True:
        try:
            args = conn.recv()
        except EOFError:
            return
        try:
            res = call(**args)
        except Exception as e:  # (bad arguments) raised in the caller as RuntimeError
            conn.send((None, {'error': str(e)}))
            continue
        stats = call.stats()
        conn.send(({k: np.asarray(v, float).squeeze() for k, v in res.items()}, {k: stats.get(k) for k in STATS}))
