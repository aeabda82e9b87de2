"""Helpers over the ROS graph shared by the CLI commands: a short-lived node, discovery waits, types."""
import contextlib
import importlib
import os
import time

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions


def cli_node(name: str, context=None, namespace: str = '') -> Node:
    """A uniquely named node for one CLI invocation (rclpy must be initialized), in ``namespace``
    ('' = the default) for relative names."""
    return Node(f'nmpc_ros_{name}_{os.getpid()}', context=context, namespace=namespace or None)


@contextlib.contextmanager
def cli_session(name: str, namespace: str = ''):
    """rclpy initialized for one CLI command, yielding its node (``cli_node``); both end on leaving. SIGINT
    and SIGTERM stay Python's (a KeyboardInterrupt, see main): rclpy's would invalidate the context under
    a spin, which then fails with a traceback."""
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = cli_node(name, namespace=namespace)
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def spin_for(node: Node, seconds: float, until=lambda: False):
    """Spin ``node`` for up to ``seconds``, stopping early once ``until()`` is true."""
    end = time.monotonic() + seconds
    while time.monotonic() < end and not until():
        rclpy.spin_once(node, timeout_sec=0.05)


def topic_type(node: Node, topic: str, wait: float):
    """The type name ('pkg/msg/Name') of ``topic`` once it has a publisher, or None after ``wait`` s."""
    found = {}

    def look():
        for name, types in node.get_topic_names_and_types():
            if name == topic and node.count_publishers(topic) > 0:
                found['type'] = types[0]
        return bool(found)

    spin_for(node, wait, look)
    return found.get('type')


def message_class(type_name: str):
    """The Python class of a message type given as 'pkg/msg/Name'."""
    pkg, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def matching_qos(node: Node, topic: str) -> QoSProfile:
    """A subscription QoS that hears every current publisher: transient-local if any is, reliable unless
    all are best-effort."""
    infos = node.get_publishers_info_by_topic(topic)
    qos = QoSProfile(depth=10)
    if infos and all(i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for i in infos):
        qos.reliability = ReliabilityPolicy.BEST_EFFORT
    if any(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos):
        qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
    return qos


def to_plain(msg):
    """A ROS message as nested dicts, lists and Python scalars (field order kept)."""
    if hasattr(msg, 'get_fields_and_field_types'):
        return {f: to_plain(getattr(msg, f)) for f in msg.get_fields_and_field_types()}
    if isinstance(msg, (list, tuple)) or hasattr(msg, 'tolist'):
        return [to_plain(v) for v in (msg.tolist() if hasattr(msg, 'tolist') else msg)]
    if isinstance(msg, bytes):  # a byte field (rclpy: bytes of length 1, e.g. DiagnosticStatus.level) is a number
        return msg[0] if len(msg) == 1 else list(msg)
    return msg
