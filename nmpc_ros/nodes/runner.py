"""The common ``main`` of every node: init, spin, clean exit on Ctrl-C/SIGTERM, exit code 2 on bad start-up.

rclpy's own signal handler would shut the context down while callbacks and node threads still run (their
publishes then fail), and raising KeyboardInterrupt from a handler can land inside rclpy or a solver.
Instead SIGINT and SIGTERM only set a flag; the spin loop, which wakes at least every SIGNAL_POLL_S,
sees it and stops the node in order: its threads (``close``), the executor, the node, the context.
"""
import os
import signal
import sys
import threading
import traceback

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from .. import dds

SIGNAL_POLL_S = 0.1


def run(make_node, args=None, threads: int = 1) -> int:
    """Build the node with ``make_node()`` and spin it until SIGINT/SIGTERM; returns the exit code.

    threads > 1 spins a MultiThreadedExecutor (for nodes whose long callbacks must not block the rest;
    give those callbacks a reentrant group: a blocked mutually exclusive one makes that executor spin hot).
    A ValueError (ParameterError included) or FileNotFoundError while building the node is a refused
    start-up: its message goes to stderr and the exit code is 2. A callback that raises while the node
    runs (ours, or rclpy's, e.g. an invalid lifecycle transition) is logged as ERROR; the node runs on.
    """
    stop = threading.Event()
    dds.apply(os.environ)  # loopback-only DDS unless the user chose otherwise (nmpc_ros.dds)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    try:
        node = make_node()
    except (ValueError, FileNotFoundError) as e:
        print(f'[FATAL] {e}', file=sys.stderr, flush=True)
        rclpy.try_shutdown()
        return 2
    executor = MultiThreadedExecutor(num_threads=threads) if threads > 1 else SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not stop.is_set() and rclpy.ok():
            try:
                executor.spin_once(timeout_sec=SIGNAL_POLL_S)
            except (ExternalShutdownException, KeyboardInterrupt):
                raise
            except Exception:  # a callback that raised (ours, or rclpy's own: an invalid lifecycle transition)
                node.get_logger().error(f'a callback failed; the node keeps running:\n{traceback.format_exc()}')
    except ExternalShutdownException:
        pass
    finally:
        if hasattr(node, 'close'):  # nodes with threads of their own stop them first
            node.close()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main_for(make_node, threads: int = 1):
    """A console-script entry point for ``make_node`` (a node class; an optional ``close()`` stops its threads)."""
    return lambda: sys.exit(run(make_node, sys.argv, threads))
