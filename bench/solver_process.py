"""Benchmark (issue 14): the cost per control step of solving in a child process (nmpc_ros/solver_process.py)
instead of in the controller's own. The cart-pole NMPC (config/cartpole.yaml: fatrop, JIT) closes the loop
on MuJoCo from hanging rest (swing-up and balancing) in-process, recording each solve's arguments; then
each recorded solve runs again in-process and through a SolverProcess, alternately. Printed: median / p95 /
max of both [ms], of the pure round trip (a child that returns its input), and a restart (kill, fork, the
first solve).

    python bench/solver_process.py [--steps 300]
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from bench import machine  # noqa: E402
from nmpc_ros import config, problems  # noqa: E402
from nmpc_ros.control import settings  # noqa: E402
from nmpc_ros.control.supervisor import ControlLoop  # noqa: E402
from nmpc_ros.solver_process import SolverProcess  # noqa: E402
from sim_node.sim import Simulator  # noqa: E402


class Recorded:
    """``function`` in-process, keeping every call's arguments."""

    def __init__(self, function):
        self.function, self.calls = function, []

    def __call__(self, **args):
        self.calls.append(args)
        return self.function(**args)

    def stats(self):
        return self.function.stats()


class Echo:
    def __call__(self, **args):
        return args

    def stats(self):
        return {}


def closed_loop_calls(steps: int):
    """(the solver's nlpsol, the arguments of its solves over ``steps`` control steps)."""
    p = settings.configured('cartpole')
    loop = ControlLoop(problems.model_of(p), p)
    solver = loop.nmpc.solver
    recorded = solver.solver = Recorded(solver.solver.function)
    sim_p = config.node_values(config.robot_file('cartpole'), 'sim_node')
    sim = Simulator(config.resolve(p['mjcf']), sim_p['initial_qpos'], sim_p['initial_qvel'])
    ticks = int(round(loop.period / sim.timestep))
    for _ in range(steps):
        s = sim.state()
        sim.set_command(loop.step(s.t, np.concatenate([s.position, s.velocity]), 0.0, s.t).u)
        sim.step(ticks)
    return recorded.function, recorded.calls


def timed(f, **args) -> float:
    start = time.perf_counter()
    f(**args)
    return 1e3 * (time.perf_counter() - start)


def row(name, v):
    v = np.asarray(v)
    print(f'{name:>28}: median {np.median(v):7.3f}  p95 {np.percentile(v, 95):7.3f}  max {v.max():7.3f} ms')


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--steps', type=int, default=300, help='control steps of the closed loop (default 300)')
    args = ap.parse_args()
    print(f'at start: {machine.state()}')
    function, calls = closed_loop_calls(args.steps)
    child, echo = SolverProcess(function, 10.0), SolverProcess(Echo(), 10.0)
    child(**calls[0])
    echo(**calls[0])
    inside, outside, trip = [], [], []
    for k, a in enumerate(calls):
        pair = [(inside, function), (outside, child)]
        for out, f in pair if k % 2 else pair[::-1]:
            out.append(timed(f, **a))
        trip.append(timed(echo, **a))
    print(f'{len(calls)} solves of the cart-pole NMPC (fatrop, JIT); at end: {machine.state()}')
    row('in-process', inside)
    row('in a SolverProcess', outside)
    row('difference (per solve)', np.subtract(outside, inside))
    row('round trip alone (echo)', trip)
    child.close()
    row('restart: fork + first solve', [timed(child, **calls[0])])
    child.close()
    echo.close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
