"""The common ``main`` of every node: init, spin, clean exit on Ctrl-C/SIGTERM, exit code 2 on bad start-up.

rclpy's own signal handler would shut the context down while callbacks and node threads still run (their
publishes then fail), and raising KeyboardInterrupt from a handler can land inside rclpy or a solver.
Instead SIGINT and SIGTERM only set a flag; the spin loop, which wakes at least every SIGNAL_POLL_S,
sees it and stops the node in order: its long callbacks (``interrupt``, then their answers go out while it
is ``answering``, ANSWERS_S at most), its threads (``close``), the
executor, the node, the context (these three within MIDDLEWARE_STOP_S, else exit code 1). The process then
ends without the interpreter's finalization (``exit_now``).

A callback that does not return (a solve stuck in C code) would keep that loop from ever seeing the flag,
and Python runs signal handlers only in the main thread, between bytecodes: so the signal also wakes a
thread of its own (through ``signal.set_wakeup_fd``, written by the C-level handler at once), which gives
the main loop STOP_GRACE_S to begin the orderly stop and otherwise stops the node itself (``interrupt``,
``close``, node, context) and exits with code 1. A node still being built (its constructor, or a lifecycle
configure while its ``building`` is true) is not cut short: the main thread stops it once that returns.
"""
import ctypes
import faulthandler
import gc
import os
import re
import signal
import sys
import threading
import time
import traceback

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from .. import dds

SIGNAL_POLL_S = 0.1
STOP_GRACE_S = 0.8   # [s] after SIGINT/SIGTERM, an orderly stop not done by then is cut short (exit code 1)
MIDDLEWARE_STOP_S = 2.0  # [s] the executor's, node's and context's teardown; past it, exit code 1
ANSWERS_S = 2.0   # [s] at a stop, the longest the executor still runs for the answers of interrupted callbacks
ANSWER_FLUSH_S = 0.2   # [s] ... after the last of them has returned (an action's result is sent by a task)


def run(make_node, args=None, threads: int = 1) -> int:
    """Build the node with ``make_node()`` and spin it until SIGINT/SIGTERM; returns the exit code.

    threads > 1 spins a MultiThreadedExecutor (for nodes whose long callbacks must not block the rest;
    give those callbacks a reentrant group: a blocked mutually exclusive one makes that executor spin hot).
    --ros-args that rcl cannot parse, or a ValueError (ParameterError included) or FileNotFoundError while
    building the node, is a refused start-up: its message goes to stderr and the exit code is 2. A callback that raises while the node
    runs (ours, or rclpy's, e.g. an invalid lifecycle transition) is logged as ERROR; the node runs on.
    """
    stop, finishing, built, claim = threading.Event(), threading.Event(), [], threading.Lock()
    dds.apply(os.environ)  # loopback-only DDS unless the user chose otherwise (nmpc_ros.dds)
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RuntimeError as e:   # rcl's refusal of the --ros-args (RCLError): said without its C source lines
        if 'Failed to parse' not in str(e) and "Couldn't parse" not in str(e):
            raise
        print(f'[FATAL] invalid ROS arguments: {rcl_reason(e)}', file=sys.stderr, flush=True)
        return 2
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    wake_read, wake_write = os.pipe()
    os.set_blocking(wake_write, False)
    signal.set_wakeup_fd(wake_write)
    threading.Thread(target=_stop_if_stuck, args=(wake_read, stop, finishing, built, claim), name='runner_stop',
                     daemon=True).start()
    try:
        node = make_node()
    except (ValueError, FileNotFoundError) as e:
        print(f'[FATAL] {e}', file=sys.stderr, flush=True)
        node = None
    if node is None:  # the half-built node, collected now: its participant deleted within the bound
        _bounded(gc.collect, rclpy.try_shutdown)
        return 2
    built.append(node)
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
        finishing.set()
        if not claim.acquire(blocking=False):  # runner_stop has taken the stop over: it ends the process
            threading.Event().wait()
        if hasattr(node, 'interrupt'):  # nodes whose callbacks can run long (a solve) end them first
            try:
                node.interrupt()
            except Exception:   # the stop goes on without it
                node.get_logger().error(f'interrupting its callbacks failed:\n{traceback.format_exc()}')
            _answer(executor, node)
        _drain(executor)
        try:
            if hasattr(node, 'close'):  # nodes with threads of their own stop them first
                node.close()
        finally:
            _bounded(executor.shutdown, node.destroy_node, rclpy.try_shutdown)  # (the participant goes here)
    return 0


def rcl_reason(error: RuntimeError) -> str:
    """rcl's message without its source locations (', at /project/src/rcl/arguments.c:352'), with the form a
    parameter rule takes when it is one that rcl could not parse."""
    reason = re.sub(r', at \S+:\d+', '', str(error)).removeprefix('failed to initialize rcl: ')
    if 'parameter override rule' in reason:
        reason += ' (a parameter is -p name:=value, or -p node_name:name:=value for one node; the value is YAML)'
    return reason


