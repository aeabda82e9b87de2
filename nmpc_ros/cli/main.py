"""``nmpc-ros``: topics, echo, launch (and plan) without the ``ros2`` command line."""
import argparse
import os
import signal
import sys

if not os.environ.get('DISPLAY'):  # off-screen rendering (--video) without a display: EGL, chosen before
    os.environ.setdefault('MUJOCO_GL', 'egl')  # mujoco is first imported
if not os.environ.get('AMENT_PREFIX_PATH'):  # the ament index of this installation (message definitions
    os.environ['AMENT_PREFIX_PATH'] = sys.prefix  # for bags, share/ files) when the shell has none

from .. import dds  # noqa: E402

dds.apply(os.environ)  # loopback-only DDS for this process and the nodes it starts, before rclpy loads

from rclpy.executors import ExternalShutdownException  # noqa: E402

from . import codegen, echo, launch, lqr_tree, plan, prepare, roa, topics
from .arguments import count, seconds


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='nmpc-ros', description=__doc__)
    sub = p.add_subparsers(dest='command', required=True)

    t = sub.add_parser('topics', help='list topics and their types')
    t.add_argument('--wait', type=seconds, default=2.0, help='discovery time [s] (default 2)')
    t.set_defaults(run=topics.run)

    e = sub.add_parser('echo', help='print the messages arriving on a topic')
    e.add_argument('topic')
    e.add_argument('--once', action='store_true', help='print one message and exit')
    e.add_argument('--count', type=count, default=0, help='print N messages and exit (0 = until Ctrl-C)')
    e.add_argument('--wait', type=seconds, default=10.0, help='how long to wait for a publisher [s]')
    e.add_argument('--timeout', type=seconds, default=0.0,
                   help='give up after this long [s], the wait for a publisher included (0 = never)')
    e.set_defaults(run=echo.run)

    launch.add_parser(sub)
    plan.add_parser(sub)
    prepare.add_parser(sub)
    roa.add_parser(sub)
    lqr_tree.add_parser(sub)
    codegen.add_parser(sub)
    return p


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    terminated = []

    def on_sigterm(*_):   # like Ctrl-C, a clean stop (launch has handlers of its own), but exit code 143
        terminated.append(True)
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, on_sigterm)
    try:
        return args.run(args)
    except (KeyboardInterrupt, ExternalShutdownException):
        return 128 + signal.SIGTERM if terminated else 0
    except (ValueError, FileNotFoundError, TimeoutError) as e:
        print(f'nmpc-ros: {e}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
