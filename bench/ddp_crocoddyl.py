"""Benchmark (issue 9): our iLQR/DDP (nmpc_ros/ddp) beside Crocoddyl's FDDP, the reference DDP in robotics.

1. Crocoddyl's own ActionModelUnicycle at N = 20, 100, 500, restated as our OCP: x = [x, y, θ] (plus one
   padding state, constant 0: our models come in [positions; velocities] pairs), u = [v, ω], explicit
   Euler steps of dt = 0.1 s, running cost ½(10²|x|² + 1²|u|²) per step, terminal ½·10²|x_N|², from
   x0 = [-1, -1, 1]. Costs must agree to 1e-6 relative: it is the same problem.
2. The cart-pole swing-up of config/cartpole.yaml at N = 50: ours (ddp, exact CasADi derivatives; the
   goal a hard constraint by the augmented Lagrangian) against Crocoddyl's SolverBoxFDDP on a Python
   DifferentialActionModelAbstract (the Kelly equations of bench/peers/common.py, derivatives by
   DifferentialActionModelNumDiff, RK4 steps; the goal a terminal penalty, as FDDP has no constraints),
   and against our own hermite_simpson collocation.

    python bench/ddp_crocoddyl.py [--repeats R]

Times are medians of R solves (default 5) from the same zero-control start, timed in R interleaved rounds
(every case once per round, so that all see the same load) after a warm-up round, every solver on one
thread (OMP_NUM_THREADS=1 unless set); ``build`` is our one-time set-up (building, and compiling or loading the cached compiled functions). An idle machine gives the
steadiest figures.
"""
import os

# One OpenMP thread for Crocoddyl (ours runs on one too): with the default two, its N = 20 unicycle solve took
# a median 50 ms instead of 0.14 ms on the loaded 2-core machine (the OpenMP threads compete for the cores).
# Crocoddyl passes its own thread count (ShootingProblem.nthreads, 2 in the wheel) to every parallel loop,
# which overrides OMP_NUM_THREADS: the unicycle's problems get THREADS explicitly (a problem of Python models,
# the cart-pole's, runs on one thread anyway). Left at 2, its OpenMP worker also
# spun on after each solve and was billed to the next case's CPU time (ours ddp: 5.7 ms CPU in 1.8 ms wall).
os.environ.setdefault('OMP_NUM_THREADS', '1')
THREADS = int(os.environ['OMP_NUM_THREADS'])

import argparse  # noqa: E402
import math  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench import machine  # noqa: E402
from bench.peers.common import dynamics, versions  # noqa: E402
from bench.trajopt import cartpole_params, problem_of  # noqa: E402
from nmpc_ros import planner  # noqa: E402
from nmpc_ros.ddp import DDPSolver  # noqa: E402
from nmpc_ros.models import Model  # noqa: E402
from nmpc_ros.ocp import OCP, quadratic_cost, quadratic_terminal  # noqa: E402

import crocoddyl  # noqa: E402

UNICYCLE_N = (20, 100, 500)
DT, WEIGHTS, X0 = 0.1, (10.0, 1.0), np.array([-1.0, -1.0, 1.0])
COST_RTOL = 1e-6
TARGET_UNICYCLE = 3.0  # ours (ddp, N = 100) within this factor of Crocoddyl's time
GOAL_WEIGHT = 1e6      # Crocoddyl's terminal penalty on the cart-pole goal (FDDP has no constraints)


def interleaved(cases: dict, repeats: int) -> dict:
    """{name: (last result, median wall time [s], median CPU time [s])} of ``repeats`` rounds after a
    warm-up round, each calling every case once, so that all cases see the same machine load. The CPU
    time of this (single-threaded) process is what a loaded machine distorts least: a preempted solve
    counts its wall-clock wait but not the CPU time it did not get."""
    out = {name: fn() for name, fn in cases.items()}
    wall, cpu = {name: [] for name in cases}, {name: [] for name in cases}
    for _ in range(repeats):
        for name, fn in cases.items():
            start, start_cpu = time.perf_counter(), time.process_time()
            out[name] = fn()
            cpu[name].append(time.process_time() - start_cpu)
            wall[name].append(time.perf_counter() - start)
    return {name: (out[name], statistics.median(wall[name]), statistics.median(cpu[name])) for name in cases}


# -- 1. the unicycle --------------------------------------------------------------------------------------
def unicycle_ocp() -> OCP:
    """Crocoddyl's unicycle as our OCP: with Euler steps of h the quadrature of L is h·L, so L carries 1/h."""
    model = Model('unicycle', ('x', 'y'), ('v', 'omega'),
                  lambda x, u: ca.vertcat(u[0] * ca.cos(x[2]), u[0] * ca.sin(x[2]), u[1], 0),
                  [-np.inf] * 2, [np.inf] * 2)
    wx, wu = WEIGHTS
    return OCP(model, quadratic_cost([0.5 * wx ** 2 / DT] * 3 + [0.0], [0.5 * wu ** 2 / DT] * 2),
               quadratic_terminal([0.5 * wx ** 2] * 3 + [0.0]), nr=6, terminal_constraint=False)


