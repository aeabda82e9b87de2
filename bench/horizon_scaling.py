"""Benchmark (issue 13, Scale: Horizon): the cart-pole NMPC's time per control step against the horizon
N = 10 ... 200 for fatrop, ipopt, the real-time iteration (rti) and rti split into preparation and feedback
(rti_split), with the log-log slope of each.

    python bench/horizon_scaling.py [--steps S] [--horizons 10 20 40 80 160 200] [--solvers ...]
                                    [--plot out/horizon_scaling.png]

Each case is config/cartpole.yaml's controller (multiple shooting, RK4, dt = 0.05 s: the horizon's length
grows with N) closed around the RK4 model for S steps (default 40) from a tilt of 0.3 rad off upright
(balancing: every N gives the same task and the same active constraints); the figure is the median solver
time (the nlpsol call) over the steps after the first; after each step the next is prepared as nmpc_node
does once the command is out (NMPC.prepare: the warm start, and for rti_split the QP). For rti_split the
figure is the feedback phase alone (the one QP solve a state waits for; p99 printed too), its preparation
time beside it. Each solver runs with the configuration's options:
fatrop JIT-compiled (a first run compiles one solver per N, minutes in all, then cached), ipopt and rti on
CasADi's virtual machine. The slope is a least-squares fit of log(time) against log(N): 1 is linear in N (a stage-structured solver),
ipopt with MUMPS on the sparse KKT system is also close to linear on a chain like this, a dense
factorization would be 3.
"""
import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import casadi as ca  # noqa: E402

from bench import machine  # noqa: E402
from nmpc_ros import integrators, problems  # noqa: E402
from nmpc_ros.control import settings  # noqa: E402
from nmpc_ros.control.nmpc import NMPC  # noqa: E402

SOLVERS = ('fatrop', 'ipopt', 'rti', 'rti_split')
TILT = 0.3  # [rad] off upright at the start of every run


def per_step_ms(solver: str, n: int, steps: int) -> tuple:
    """(median and p99 solver time [ms] after the first step, median preparation time [ms], median iterations,
    failed steps (their command 0 N, the controller's safe command), final |θ - π| [rad]) of a closed loop at
    horizon n."""
    p = settings.configured('cartpole', solver=solver, horizon_steps=n)
    model = problems.model_of(p)
    ctrl = NMPC(model, p, n, p['dt'])
    x_ref, u_ref = np.tile(p['setpoint'], (n + 1, 1)), np.zeros((n + 1, model.nu))
    xs, us = ca.SX.sym('x', model.nx), ca.SX.sym('u', model.nu)
    plant = ca.Function('plant', [xs, us], [integrators.rk4(
        lambda x, u: (model.f(x, u), 0), xs, us, p['dt'], 10)[0]])  # the model, 10 RK4 steps per period
    x, times, iters, prepare, failed = np.array([0.0, math.pi - TILT, 0.0, 0.0]), [], [], [], 0
    for k in range(steps):
        r = ctrl.step(x, x_ref, u_ref, k * p['dt'])
        times.append(r.solve_time)
        iters.append(r.iterations)
        failed += not r.success
        x = np.asarray(plant(x, r.u if r.success else np.zeros(model.nu))).ravel()
        started = time.perf_counter()
        ctrl.finish()
        ctrl.prepare((k + 1) * p['dt'], x_ref, u_ref)
        prepare.append(time.perf_counter() - started)
    ctrl.close()
    after = 1e3 * np.array(times[1:])
    return float(np.median(after)), float(np.percentile(after, 99)), 1e3 * float(np.median(prepare[1:])), \
        float(np.median(iters[1:])), failed, abs(x[1] - math.pi)


def slope(ns, ms) -> float:
    return float(np.polyfit(np.log(ns), np.log(ms), 1)[0])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--steps', type=int, default=40)
    ap.add_argument('--horizons', type=int, nargs='+', default=[10, 20, 40, 80, 160, 200])
    ap.add_argument('--solvers', nargs='+', default=list(SOLVERS), choices=SOLVERS)
    ap.add_argument('--plot', type=Path, default=ROOT / 'out' / 'horizon_scaling.png')
    args = ap.parse_args()
    started = time.perf_counter()
    print(f'at start: {machine.state()}; {args.steps} '
          f'steps per case from a {TILT} rad tilt')
    print(f'{"solver":8} ' + ' '.join(f'N={n:<7}' for n in args.horizons) + '  slope   (median ms per step)')
    table = {}
    for solver in args.solvers:
        rows = [per_step_ms(solver, n, args.steps) for n in args.horizons]
        table[solver] = [row[0] for row in rows]
        worst = max(row[-1] for row in rows)
        print(f'{solver:8} ' + ' '.join(f'{row[0]:<9.3f}' for row in rows) +
              f'  {slope(args.horizons, table[solver]):.2f}    (final |θ-π| at most {worst:.1e} rad)', flush=True)
        print(f'{"  p99":8} ' + ' '.join(f'{row[1]:<9.3f}' for row in rows))
        print(f'{"  prep":8} ' + ' '.join(f'{row[2]:<9.3f}' for row in rows) + '  (NMPC.prepare after the step)')
        print(f'{"  iter":8} ' + ' '.join(f'{row[3]:<9g}' for row in rows))
        print(f'{"  failed":8} ' + ' '.join(f'{row[4]:<9d}' for row in rows) + '  (steps, of ' + f'{args.steps})')
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for solver, ms in table.items():
        ax.loglog(args.horizons, ms, 'o-', label=f'{solver} (slope {slope(args.horizons, ms):.2f})')
    n = np.array(args.horizons, dtype=float)
    first = next(iter(table.values()))[0]
    ax.loglog(n, first * n / n[0], 'k:', label='linear in N')
    ax.set_xlabel('horizon N (dt = 0.05 s)')
    ax.set_ylabel('solver time per control step [ms]')
    ax.set_title('cart-pole NMPC: cost per step against N')
    ax.grid(True, which='both', alpha=0.3)
    ax.legend()
    args.plot.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.plot, dpi=100, bbox_inches='tight')
    print(f'plot: {args.plot}; at end: {machine.state()}; '
          f'total {time.perf_counter() - started:.0f} s')


if __name__ == '__main__':
    main()
