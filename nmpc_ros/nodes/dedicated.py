"""A subscription served by a thread of its own instead of the node's executor.

rclpy's executor rebuilds its wait set from every entity of the node on each spin (a lifecycle node has
about twenty: lifecycle and parameter services, timers, subscriptions) and dispatches in Python, all on the
path from a message to its callback. Here the subscription is in a callback group the executor never
takes from, and a thread waits on a wait set holding only it (and a guard condition that stops the thread),
takes each message and calls the callback. The callback runs on that thread, under the lock it shares with
the executor's callbacks: the message is taken once that lock is held, so a callback that waited for it (an
executor callback ran meanwhile) gets the newest message, not one that aged while it waited.

``dedicated_clock`` does the same for the /clock subscription of rclpy's TimeSource (use_sim_time), as
rclcpp's clock thread does: the clock then moves while an executor callback runs (a lifecycle configure),
and no /clock message (one per simulator tick) wakes the executor.
"""
import threading
import traceback

from rclpy.callback_groups import CallbackGroup
from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.time_source import CLOCK_TOPIC
from rosgraph_msgs.msg import Clock


class _NotByTheExecutor(CallbackGroup):
    """A callback group whose entities no executor waits for or runs."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


class DedicatedSubscription:
    """``node.create_subscription(msg_type, topic, callback, qos)`` served by the thread ``name``, the
    message taken and the callback run under ``lock`` (None: a lock of its own); an exception in the callback
    is logged as an ERROR and the thread goes on. ``setup`` (if given) runs first on the thread (e.g. its
    scheduling policy). ``close`` stops the thread."""

    def __init__(self, node, msg_type, topic: str, callback, qos, name: str, lock=None, setup=None):
        self.node, self.callback, self.setup = node, callback, setup
        self.lock = threading.Lock() if lock is None else lock
        self.sub = node.create_subscription(msg_type, topic, lambda _: None, qos, callback_group=_NotByTheExecutor())
        self.topic_name = self.sub.topic_name
        self.wake = GuardCondition(None, None, context=node.context)
        self.stopping = threading.Event()
        self.thread = threading.Thread(target=self._serve, name=name, daemon=True)
        self.thread.start()

    def _serve(self):
        if self.setup is not None:
            try:
                self.setup()
            except Exception:
                self.node.get_logger().error(f'{self.thread.name}: its setup failed; it serves without it:\n'
                                             f'{traceback.format_exc()}')
        wait_set = _rclpy.WaitSet(1, 1, 0, 0, 0, 0, self.node.context.handle)
        while not self.stopping.is_set():
            with self.sub.handle, self.wake.handle:
                wait_set.clear_entities()
                wait_set.add_subscription(self.sub.handle)
                wait_set.add_guard_condition(self.wake.handle)
                wait_set.wait(-1)
                ready = self.sub.handle.pointer in wait_set.get_ready_entities('subscription')
            if self.stopping.is_set() or not ready:
                continue
            with self.lock:  # before the take: taken after a wait, a message would be that wait old
                with self.sub.handle:
                    taken = self.sub.handle.take_message(self.sub.msg_type, self.sub.raw)
                if taken is None:
                    continue
                try:
                    self.callback(taken[0])
                except Exception:  # the node keeps running (runner.run does the same for the executor's callbacks)
                    self.node.get_logger().error(f'{self.thread.name} failed; it keeps running:\n'
                                                 f'{traceback.format_exc()}')

    def close(self, timeout: float) -> bool:
        """Stop the thread (before the node is destroyed); False if it is still in a callback after ``timeout`` s."""
        self.stopping.set()
        self.wake.trigger()
        self.thread.join(timeout)
        return not self.thread.is_alive()


def dedicated_clock(node, name: str):
    """With use_sim_time, the /clock subscription of ``node``'s TimeSource replaced by a DedicatedSubscription
    (thread ``name``) with the same QoS and callback; None without sim time. The node must then refuse
    use_sim_time changes: the TimeSource would make a subscription of its own again (through rclpy's private
    ``_time_source``; rclpy is pinned)."""
    source = node._time_source
    if source._clock_sub is None:
        return None
    qos = source._clock_sub.qos_profile
    node.destroy_subscription(source._clock_sub)
    source._clock_sub = None
    return DedicatedSubscription(node, Clock, CLOCK_TOPIC, source.clock_callback, qos, name)
