"""DedicatedSubscription (nmpc_ros/nodes/dedicated.py), nmpc_node's state path: messages reach its callback
on its own thread and never through the node's executor, in order, and ``close`` stops the thread."""
import threading
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import Float64

from nmpc_ros.nodes.dedicated import DedicatedSubscription


def test_a_dedicated_subscription_is_served_by_its_thread_not_the_executor():
    context = rclpy.Context()
    rclpy.init(context=context)
    node = Node('dedicated_test', context=context)
    executor = SingleThreadedExecutor(context=context)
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
        node.destroy_node()
        rclpy.shutdown(context=context)
