"""The common ``main`` of every node: init, spin, clean exit on Ctrl-C, exit code 2 on bad start-up input."""
import sys

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor


def run(make_node, args=None, threads: int = 2) -> int:
    """Build the node with ``make_node()`` and spin it until shutdown; returns the process exit code.

    A ValueError (ParameterError included) or FileNotFoundError while building the node is a refused
    start-up: its message goes to stderr and the exit code is 2.
    """
    rclpy.init(args=args)
    try:
        node = make_node()
    except (ValueError, FileNotFoundError) as e:
        print(f'[FATAL] {e}', file=sys.stderr, flush=True)
        rclpy.try_shutdown()
        return 2
    executor = MultiThreadedExecutor(num_threads=threads)
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.close()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main_for(make_node):
    """A console-script entry point for ``make_node`` (a node class with a ``close()`` method)."""
    return lambda: sys.exit(run(make_node, sys.argv))
