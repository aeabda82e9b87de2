"""The nodes' console-script entry points. Until a node's runner installs its own signal handlers
(runner.run), Ctrl-C or SIGTERM would interrupt the imports, which take seconds on a loaded machine, with
a KeyboardInterrupt traceback; here a signal in that window ends the process at once and quietly (exit
code 0, as a running node that is stopped; nothing is running yet that would need stopping, and an
exception raised from the handler could land inside a library's import)."""
import importlib
import os
import signal


def _start(module: str):
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: os._exit(0))
    return importlib.import_module(module).main()


def sim_node():
    return _start('sim_node.node')


def nmpc_node():
    # numpy's OpenBLAS threads (set before numpy loads): the controller's matrices are small, and on a busy
    # machine its spinning threads made the 164x164 triangular solves of rti_split's preparation ~40x slower
    os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
    return _start('nmpc_ros.nodes.nmpc_node')


def planner_node():
    return _start('nmpc_ros.nodes.planner_node')
