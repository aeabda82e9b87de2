"""Node processes for ``nmpc-ros launch``: start, prefix their output, forward Ctrl-C, stop them all.

Each node runs as its own process (like ``ros2 launch``), its output prefixed with its name. SIGINT or
SIGTERM to the launcher is forwarded to every node, one at a time; a node still alive after a grace period is
terminated.
"""
import contextlib
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from ..config import robot_file

PACKAGE = 'nmpc_ros'
GRACE_S = 5.0
STOP_ORDER = ('nmpc_node', 'planner_node', 'sim_node')   # the controller first, the simulator last


def executable(name: str) -> str:
    """Path of a node executable: ``<prefix>/lib/nmpc_ros/<name>`` as ``ros2 run`` finds it, else the venv's
    bin folder, else PATH."""
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    candidates = [Path(p) / 'lib' / PACKAGE / name for p in prefixes] + [Path(sys.executable).parent / name]
    for c in candidates:
        if c.is_file() and os.access(c, os.X_OK):
            return str(c)
    found = shutil.which(name)
    if not found:
        raise FileNotFoundError(f'node executable {name!r} not found (is the package installed?)')
    return found


class NodeProcess:
    """One node process whose output is copied line by line with a ``[name]`` prefix; ``files`` (paths made
    for it, e.g. its parameters file) are removed once it has ended."""

    def __init__(self, name: str, argv: list, files=()):
        self.name, self.files = name, list(files)
        self.proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                     bufsize=1, start_new_session=True)
        self.stopping = False
        self.reader = threading.Thread(target=self._copy, daemon=True)
        self.reader.start()

    def _copy(self):
        for line in self.proc.stdout:
            print(f'[{self.name}] {line}', end='', flush=True)

    def died(self) -> bool:
        """True if the process ended without being asked to."""
        return self.proc.poll() is not None and not self.stopping

    def stop(self):
        self.stopping = True
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)

    def wait(self, deadline: float) -> int:
        try:
            return self.proc.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            self.proc.terminate()
            try:
                return self.proc.wait(timeout=2.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                return self.proc.wait()
        finally:
            self.reader.join(timeout=1.0)
            if self.proc.poll() is not None:
                for f in self.files:
                    Path(f).unlink(missing_ok=True)


def node_argv(executable_name: str, params_files: list, overrides: dict) -> list:
    argv = [executable(executable_name), '--ros-args']
    for f in params_files:
        argv += ['--params-file', str(f)]
    for key, value in overrides.items():
        argv += ['-p', f'{executable_name}:{key}:={value}']  # node-qualified: beats the file's node section
    return argv


def start(robot: str, nodes: list, extra_params=(), overrides=None) -> list:
    """Start ``nodes`` (executable names) with ``config/<robot>.yaml`` and ``extra_params`` files."""
    files = [robot_file(robot)] + [Path(f) for f in extra_params]
    return [NodeProcess(n, node_argv(n, files, (overrides or {}).get(n, {}))) for n in nodes]


@contextlib.contextmanager
def stop_signals():
    """An Event that SIGINT/SIGTERM set while the with-block runs (the previous handlers come back after)."""
    stop = threading.Event()
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def stop_all(procs: list) -> dict:
    """Stop the nodes one at a time in STOP_ORDER (others between the controller and the simulator), each by
    SIGINT, then the grace period (then terminate/kill); name -> exit code. One at a time:
    Fast DDS 2.14 can spin for ever deleting a participant while remote endpoints are being removed, as
    when every node stops at once."""
    codes = {}
    for p in sorted(procs, key=lambda p: STOP_ORDER.index(p.name) if p.name in STOP_ORDER else 1):
        p.stop()
        codes[p.name] = p.wait(time.monotonic() + GRACE_S)
    return {p.name: codes[p.name] for p in procs}


def supervise(procs: list, duration: float, stop: threading.Event, on_tick=None, ready=None,
              prepare_timeout: float = 0.0, on_stop=None) -> int:
    """Run until ``duration`` s pass (0 = until ``stop`` is set, e.g. by Ctrl-C) or a node dies; then stop
    them all (``on_stop()`` first, if given). With ``ready`` (a callable), the duration counts from when
    ready() first holds, waiting up to ``prepare_timeout`` s for it (e.g. a controller that compiles its
    solver before commanding).
    Returns 0 if every node ran until asked to stop and exited cleanly; the exit code of the first node that
    died, when it gave one (2: a refused start-up); else 1.
    """
    start_time, began = time.monotonic(), ready is None
    dead, timed_out = [], False
    try:
        while not stop.is_set():
            dead = [p for p in procs if p.died()]
            now = time.monotonic()
            if not began and ready():
                began, start_time = True, now
            if not began and now - start_time > prepare_timeout:
                print(f'[launch] no non-zero command from the controller within {prepare_timeout:.0f} s; stopping',
                      file=sys.stderr)
                timed_out = True
                break
            if dead or (began and duration > 0 and now - start_time >= duration):
                break
            if on_tick:
                on_tick()
            stop.wait(0.1)
    finally:
        if on_stop:
            on_stop()
        codes = stop_all(procs)
    for p in dead:
        print(f'[launch] {p.name} died with exit code {codes[p.name]}', file=sys.stderr)
    # A node still starting up (before its runner took over SIGINT) ends by the SIGINT it was sent: a stop as
    # asked, not a fault.
    unclean = {n: c for n, c in codes.items() if c not in (0, -signal.SIGINT)}
    if unclean and not dead:
        print(f'[launch] unclean exit: {unclean}', file=sys.stderr)
    given = [codes[p.name] for p in dead if codes[p.name] and codes[p.name] > 0]
    return given[0] if given else 1 if dead or unclean or timed_out else 0
