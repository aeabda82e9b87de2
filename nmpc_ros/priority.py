"""The scheduling priority (Linux nice) of a node's threads and of the processes they start.

On a busy machine the kernel shares a CPU between the node's tasks and any other runnable one in slices:
beside a process keeping a core busy, the cart-pole's fatrop solves took 11-18 ms median instead of 8, and
the simulator's states came in bursts after gaps of 0.3 s (a stale-state ERROR). A lower nice value gives
the node's tasks the larger share and the earlier wake-up. Below 0 it needs CAP_SYS_NICE or an RLIMIT_NICE
that allows it (e.g. ``@realtime - nice -10`` in /etc/security/limits.conf).

A nice value only weighs a task's share of a CPU against the others': at 200 Hz on 2 cores nmpc_node missed
27-54 deadlines a minute, 0-1 with its state thread under SCHED_FIFO (``set_realtime``; bench/nmpc_node_rate.py
--rate 200); its watchdog thread runs one priority higher. That needs CAP_SYS_NICE or an RLIMIT_RTPRIO that
allows it (``@realtime - rtprio 11`` for the default 10).
"""
import os
from typing import Optional

from .config import Param

THREADS = '/proc/self/task'
NICE = Param('nice', 'int', -10, 'scheduling priority (Linux nice, -20 ... 19) of the node\'s threads and the '
             'processes they start, set at start-up; below 0 needs CAP_SYS_NICE (else WARN, and the priority is '
             'kept); 0: keep it', lambda v: None if -20 <= v <= 19 else 'must be in -20 ... 19')
REALTIME = Param('realtime_priority', 'int', 10, 'SCHED_FIFO priority (1 ... 99) of the thread that takes the '
                 'states and publishes the commands, set when it starts, and one higher (at most 99) of the watchdog '
                 'thread (the threads and processes they start get the normal policy); needs CAP_SYS_NICE or an '
                 'RLIMIT_RTPRIO that allows it (else WARN, and the thread keeps its nice); 0: not asked',
                 lambda v: None if 0 <= v <= 99 else 'must be in 0 ... 99')


def set_priority(node, nice: int):
    """``renice(nice)`` for ``node``'s process, a refusal logged as a WARN (0: nothing is changed)."""
    refused = renice(nice) if nice else None
    if refused:
        node.get_logger().warn(refused)


def renice(nice: int) -> Optional[str]:
    """Set every thread of this process to ``nice`` (-20 … 19; threads and processes they start later
    inherit it). Returns None, or why it was refused (the threads then keep their priority)."""
    for tid in sorted(os.listdir(THREADS)):
        try:
            os.setpriority(os.PRIO_PROCESS, int(tid), nice)
        except ProcessLookupError:   # the thread ended meanwhile
            continue
        except PermissionError as e:
            return (f'nice {nice} refused ({e.strerror}: it needs CAP_SYS_NICE or an RLIMIT_NICE that allows it); '
                    f'running at nice {os.getpriority(os.PRIO_PROCESS, 0)}, set nice: 0 to not ask')
    return None


def set_realtime(priority: int, thread: str = 'state thread') -> Optional[str]:
    """Run the calling thread (named ``thread`` in the refusal) under SCHED_FIFO at ``priority`` (1 … 99);
    threads and processes it starts later get the normal policy (SCHED_RESET_ON_FORK; a nice below 0
    becomes 0). Returns None, or why it was refused (the thread then keeps its policy and nice)."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, os.sched_param(priority))
    except PermissionError as e:
        return (f'{thread}: SCHED_FIFO priority {priority} refused ({e.strerror}: it needs CAP_SYS_NICE or an '
                f'RLIMIT_RTPRIO that allows it, and real-time time in its cgroup, e.g. a container\'s '
                f'cpu.rt_runtime_us); it runs at nice {os.getpriority(os.PRIO_PROCESS, 0)}, set realtime_priority: 0 '
                'to not ask')
    return None
