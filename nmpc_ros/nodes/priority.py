"""The scheduling priority (Linux nice) of a node's threads and of the processes they start.

On a busy machine the kernel shares a CPU between the control step (or its solver process) and any other
runnable task in slices: a 5 ms solve beside a busy-looping process took 10-20 ms. A lower nice value gives
the node's tasks the larger share and the earlier wake-up. Below 0 it needs CAP_SYS_NICE or an RLIMIT_NICE
that allows it (e.g. ``@realtime - nice -10`` in /etc/security/limits.conf).
"""
import os
from typing import Optional

THREADS = '/proc/self/task'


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
