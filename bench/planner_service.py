"""Benchmark (issue 13, target 4): a plan request's service round trip against its solve time. planner_node
(config/cartpole.yaml's problem: Hermite-Simpson, N = 50) runs as a real process over DDS (loopback, a
private ROS domain), once per solver; this process calls ~/plan_trajectory with the empty request (the
configured problem) R times, one at a time, and reports the median and p95 of the round trip (call to
response, this process's clock), of the response's solve_time and of their difference: what a request
costs beyond its solve (DDS both ways, the request's checks, the response's and the displayed trajectory's
messages). The first request, sent once the node says it is ready (it builds the configured problem's
solver at start-up) and the server has had SETTLE_S to discover this client, is reported apart. The floors
are measured in the same run: a server that does no work and answers with a response of the same size,
spun as planner_node is (bench/peers/plan_echo.py), called the same way; once answering at once (back to
back) and once per solver after sleeping as long as that solver's median solve, reported as its solve
time (idle: both processes then sleep between a request and its answer, as with a real solve, and waking
them is part of the round trip; that is the floor a solver's "over" compares with).

    python bench/planner_service.py [--requests R] [--solvers ipopt fatrop fatrop+jit]

fatrop+jit: fatrop with the NLP's functions compiled (bench/trajopt.py's options), compiled into the cache
by this process first if missing, so that the node loads it at start-up.
"""
import argparse
import shlex
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench import machine, nmpc_node_rate as rate  # noqa: E402  (claims a private ROS domain on import)
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from nmpc_interfaces.srv import PlanTrajectory  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402

from bench.trajopt import JIT  # noqa: E402
from nmpc_ros import planner  # noqa: E402
from nmpc_ros.cli.processes import node_argv  # noqa: E402
from nmpc_ros.config import robot_file  # noqa: E402

SERVICE = '/planner_node/plan_trajectory'
VARIANTS = {'ipopt': {'solver': 'ipopt'}, 'fatrop': {'solver': 'fatrop'}, 'sqpmethod': {'solver': 'sqpmethod'},
            'fatrop+jit': {'solver': 'fatrop', **{f'solver_options.{k}': v for k, v in JIT.items()}}}
TARGET_S = 2e-3  # round trip above the solve time (issue 13, target 4)
ECHO = ROOT / 'bench' / 'peers' / 'plan_echo.py'
SETTLE_S = 0.5  # [s] from ready to the first request: an answer to a client that the server has not
#                 matched yet waits up to 100 ms, then is dropped (ros2/rmw_fastrtps#842)


def call(executor, client, timeout: float = 60.0):
    """(response, round trip [s]) of one empty request."""
    t0 = time.perf_counter()
    future = client.call_async(PlanTrajectory.Request())
    executor.spin_until_future_complete(future, timeout_sec=timeout)
    elapsed = time.perf_counter() - t0
    if not future.done():
        raise SystemExit(f'bench: no answer from {SERVICE} within {timeout} s')
    return future.result(), elapsed


def timed(proc, requests: int, executor, node, ready_line: str) -> tuple:
    """(first (response, round trip [s]), the next ``requests`` ones) of the server process ``proc`` once it
    prints a line holding ``ready_line`` and the server has had SETTLE_S; stops it (by PID)."""
    client = node.create_client(PlanTrajectory, SERVICE)
    try:
        def ready():  # the service is up (planner_node: and it has built the configured problem's solver)
            return client.service_is_ready() and any(ready_line in line for line in proc.lines)
        if not rate.spin_until(executor, [proc], ready, rate.START_TIMEOUT_S):
            raise SystemExit(f'bench: {proc.name} did not come up:\n' + '\n'.join(proc.lines[-20:]))
        settled = time.monotonic() + SETTLE_S
        rate.spin_until(executor, [proc], lambda: time.monotonic() > settled, 2 * SETTLE_S)
        return call(executor, client), [call(executor, client) for _ in range(requests)]
    finally:
        node.destroy_client(client)
        rate.stop_nodes([proc])


