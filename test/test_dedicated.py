"""DedicatedSubscription (nmpc_ros/nodes/dedicated.py), nmpc_node's state path: messages reach its callback
on its own thread and never through the node's executor, in order, and ``close`` stops the thread."""
import threading
import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import Float64

from nmpc_ros.nodes.dedicated import DedicatedSubscription


@pytest.fixture
def node():
    """A node in a context of its own."""
    context = rclpy.Context()
    rclpy.init(context=context)
    node = Node('dedicated_test', context=context)
    yield node
    node.destroy_node()
    rclpy.shutdown(context=context)


def test_a_dedicated_subscription_is_served_by_its_thread_not_the_executor(node):
    executor = SingleThreadedExecutor(context=node.context)
    try:
        got = []
        sub = DedicatedSubscription(node, Float64, 'dedicated_test', lambda m: got.append(
            (m.data, threading.current_thread().name)), 100, 'dedicated_test_thread')
        pub = node.create_publisher(Float64, 'dedicated_test', 100)
        executor.add_node(node)
        deadline, k = time.monotonic() + 20.0, 0
        while len(got) < 20 and time.monotonic() < deadline:
            pub.publish(Float64(data=float(k)))
            k += 1
            executor.spin_once(timeout_sec=0.02)  # the executor spins meanwhile: it must take none of them
        assert len(got) >= 20 and {name for _, name in got} == {'dedicated_test_thread'}
        values = [v for v, _ in got]
        assert values == [values[0] + i for i in range(len(values))]  # in order, none taken by the executor
        assert sub.close(1.0) and not sub.thread.is_alive()
    finally:
        executor.shutdown()


def test_a_callback_that_waited_for_its_lock_gets_the_newest_message(node):
    """Messages at 100 Hz (depth 1) while another thread holds the callback's lock for 0.3 s (nmpc_node: an
    executor callback building a plan's TVLQR gains): the first message after the wait is the newest one, not
    one taken before it (over DDS the lander's plan time then began at a state 0.25 s old: it landed hard)."""
    lock, got, sent = threading.Lock(), [], []
    sub = DedicatedSubscription(node, Float64, 'dedicated_lock_test', lambda m: got.append(m.data), 1,
                                'dedicated_lock_test_thread', lock)
    pub = node.create_publisher(Float64, 'dedicated_lock_test', 10)

    def publish():
        sent.append(float(len(sent)))
        pub.publish(Float64(data=sent[-1]))
        time.sleep(0.01)
    deadline = time.monotonic() + 20.0
    while not got and time.monotonic() < deadline:
        publish()
    with lock:  # the thread waits for it, with a message to take since the first one sent here
        before, held = len(got), time.monotonic() + 0.3
        while time.monotonic() < held:
            publish()
        newest = sent[-1]
    deadline = time.monotonic() + 5.0
    while len(got) == before and time.monotonic() < deadline:
        time.sleep(0.01)
    assert sub.close(1.0)
    assert len(got) > before and got[before] >= newest - 2, (got[before:], newest)
