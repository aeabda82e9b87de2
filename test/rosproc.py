"""Shared helpers of the integration tests: child processes, and a ROS node in the test process.

Children inherit the test session's environment (conftest.py sets the ROS domain) and run the venv's
installed executables. They are stopped by PID only: SIGINT first, then SIGTERM, then SIGKILL.
"""
import contextlib
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import rclpy
from rcl_interfaces.srv import GetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python as parameter_value_from

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
CARTPOLE_YAML = REPO / 'config' / 'cartpole.yaml'
QUERY_RESEND_S = 10.0  # [s] a plan query unanswered this long is sent again (RosClient.call's resend; longer
#                        than the plans the tests ask for, so that a slow answer is not asked for twice)


def node_argv(executable, params_file=None, params=None, *ros_args) -> list:
    """argv of a node: ``executable`` (a venv script name or a path), ``--ros-args``, params file, ``-p``s."""
    exe = Path(executable) if os.sep in str(executable) else BIN / executable
    argv = [exe, '--ros-args']
    if params_file:
        argv += ['--params-file', params_file]
    for name, value in (params or {}).items():
        argv += ['-p', f'{name}:={value}']
    return [str(a) for a in argv + list(ros_args)]


def cli(*args) -> list:
    """argv of the venv's ``nmpc-ros`` command."""
    return [str(BIN / 'nmpc-ros')] + [str(a) for a in args]


def run(argv, timeout=60.0, **kwargs) -> subprocess.CompletedProcess:
    """Run ``argv`` to completion, stdout and stderr captured as text."""
    return subprocess.run(argv, capture_output=True, text=True, stdin=subprocess.DEVNULL, timeout=timeout, **kwargs)


class Process:
    """A child process whose stdout and stderr are collected together, line by line."""

    def __init__(self, argv, env=None, cwd=None):
        self.argv = [str(a) for a in argv]
        self.proc = subprocess.Popen(self.argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, text=True, bufsize=1, env=env, cwd=cwd)
        self._lines, self._eof = [], False
        self._children = {}          # pid -> start time, see track_children()
        self._changed = threading.Condition()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def __repr__(self):
        return f'{Path(self.argv[0]).name} (pid {self.pid})'

    def _read(self):
        for line in self.proc.stdout:
            with self._changed:
                self._lines.append(line)
                self._changed.notify_all()
        with self._changed:
            self._eof = True
            self._changed.notify_all()

    @property
    def pid(self) -> int:
        return self.proc.pid

    @property
    def output(self) -> str:
        with self._changed:
            return ''.join(self._lines)

    def has_output(self, pattern, since=0) -> bool:
        """True if the regex ``pattern`` occurs in the output after its first ``since`` characters."""
        return re.search(pattern, self.output[since:]) is not None

    def wait_for_output(self, pattern, timeout=10.0, since=0) -> re.Match:
        """The first match of the regex ``pattern`` in the output after ``since`` characters; fails after
        ``timeout`` s or when the output ends."""
        regex, deadline = re.compile(pattern), time.monotonic() + timeout
        with self._changed:
            while True:
                match = regex.search(''.join(self._lines)[since:])
                remaining = deadline - time.monotonic()
                if match or remaining <= 0 or self._eof:
                    break
                self._changed.wait(remaining)
        assert match, f'no {pattern!r} in the output of {self}:\n{self.output}'
        return match

    def wait(self, timeout=30.0) -> int:
        """The exit code once the process ends by itself; fails if it still runs after ``timeout`` s."""
        try:
            code = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            raise AssertionError(f'{self} still running after {timeout} s:\n{self.output}') from None
        self._reader.join(2.0)
        return code

    def interrupt(self, timeout=10.0) -> int:
        """Ctrl-C: send SIGINT and return the exit code; fails if the process still runs after ``timeout`` s."""
        self.proc.send_signal(signal.SIGINT)
        return self.wait(timeout)

    def track_children(self) -> list:
        """PIDs of the process's children now; remembered, so that stop() also ends any it leaves behind."""
        now = children(self.pid)
        for pid in now:
            self._children.setdefault(pid, start_time(pid))
        return now

    def stop(self, timeout=10.0) -> int:
        """Stop by PID (SIGINT; SIGTERM, then SIGKILL, each after ``timeout`` s); returns the exit code.

        Children seen by track_children() that outlive the process are stopped the same way.
        """
        if self.proc.poll() is None:
            self.track_children()
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if self.proc.poll() is not None:
                break
            self.proc.send_signal(sig)
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.proc.wait(timeout)
        code = self.proc.wait()
        for pid, started in self._children.items():
            stop_pid(pid, started, timeout)
        self._reader.join(2.0)
        return code


@contextlib.contextmanager
def running(argv, **kwargs):
    """A Process for the with-block, stopped at its end."""
    p = Process(argv, **kwargs)
    try:
        yield p
    finally:
        p.stop()


def children(pid: int) -> list:
    """PIDs of the live child processes of ``pid`` (from /proc; none once ``pid`` is gone)."""
    found = []
    with contextlib.suppress(FileNotFoundError):
        for task in Path(f'/proc/{pid}/task').iterdir():
            with contextlib.suppress(FileNotFoundError):
                found += [int(c) for c in (task / 'children').read_text().split()]
    return found


