"""Benchmark (issue 15): the generated C NMPC step, alone and through the controller, beside the Python
RTI (one call, and split into preparation and feedback: rti_split), fatrop + JIT and do-mpc on the same closed
loop (bench/nmpc_closed_loop.py's problem and plant).

    python bench/codegen.py [--runs R]

C alone: the example program (nmpc_ros/codegen/c/example.c) linked to the cached libnmpc.so, timing
nmpc_solve with clock_gettime over a 100-step closed loop on its own model (the step's own warm start);
median over R runs. Through the controller: ControlLoop.step as nmpc_node calls it with solver codegen
(the call through ctypes is the 'solver' column; for rti_split the feedback phase). Through the node:
sim_node and nmpc_node over DDS (bench/nmpc_node_rate.py), NODE_S s of closed loop per solver and run, the
solve times nmpc_node reports on /diagnostics and the /joint_states stamp -> command latency. Target: <= 0.5 ms per step at N = 40.
"""
import argparse
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.nmpc_closed_loop import JIT, Ours, git_state, node_params, peers, print_table, problem_of, \
    run_once, summarize  # noqa: E402
from bench import machine  # noqa: E402
from bench.peers.closed_loop import Plant  # noqa: E402
from bench.peers.common import versions  # noqa: E402
from nmpc_ros import problems  # noqa: E402
from nmpc_ros.codegen import sources  # noqa: E402
from nmpc_ros.control import settings  # noqa: E402
from nmpc_ros.control.nmpc import NMPC  # noqa: E402

TARGET_MS = 0.5
NODE_S = 10.0                      # [s] of closed loop over DDS per solver and run
NODE_SOLVERS = ('codegen', 'rti_split', 'fatrop')  # fatrop: the node's default (JIT, config/cartpole.yaml)


def c_alone(runs: int) -> list:
    """Median nmpc_solve time [ms] of each run of the example program on the cached library."""
    p = settings.configured('cartpole', solver='codegen')
    model = problems.model_of(p)
    lib = NMPC(model, p, p['horizon_steps'], p['dt']).solver.solver.library
    v = settings.resolve(model, p)
    with tempfile.TemporaryDirectory() as d:
        for f in lib.parent.glob('*.h'):
            shutil.copyfile(f, Path(d) / f.name)
        shutil.copyfile(sources.FIXED / 'example.c', Path(d) / 'example.c')
        sources.write_target(d, v['setpoint'], v['setpoint_control'])
        subprocess.run(['gcc', '-O2', '-std=c99', '-D_POSIX_C_SOURCE=199309L', 'example.c', '-o', 'example',
                        f'-L{lib.parent}', '-lnmpc', '-lm', f'-Wl,-rpath,{lib.parent}'], cwd=d, check=True)
        out = []
        for _ in range(runs):
            text = subprocess.run([str(Path(d) / 'example'), '100'], capture_output=True, text=True).stdout
            out.append(float(re.search(r'median ([0-9.]+) ms', text).group(1)))
            print(f'  example: {text.strip().splitlines()[-1]}')
    return out


def through_node(runs: int) -> dict:
    """{solver: [(solve median, p95, latency median, latency p99 [ms], settled), ...]} of nmpc_node over DDS."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from bench import nmpc_node_rate as rate
    rclpy.init()
    executor, out = SingleThreadedExecutor(), {s: [] for s in NODE_SOLVERS}
    try:
        for _ in range(runs):
            for solver in NODE_SOLVERS:  # interleaved: both see the same load
                figures = rate.run_once(executor, rate.ROOT / 'config' / 'cartpole.yaml', NODE_S, {'solver': solver})
                if figures is None:
                    raise SystemExit(f'bench: nmpc_node with solver {solver} did not run')
                lat, node, sim = figures[:3]
                out[solver].append((np.median(node['solve_ms']), np.percentile(node['solve_ms'], 95),
                                    np.median(lat['lat_ms']), np.percentile(lat['lat_ms'], 99),
                                    sim['settle_s'] is not None))
    finally:
        executor.shutdown()
        rclpy.try_shutdown()
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--runs', type=int, default=3, help='closed loops per controller (>= 3 for medians)')
    args = ap.parse_args()
    start = time.perf_counter()
    print(f'command: {shlex.join([Path(sys.executable).name, *sys.argv])}   '
          f'({versions(("casadi", "do-mpc"))}; core {git_state()})')
    print(f'at start: {machine.state()}')
    p0 = node_params('fatrop')
    p = problem_of(p0, problems.model_of(p0))
    print('C step alone (example program, 100 steps per run):')
    alone = c_alone(args.runs)
    controllers = [Ours('codegen'), Ours('rti'), Ours('rti_split'), Ours('fatrop', JIT, '+jit')] + \
        [c for c in peers(p, 'interval') if c.name == 'do-mpc']
    plant = Plant(p)
    runs = [run_once(controllers, p, plant, r) for r in range(args.runs)]
    reference = [run['ours codegen'] for run in runs]
    rows = [summarize(c.name, [run[c.name] for run in runs], reference, p.u_max) for c in controllers]
    print()
    print_table(rows)
    print('(dθ here: against ours codegen; wall: the whole ControlLoop.step, solver: the nlpsol call, for '
          'codegen the ctypes call, for rti_split the feedback phase; its wall includes the preparation, which '
          'this loop does not call apart)')
    median = float(np.median(alone))
    by_name = {r['name']: r for r in rows}
    print(f'\nC step alone: median of {args.runs} run medians {median:.3f} ms (runs: '
          f'{", ".join(f"{a:.3f}" for a in alone)}); target <= {TARGET_MS} ms: '
          f'{"met" if median <= TARGET_MS else "NOT met"}')
    ours = by_name['ours codegen']
    for name in ('ours rti', 'ours rti_split', 'ours fatrop+jit', 'do-mpc'):
        if name in by_name:
            r = by_name[name]
            print(f'  {name:16} / ours codegen: wall {r["wall"][0] / ours["wall"][0]:5.1f}x, solver '
                  f'{r["solver"][0] / ours["solver"][0]:5.1f}x, C alone {r["solver"][0] / median:5.1f}x')
    print(f'\nThrough the node (sim_node + nmpc_node over DDS, {NODE_S:g} s of closed loop per run, {args.runs} runs):')
    node = through_node(args.runs)
    for solver, rs in node.items():
        med = np.median(np.array([r[:4] for r in rs]), axis=0)
        print(f'  nmpc_node solver {solver:8}: solve median {med[0]:.3f} ms (runs '
              f'{", ".join(f"{r[0]:.3f}" for r in rs)}), p95 {med[1]:.3f} ms; stamp -> command latency median '
              f'{med[2]:.2f} ms, p99 {med[3]:.2f} ms; balanced in {sum(r[4] for r in rs)}/{len(rs)} runs')
    ratio = [f[0] / c[0] for f, c in zip(node['fatrop'], node['codegen'])]
    print(f'  fatrop / codegen solve time in the node: {np.median(ratio):.1f}x (runs '
          f'{", ".join(f"{r:.1f}" for r in ratio)})')
    print(f'\nat end: {machine.state()}; total benchmark time {time.perf_counter() - start:.0f} s')


if __name__ == '__main__':
    main()