def split(solver, x0, T, repeats) -> str:
    """Where one solve's CPU time goes (mean of ``repeats``): the backward passes (each differentiates the
    stages as it sweeps), the rollouts (the line search's forward passes) and the rest (Python)."""
    spent = {'backward passes': [0, 0.0], 'rollouts': [0, 0.0]}

    def timed(name, fn):
        def call(*args):
            start = time.process_time()
            out = fn(*args)
            spent[name][0] += 1
            spent[name][1] += time.process_time() - start
            return out
        return call
    backward = solver.backward
    solver.backward = timed('backward passes', backward)
    solver.provider.rollout = timed('rollouts', solver.provider.rollout)
    start = time.process_time()
    for _ in range(repeats):
        solver.solve(x0, T=T)
    total = time.process_time() - start
    solver.backward = backward
    del solver.provider.rollout
    parts = [f'{calls / repeats:.0f} {name} {1e3 * t / repeats:.3f} ms' for name, (calls, t) in spent.items()]
    rest = total - sum(t for _, t in spent.values())
    return f'{1e3 * total / repeats:.3f} ms CPU: {", ".join(parts)}, the rest (Python) {1e3 * rest / repeats:.3f} ms'


def unicycle(repeats):
    ocp = unicycle_ocp()
    rows = []
    for N in UNICYCLE_N:
        croc_model = crocoddyl.ActionModelUnicycle()
        croc_model.costWeights, croc_model.dt = np.array(WEIGHTS), DT
        problem = crocoddyl.ShootingProblem(X0, [croc_model] * N, croc_model)
        problem.nthreads = THREADS
        fddp = crocoddyl.SolverFDDP(problem)

        def croc():
            fddp.solve([], [], 1000)
            return fddp.cost, fddp.iter
        ours = {}
        for method in ('ddp', 'ilqr'):
            start = time.perf_counter()
            solver = DDPSolver(ocp, N, method, integrator='euler')
            ours[method] = (solver, time.perf_counter() - start)
        x0 = np.append(X0, 0.0)
        cases = {'crocoddyl fddp': croc}
        for method, (solver, _) in ours.items():
            cases[f'ours {method}'] = (lambda s: lambda: (lambda t: (t.cost, t.iterations, t.success))(
                s.solve(x0, T=N * DT)))(solver)
        results = interleaved(cases, repeats)
        if N == 100:
            where = split(ours['ddp'][0], x0, N * DT, 10 * repeats)
        _, ref_wall, ref_cpu = results['crocoddyl fddp']
        ref_cost = results['crocoddyl fddp'][0][0]
        for name, (out, t, c) in results.items():
            build = ours[name.split()[-1]][1] if name.startswith('ours') else float('nan')
            rows.append((N, name, out[0], abs(out[0] - ref_cost) / ref_cost, out[1], t, c, t / ref_wall, c / ref_cpu,
                         build, out[2] if len(out) > 2 else True))
    print('\n1. Crocoddyl ActionModelUnicycle (dt 0.1 s, w = (10, 1), x0 = [-1, -1, 1]), from zero controls')
    print(f'{"N":>4} {"solver":<15} {"cost":>16} {"rel diff":>9} {"iter":>5} {"wall ms":>9} {"cpu ms":>9} '
          f'{"vs croc wall":>12} {"cpu":>7} {"build s":>8}')
    bad = []
    for N, name, cost, rel, it, t, c, ratio, ratio_cpu, build, ok in rows:
        print(f'{N:>4} {name:<15} {cost:16.10f} {rel:9.1e} {it:>5} {1e3 * t:9.3f} {1e3 * c:9.3f} {ratio:11.1f}x '
              f'{ratio_cpu:6.1f}x {build:8.2f}')
        if rel > COST_RTOL or not ok:
            bad.append(f'N = {N} {name}: cost differs by {rel:.1e} (success {ok})')
    ours100 = next(r for r in rows if r[0] == 100 and r[1] == 'ours ddp')
    print(f'target: ours ddp within {TARGET_UNICYCLE:g}x of Crocoddyl at N = 100: {ours100[8]:.1f}x CPU time '
          f'({"met" if ours100[8] <= TARGET_UNICYCLE else "NOT met"}), {ours100[7]:.1f}x wall time')
    print(f'where ours ddp spends one solve at N = 100 ({ours100[4]} iterations): {where}')
    return bad