def _stat(pid: int):
    """The fields of /proc/PID/stat after the command name (state first), or None if there is no such process."""
    try:
        return Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except FileNotFoundError:
        return None


def alive(pid: int, started=None) -> bool:
    """True if ``pid`` is a running (not zombie) process, and, given ``started``, the one started then."""
    stat = _stat(pid)
    return bool(stat) and stat[0] != 'Z' and (started is None or stat[19] == started)


def start_time(pid: int):
    """The start time of process ``pid`` (clock ticks since boot, as text), to tell it from a reused PID."""
    stat = _stat(pid)
    return stat[19] if stat else None


def stop_pid(pid: int, started, timeout=10.0):
    """Stop a process that is not our child (a node its launcher left behind): SIGINT, SIGTERM, SIGKILL."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        if not alive(pid, started):
            return
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, sig)
        deadline = time.monotonic() + timeout
        while alive(pid, started) and time.monotonic() < deadline:
            time.sleep(0.05)


class RosClient:
    """A ROS node (``name``; test_PID by default) in a context of its own in the test process, spun only inside
    the helpers below."""

    def __init__(self, name=None):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = Node(name or f'test_{os.getpid()}', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._publishers = {}

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)

    def spin_until(self, condition, timeout=10.0, every=None, period=0.02) -> bool:
        """Spin until ``condition()`` is true (returns True) or ``timeout`` s pass (returns False).

        every: called every ``period`` s meanwhile (e.g. to keep publishing a command).
        """
        deadline = time.monotonic() + timeout
        next_tick = time.monotonic()
        while not condition():
            now = time.monotonic()
            if now >= deadline:
                return False
            if every and now >= next_tick:
                every()
                next_tick = now + period
            self.executor.spin_once(timeout_sec=0.005)
        return True

    def spin_for(self, seconds, every=None, period=0.02):
        """Spin for ``seconds``, calling ``every()`` each ``period`` s."""
        self.spin_until(lambda: False, seconds, every, period)

    @contextlib.contextmanager
    def record(self, msg_type, topic, where=None):
        """A list of (arrival time [s, monotonic], message) that fills while the with-block spins.

        where: keep only the messages for which ``where(msg)`` holds.
        """
        got = []

        def keep(msg):
            if where is None or where(msg):
                got.append((time.monotonic(), msg))

        sub = self.node.create_subscription(msg_type, topic, keep, 10)
        try:
            yield got
        finally:
            self.node.destroy_subscription(sub)

    def messages(self, msg_type, topic, count, timeout=10.0, where=None) -> list:
        """The next ``count`` messages on ``topic`` for which ``where(msg)`` holds; fails after ``timeout`` s."""
        with self.record(msg_type, topic, where) as got:
            self.spin_until(lambda: len(got) >= count, timeout)
        assert len(got) >= count, f'{len(got)} of {count} messages on {topic} within {timeout} s'
        return [m for _, m in got[:count]]

    def drop_publishers(self):
        """Destroy the publishers ``publisher`` made (a leftover publisher on a command topic would look
        like a second controller to the next test's nodes)."""
        for pub in self._publishers.values():
            self.node.destroy_publisher(pub)
        self._publishers.clear()

    def publisher(self, msg_type, topic, timeout=10.0):
        """A publisher on ``topic``, returned once a subscriber has matched it."""
        pub = self._publishers.get((msg_type, topic))
        if pub is None:
            pub = self._publishers[(msg_type, topic)] = self.node.create_publisher(msg_type, topic, 10)
        assert self.spin_until(lambda: pub.get_subscription_count() > 0, timeout), f'no subscriber on {topic}'
        return pub

    def call(self, srv_type, name, request=None, timeout=10.0, resend=None):
        """Call the service ``name`` once it is available; returns the response.

        resend: for a query (idempotent), send the request again every ``resend`` s until one is answered
        within ``timeout``: a server that the graph still lists shortly after its process was killed, before
        the new one's came up, makes the first request go to nobody; and a server that answers before it has
        matched this new client's response reader has its answer dropped by rmw_fastrtps after 100 ms
        ("client will not receive response"; a fast refusal on a busy machine: a fresh-clone CI lost one)."""
        client = self.node.create_client(srv_type, name)
        request = request or srv_type.Request()
        try:
            assert self.spin_until(client.service_is_ready, timeout), f'service {name} not available'
            deadline = time.monotonic() + timeout
            while True:
                future = client.call_async(request)
                wait = deadline - time.monotonic() if resend is None else min(resend, deadline - time.monotonic())
                if self.spin_until(future.done, max(wait, 0.0)):
                    return future.result()
                client.remove_pending_request(future)
                assert time.monotonic() < deadline, f'no response from {name} within {timeout} s'
        finally:
            self.node.destroy_client(client)

    def parameters(self, node, names, timeout=10.0) -> dict:
        """{name: value} of the running node ``node``'s parameters, read through its get_parameters service."""
        response = self.call(GetParameters, f'/{node}/get_parameters', GetParameters.Request(names=list(names)),
                             timeout)
        return dict(zip(names, (parameter_value_from(v) for v in response.values)))
