"""Test session set-up: a private ROS domain on loopback (held by no other test session, and with no other
process's node heard in it), set before the first node.

Every child process (nodes, the CLI, colcon) inherits this environment, so they all share the test
session's domain and nothing else on the machine hears them.
"""
import fcntl
import os
import sys
import tempfile
import time
import warnings

# Domain ids whose DDS ports stay clear of Linux's ephemeral range; 0 (the default) and 17 (`make run`)
# are left to users.
DOMAIN_IDS = [d for d in range(1, 102) if d != 17] + list(range(215, 233))
_held_locks = []


PROBE_S = 1.0   # [s] a domain is listened to this long for nodes of processes that are not tests'


def claim_domain_id() -> int:
    """A domain id that no other test session on this machine holds (a file lock kept until exit) and in
    which no other process's node is heard (someone working in that domain by hand)."""
    start = os.getpid() % len(DOMAIN_IDS)
    for k in range(len(DOMAIN_IDS)):
        domain = DOMAIN_IDS[(start + k) % len(DOMAIN_IDS)]
        lock = open(os.path.join(tempfile.gettempdir(), f'nmpc_ros_test_domain_{domain}.lock'), 'w')
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.close()
            continue
        others = heard_in(domain)
        if others:
            print(f'[conftest] ROS domain {domain} has nodes of other processes ({", ".join(others[:3])}): '
                  'using another', file=sys.stderr)
            lock.close()
            continue
        _held_locks.append(lock)
        return domain
    raise RuntimeError('every ROS domain id is held by another test session or in use')


def heard_in(domain: int, wait: float = PROBE_S) -> list:
    """Names of the nodes that discovery finds in ROS domain ``domain`` within ``wait`` s."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    with warnings.catch_warnings():   # (the first node imports lark, deprecated stdlib modules and all)
        warnings.simplefilter('ignore', DeprecationWarning)
        node = rclpy.create_node('nmpc_ros_domain_probe', context=context)
    try:
        end, others = time.monotonic() + wait, []
        while time.monotonic() < end and not others:
            others = [n for n in node.get_node_names() if n != node.get_name()]
            time.sleep(0.05)
        return others
    finally:   # (its participant leaves the domain now, not at garbage collection)
        node.destroy_node()
        context.try_shutdown()
        context.destroy()


os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
os.environ['AMENT_PREFIX_PATH'] = sys.prefix
os.environ['PYTHONUNBUFFERED'] = '1'
os.environ.setdefault('MUJOCO_GL', 'egl')  # off-screen rendering, chosen when mujoco is imported

import pytest  # noqa: E402

from nmpc_ros import dds  # noqa: E402  (the installed package; imports no ROS)

dds.apply(os.environ)  # every test process and child on the loopback-only profile (config/dds)
os.environ['ROS_DOMAIN_ID'] = str(claim_domain_id())   # (its probe listens with that profile)

import rosproc  # noqa: E402  (imports rclpy, so only after the environment is set)


@pytest.fixture(scope='session')
def ros():
    """The test process's own ROS node (rosproc.RosClient), for the whole session."""
    client = rosproc.RosClient()
    yield client
    client.close()


@pytest.fixture(autouse=True, scope='module')
def _fresh_publishers(ros):
    """After each test module, the session client's publishers go (see RosClient.drop_publishers)."""
    yield
    ros.drop_publishers()


@pytest.fixture
def spawn():
    """Start child processes (rosproc.Process arguments); at teardown those still running are stopped, with
    any nodes they left behind (see Process.track_children)."""
    procs = []

    def start(*args, **kwargs):
        procs.append(rosproc.Process(*args, **kwargs))
        return procs[-1]

    yield start
    for p in procs:
        p.stop()


def pytest_configure(config):
    config.addinivalue_line('markers', 'slow: the longest acceptance tests, left to `make test-slow` (CI runs '
                                       'both tiers) so that `make test` stays under ten minutes')
    # lark (used by the rosidl parser inside rclpy) imports modules Python 3.11 deprecates.
    config.addinivalue_line('filterwarnings', 'ignore:module .sre_:DeprecationWarning:lark')


def pytest_terminal_summary(terminalreporter):
    """Print the figures tests recorded with ``record_property('figure', text)``."""
    figures = [value for reports in terminalreporter.stats.values() for r in reports
               if getattr(r, 'when', None) == 'call' for name, value in getattr(r, 'user_properties', ())
               if name == 'figure']
    if figures:
        terminalreporter.section('figures')
        for text in figures:
            terminalreporter.write_line(text)