def _answer(executor, node):
    """Spin ``executor`` while ``node.answering()`` (its interrupted callbacks have not returned yet) and
    ANSWER_FLUSH_S after, ANSWERS_S at most: an action's result goes to its client in an executor task once its
    callback has returned, so without it a goal stopped by the node's stop never got its result. Requests
    that come meanwhile are answered too (a stopping node refuses them)."""
    answering = getattr(node, 'answering', None)
    if answering is None or not answering():
        return
    end, flushed = time.monotonic() + ANSWERS_S, None
    while time.monotonic() < (flushed or end):
        if flushed is None and not answering():
            flushed = min(end, time.monotonic() + ANSWER_FLUSH_S)
        executor.spin_once(timeout_sec=0.02)


def _drain(executor):
    """Let a MultiThreadedExecutor's queued callbacks finish before anything is destroyed. rclpy 7.1.6's
    Executor.shutdown sets its shutdown flag before it tests it, so it never waits for them: a callback still
    queued ran after the executor's guard condition was destroyed and failed, printed at exit as "The
    following exception was never retrieved: cannot use Destroyable because destruction was requested"."""
    if isinstance(executor, MultiThreadedExecutor):
        executor._executor.shutdown(wait=True)  # its thread pool (no public way to wait for it)


def _bounded(*steps):
    """Run ``steps`` (the middleware's teardown: DDS entities, the participant, the context) within
    MIDDLEWARE_STOP_S, bounded through faulthandler, whose timer is a C thread: Fast DDS 2.14 can spin for
    ever in a participant's deletion (its listener's removal, while remote endpoints go at the same time),
    inside a call that holds the GIL. Past the bound, the threads' stacks go to stderr after "Timeout" and
    the process exits with code 1."""
    faulthandler.dump_traceback_later(MIDDLEWARE_STOP_S, exit=True)
    try:
        for step in steps:
            step()
    finally:
        faulthandler.cancel_dump_traceback_later()


def _stop_if_stuck(wake_read: int, stop: threading.Event, finishing: threading.Event, built: list,
                   claim: threading.Lock):
    """Wait for SIGINT/SIGTERM (their numbers arrive on ``wake_read``) and give the main thread STOP_GRACE_S
    to stop the node (``finishing`` is set when it has begun to). If it has not begun, the node is stopped
    from here (``interrupt``, ``close``, the node, the context) and the process exits with code 1; while
    the node is still being built (``built`` empty, or its ``building`` true: e.g. a solver compiling in a
    lifecycle configure) the main thread keeps its chance. Whichever takes ``claim`` first stops the node:
    the main thread, if its callback returns after that, waits for this thread to end the process."""
    while os.read(wake_read, 1)[0] not in (signal.SIGINT, signal.SIGTERM):
        pass
    stop.set()  # (the Python-level handler has not run if the main thread is stuck in C code)
    while not finishing.wait(STOP_GRACE_S):
        if built and not getattr(built[0], 'building', False):
            break
    else:
        return  # the main thread stops the node (its middleware's teardown bounded by _bounded)
    if not claim.acquire(blocking=False):
        return  # (it has just begun)
    print(f'[nmpc_ros] a callback has not returned {STOP_GRACE_S:g} s after the signal: stopping the node '
          'without it, exit code 1', file=sys.stderr, flush=True)
    faulthandler.dump_traceback_later(2 * STOP_GRACE_S, exit=True)  # (a teardown stuck holding the GIL)
    teardown = threading.Thread(target=_teardown, args=(built[0],), daemon=True)
    teardown.start()
    teardown.join(STOP_GRACE_S)
    os._exit(1)


def _teardown(node):
    """What the main thread's ``finally`` does, for a node whose main thread is stuck in a callback."""
    for part in ('interrupt', 'close', 'destroy_node'):
        try:
            getattr(node, part, lambda: None)()
        except Exception as e:  # a half-stopped node: go on to the rest
            print(f'[nmpc_ros] {part} failed: {e}', file=sys.stderr, flush=True)
    rclpy.try_shutdown()


def main_for(make_node, threads: int = 1):
    """A console-script entry point for ``make_node`` (a node class; an optional ``interrupt()`` ends its
    long-running callbacks, an optional ``close()`` stops its threads). However run() ends, the process ends
    by ``exit_now`` (an exception: its traceback, exit code 1)."""
    def main():
        try:
            code = run(make_node, sys.argv, threads)
        except SystemExit as e:
            code = e.code if isinstance(e.code, int) else int(e.code is not None)
        except BaseException:
            traceback.print_exc()
            code = 1
        exit_now(code)
    return main


def exit_now(code: int):
    """End the process with ``code`` once Python's and C's standard streams are flushed, without the
    interpreter's finalization. run() has stopped the node, its threads and the middleware; what the
    finalization would still do (collect the rest, run the DDS library's static destructors) comes after
    Python has put the default signal handlers back, so a hang there ends only by a kill (one CI run:
    nmpc_node, whose DDS participant was deleted there then, until the launcher's SIGTERM, exit code -15)."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe: nothing more to say
            pass
    ctypes.CDLL(None).fflush(None)  # (rcutils' console output goes through C stdio)
    os._exit(code)