def measure(variant: str, requests: int, executor, node) -> dict:
    """Start planner_node with the parameters of VARIANTS[variant] and time its requests."""
    params = VARIANTS[variant]
    if variant.endswith('+jit'):   # compiled (once) and cached here: the node loads it when it starts
        pl = planner.Planner(planner.configured('cartpole', **params))
        pl.solver_for(pl.p['method'], pl.p['knots'], pl.p['free_final_time'])
    proc = rate.QuietNode('planner_node', node_argv('planner_node', [robot_file('cartpole')], params))
    (first, first_s), runs = timed(proc, requests, executor, node, 'ready: ')
    if not first.success or not all(r.success for r, _ in runs):
        raise SystemExit(f'bench: a {variant} plan failed: {first.message}')
    trip = np.array([s for _, s in runs])
    solve = np.array([r.solve_time for r, _ in runs])
    return {'first': (first_s, first.solve_time), 'trip': trip, 'solve': solve, 'over': trip - solve,
            'cost': first.cost, 'iterations': first.iterations,
            'shape': (len(first.trajectory.points), len(first.trajectory.joint_names),
                      len(first.trajectory.points[0].effort))}


def echo_floor(shape: tuple, wait: float, requests: int, executor, node) -> np.ndarray:
    """Round trips [s] above the reported solve time of ``requests`` calls to plan_echo answering a
    ``shape`` (points, joints, controls) response after sleeping ``wait`` s."""
    echo = rate.QuietNode('plan_echo', [sys.executable, str(ECHO), *map(str, shape), repr(wait)])
    return np.array([s - r.solve_time for r, s in timed(echo, requests, executor, node, 'ready')[1]])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--requests', type=int, default=20, help='timed requests per solver (after the first)')
    ap.add_argument('--solvers', nargs='+', default=['ipopt', 'fatrop', 'fatrop+jit'], choices=list(VARIANTS))
    args = ap.parse_args()
    print(f'command: {shlex.join([Path(sys.executable).name, *sys.argv])}   (ROS_DOMAIN_ID {rate.DOMAIN}; '
          f'{machine.state()})')
    rclpy.init()
    node = rclpy.create_node('planner_service_bench')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        results = {s: measure(s, args.requests, executor, node) for s in args.solvers}
        shape = results[args.solvers[0]]['shape']   # (points, joints, controls) of the response
        back = echo_floor(shape, 0.0, args.requests, executor, node)
        idle = {s: echo_floor(shape, float(np.median(r['solve'])), args.requests, executor, node)
                for s, r in results.items()}
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    print(f'\n{"solver":10} {"first trip":>10} {"(solve)":>8} {"trip p50":>9} {"p95":>6} {"solve p50":>10} '
          f'{"p95":>6} {"over p50":>9} {"p95":>6}  [ms]  cost, iterations')
    for s, r in results.items():
        p = {k: (1e3 * np.median(r[k]), 1e3 * np.percentile(r[k], 95)) for k in ('trip', 'solve', 'over')}
        print(f'{s:10} {1e3 * r["first"][0]:10.1f} {1e3 * r["first"][1]:8.1f} {p["trip"][0]:9.2f} {p["trip"][1]:6.2f} '
              f'{p["solve"][0]:10.2f} {p["solve"][1]:6.2f} {p["over"][0]:9.2f} {p["over"][1]:6.2f}        '
              f'{r["cost"]:.6f}, {r["iterations"]}')
        met = np.median(r['over']) <= TARGET_S
        print(f'         round trip above the solve, median: target <= {1e3 * TARGET_S:g} ms: '
              f'{"met" if met else "NOT met"}')
        print(f'         the idle floor ({ECHO.name} sleeping {1e3 * np.median(r["solve"]):.1f} ms, the same '
              f'response): over median {1e3 * np.median(idle[s]):.2f} ms, p95 {1e3 * np.percentile(idle[s], 95):.2f} '
              f'ms; {s} is {1e3 * (np.median(r["over"]) - np.median(idle[s])):.2f} ms above it')
    print(f'floor, back to back: round trip to {ECHO.name} (the same {shape[0]}-point response, no work): median '
          f'{1e3 * np.median(back):.2f} ms, p95 {1e3 * np.percentile(back, 95):.2f} ms. The idle floors bound '
          'the target from below')
    print(f'at the end: {machine.state()}')


if __name__ == '__main__':
    main()