# -- 2. the cart-pole swing-up ----------------------------------------------------------------------------
class CartpoleDAM(crocoddyl.DifferentialActionModelAbstract):
    """Kelly's cart-pole x' = f(x, u) (bench/peers/common.dynamics), running cost u², terminal cost
    GOAL_WEIGHT·|x - goal|² (the node without u)."""

    def __init__(self, p, terminal=False):
        crocoddyl.DifferentialActionModelAbstract.__init__(self, crocoddyl.StateVector(4), 1, 1)
        self.p, self.terminal, self.goal = p, terminal, np.array(p.goal)
        self.u_lb, self.u_ub = np.array([-p.u_max]), np.array([p.u_max])

    def calc(self, data, x, u=None):
        if u is None or self.terminal:
            e = x - self.goal
            data.cost = GOAL_WEIGHT * float(e @ e) if self.terminal else 0.0
            data.xout[:] = 0.0 if self.terminal else dynamics(self.p, x, 0.0, math.sin, math.cos)[2:]
            return
        data.xout[:] = dynamics(self.p, x, float(u[0]), math.sin, math.cos)[2:]
        data.cost = float(u[0] ** 2)

    def calcDiff(self, data, x, u=None):
        pass  # wrapped in DifferentialActionModelNumDiff, which differentiates calc


def crocoddyl_cartpole(p, N):
    h = p.T / N
    running = crocoddyl.IntegratedActionModelRK(crocoddyl.DifferentialActionModelNumDiff(CartpoleDAM(p), False),
                                                crocoddyl.RKType.four, h)
    terminal = crocoddyl.IntegratedActionModelRK(
        crocoddyl.DifferentialActionModelNumDiff(CartpoleDAM(p, terminal=True), False), crocoddyl.RKType.four, h)
    running.u_lb, running.u_ub = np.array([-p.u_max]), np.array([p.u_max])
    problem = crocoddyl.ShootingProblem(np.array(p.start), [running] * N, terminal)  # one thread: Python models
    solver = crocoddyl.SolverBoxFDDP(problem)

    def solve():
        solver.solve([], [], 500)
        xs, us = np.array(solver.xs), np.array(solver.us)
        return {'cost': float(h * np.sum(us ** 2)), 'goal_error': float(np.max(np.abs(xs[-1] - p.goal))),
                'iterations': solver.iter, 'max_u': float(np.max(np.abs(us)))}
    return solve


def cartpole(repeats):
    N = 50
    params = cartpole_params()
    pl = planner.Planner(params)
    prob = problem_of(pl)
    start = time.perf_counter()
    pl.solver_for('ddp', N, False)
    ddp_build = time.perf_counter() - start
    pl.solver_for('hermite_simpson', N, False)

    def ours(method):
        def solve():
            plan = pl.plan(method=method, knots=N)
            tr = plan.trajectory
            return {'cost': tr.cost, 'goal_error': float(np.max(np.abs(tr.x[-1] - pl.goal))),
                    'iterations': tr.iterations, 'max_u': float(np.max(np.abs(tr.u))), 'success': plan.success}
        return solve
    cases = {'ours ddp': ours('ddp'), 'ours hermite_simpson': ours('hermite_simpson'),
             'crocoddyl boxfddp': crocoddyl_cartpole(prob, N)}
    results = interleaved(cases, repeats)
    print(f'\n2. cart-pole swing-up (config/cartpole.yaml), N = {N}, from zero controls (hermite_simpson: the '
          f'planner\'s straight-line guess)')
    print(f'{"solver":<22} {"cost":>10} {"goal err":>9} {"iter":>5} {"max|u|":>7} {"wall ms":>9} {"cpu ms":>9} '
          f'{"vs ours ddp (cpu)":>17}')
    _, _, c_ddp = results['ours ddp']
    for name, (r, t, c) in results.items():
        print(f'{name:<22} {r["cost"]:10.4f} {r["goal_error"]:9.1e} {r["iterations"]:>5} {r["max_u"]:7.2f} '
              f'{1e3 * t:9.2f} {1e3 * c:9.2f} {c / c_ddp:16.1f}x')
    _, t_hs, c_hs = results['ours hermite_simpson']
    print(f'target: ours ddp faster than ours hermite_simpson at N = {N}: hermite_simpson takes {c_hs / c_ddp:.2f}x '
          f'the CPU time ({"met" if c_ddp < c_hs else "NOT met"}), {t_hs / results["ours ddp"][1]:.2f}x the wall '
          f'time; ddp build {ddp_build:.2f} s')
    print(f'note: Crocoddyl\'s cart-pole runs Python callbacks (calc) under numerical differentiation; its goal is a '
          f'terminal penalty of weight {GOAL_WEIGHT:g}, hence the goal error')
    return [] if results['ours ddp'][0]['success'] else ['cart-pole: ours ddp did not converge']


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--repeats', type=int, default=5)
    args = ap.parse_args()
    if args.repeats < 3:
        ap.error('--repeats: at least 3 (medians)')
    print(versions(['crocoddyl', 'casadi', 'numpy']), f'| threads {THREADS} | {machine.state()}')
    bad = unicycle(args.repeats) + cartpole(args.repeats)
    for b in bad:
        print('FAILED:', b)
    print(f'at end: {machine.state()}')
    return 1 if bad else 0


if __name__ == '__main__':
    sys.exit(main())
