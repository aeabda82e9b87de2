"""Benchmark (issue 3, item 7; issue 13, target 4): the cart-pole swing-up of config/cartpole.yaml (Kelly
2017) with every nmpc_ros method at N = 25, 50, 100 through the Planner — with its configured solver
(ipopt), and with fatrop where a method has the stage structure (multiple shooting, Hermite-Simpson in its
stage-wise form) — and on the same problem and initial guess a textbook CasADi Opti formulation (plain
and with expand=True) and Drake's DirectCollocation. Prints a table, the speed ratios and the targets.

    python bench/trajopt.py [--repeats R] [--methods M ...] [--knots N ...]

Every case is built first, then timed in R interleaved rounds (default 7); times are medians of R solver
calls on the built problem, ``build`` the one-time set-up. An idle machine gives the steadiest figures.
"""
import argparse
import math
import shlex
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench import machine  # noqa: E402
from bench.peers import opti  # noqa: E402
from bench.peers.common import Case, Problem, Result, versions  # noqa: E402
from nmpc_ros import planner, problems, transcription  # noqa: E402
from nmpc_ros.accuracy import dynamics_error  # noqa: E402

KNOTS = (25, 50, 100)
FATROP_METHODS = ('multiple_shooting', 'hermite_simpson')  # the methods fatrop takes (stage structure)
# fatrop with its NLP functions compiled (nmpc_node's options; compiled once, ~40 s per N, then cached)
JIT = {'fatrop.jit': True, 'fatrop.compiler': 'shell', 'fatrop.jit_options.flags': ['-O1']}
VARIANTS = {'ours+fatrop': (FATROP_METHODS, {'solver': 'fatrop'}),
            'ours+fatrop+jit': (('hermite_simpson',), {'solver': 'fatrop', 'solver_options': JIT})}
LEGEND = """\
solve: median solver call on the built problem: ours the nlpsol call in Planner.plan (Trajectory.solve_time;
  ours+fatrop's includes the round trip to the child process that bounds it; +jit: the NLP's functions
  compiled, nmpc_node's options, loaded from the cache in a fresh Planner), opti re-solving one Opti
  (opti.solve()), drake solver.Solve(prog); each starts from the same straight-line guess.
build: one-time set-up: ours Planner.solver_for, opti declaring the Opti (its ipopt is built in the first
  solve), drake constructing DirectCollocation. build+solve: median from scratch: ours a fresh Planner's first
  plan(), opti a fresh Opti's first opti.solve(). vs ours: relative cost difference to ours with ipopt (same
  method and N; drake against hermite_simpson, a different transcription, so only close). dyn err:
  max |x_fine - x_interp| (nmpc_ros.accuracy.dynamics_error)."""
TARGETS = {'opti': 7.0, 'opti+expand': 2.8, 'drake': 1.0}  # times faster ours (HS, N = 50) should be than each
ABSOLUTE = {'solve': 6e-3, 'build+solve': 60e-3}  # [s] our HS, N = 50 (issue 13, target 4)
COST_RTOL = 1e-4  # a cost further than this from ours (same transcription) invalidates the comparison


def cartpole_params() -> dict:
    """The Planner's parameters from config/cartpole.yaml's planner_node section (read once, so that the
    whole run plans the same problem)."""
    return planner.configured('cartpole')


def problem_of(pl: planner.Planner) -> Problem:
    """The planner's problem as the peers' plain numbers; refuses a configuration they would not match
    (cost other than ∫u² dt, asymmetric bounds, a geared actuator)."""
    p, m = pl.p, pl.model.params
    ocp = problems.build_ocp(pl.model, p, terminal_constraint=True)
    if p['R'] != [1.0] or p['Q'] or p['Qf'] or p['fuel'] or m['gear'] != 1.0:
        raise SystemExit('bench: the peers implement min ∫u² dt with a direct force input only')
    if not (-ocp.u_lb[0] == ocp.u_ub[0] and -ocp.x_lb[0] == ocp.x_ub[0] and all(math.isinf(b) for b in ocp.x_ub[1:])):
        raise SystemExit('bench: the peers implement |u| <= u_max and |x| <= x_max only')
    return Problem(*(float(v) for v in (m['m_cart'], m['m_pole'], m['length'], m['g'], p['horizon'], ocp.u_ub[0],
                                        ocp.x_ub[0])), pl.start.tolist(), pl.goal.tolist())


class OursCase(Case):
    """Our Planner: its cached solver built once (``build``), then plan() per sample: the nlpsol call
    (``solve``, Trajectory.solve_time) and plan()'s wall time. For the methods the Opti peer has, also a
    fresh Planner's first plan per sample (``build_solve``, from scratch like the peer's). ``impl``: 'ours'
    with the configured solver, 'ours+<solver>' with another."""

    def __init__(self, pl: planner.Planner, method: str, N: int, impl: str = 'ours'):
        super().__init__(method, N)
        self.pl, self.impl = pl, impl

    def build(self):
        self.time('build', self.pl.solver_for, self.method, self.N, False)
        self.build_s = self.median('build')
        self.plans = []

    def sample(self):
        self.plans.append(self.time('wall', lambda: self.pl.plan(method=self.method, knots=self.N)))
        self.times['solve'].append(self.plans[-1].trajectory.solve_time)
        if self.method in opti.METHODS:
            self.time('build_solve', lambda: planner.Planner(self.pl.p).plan(method=self.method, knots=self.N))

    def result(self) -> Result:
        tr = self.plans[-1].trajectory
        return Result(self.impl, self.method, self.N, self.build_s, self.median('solve'), tr.cost,
                      all(p.success for p in self.plans), tr.iterations, self.median('build_solve'),
                      dynamics_error(tr, self.pl.model), note=f'plan() wall {self.median("wall") * 1e3:.1f} ms')


def drake_cases(problem: Problem, knots) -> list:
    """Drake's cases, or none (with a note) when pydrake is not installed."""
    try:
        from bench.peers import drake_dircol
    except ImportError as e:
        print(f'Drake: not available ({e}); pip install -r bench/requirements.txt -c constraints.txt\n')
        return []
    return drake_dircol.cases(problem, knots)


def measure(cases: list, repeats: int) -> list:
    """Build every case, then ``repeats`` rounds of one sample of each (interleaved, so that a burst of
    load elsewhere on the machine hits all cases alike); their Results."""
    for case in cases:
        case.build()
    for _ in range(repeats):
        for case in cases:
            case.sample()
    return [case.result() for case in cases]


def ms(seconds: float) -> str:
    return '-' if math.isnan(seconds) else f'{seconds * 1e3:.1f}'


def is_ours(row: Result) -> bool:
    return row.impl.startswith('ours')


def reference_of(row: Result, ours: dict) -> Result:
    """Our (ipopt) row another row is compared with: the same method, or Hermite-Simpson for Drake."""
    return ours[('hermite_simpson' if row.impl == 'drake' else row.method, row.N)]


def relative_cost(row: Result, ours: dict) -> float:
    ref = reference_of(row, ours)
    return (row.cost - ref.cost) / ref.cost


def valid(row: Result, ours: dict) -> bool:
    """Whether a row solves the same NLP as ours (Drake's transcription differs: never INVALID)."""
    return row.impl == 'drake' or abs(relative_cost(row, ours)) <= COST_RTOL


def cost_check(row: Result, ours: dict) -> str:
    if row.impl == 'ours':
        return ''
    verdict = '' if row.impl == 'drake' else (' ok' if valid(row, ours) else ' INVALID')
    return f'{relative_cost(row, ours):+.1e}{verdict}'


def print_table(rows: list, ours: dict):
    head = (f'{"impl":6} {"method":22} {"N":>4} {"build ms":>9} {"solve ms":>9} {"build+solve":>11} {"iters":>5} '
            f'{"cost":>11} {"vs ours":>13} {"dyn err":>8} ok  note')
    print(head)
    print('-' * len(head))
    for r in rows:
        print(f'{r.impl:6} {r.method:22} {r.N:4d} {ms(r.build_s):>9} {ms(r.solve_s):>9} {ms(r.build_solve_s):>11} '
              f'{"-" if r.iterations is None else r.iterations:>5} {r.cost:11.6f} {cost_check(r, ours):>13} '
              f'{"-" if math.isnan(r.dyn_err) else f"{r.dyn_err:.1e}":>8} {"y" if r.success else "N":2}  {r.note}')


def verdict(met: bool) -> str:
    return 'met' if met else 'NOT met'


def print_ratios(rows: list, ours: dict):
    """Peer time / our time at N = 50 for every peer row and each of our solvers on the same method (> 1:
    ours is faster), and our Hermite-Simpson times against the absolute targets."""
    print('\nratios at N = 50, peer median / our median (> 1: ours faster):')
    ours_50 = [r for r in rows if is_ours(r) and r.N == 50]
    for r in (r for r in rows if not is_ours(r) and r.N == 50):
        for ref in (o for o in ours_50 if o.method == reference_of(r, ours).method):
            for label, peer_s, our_s in (('solve', r.solve_s, ref.solve_s), ('build+solve', r.build_solve_s,
                                                                              ref.build_solve_s)):
                if math.isnan(peer_s) or math.isnan(our_s):
                    continue
                target = TARGETS[r.impl] if label == 'solve' and ref.method == 'hermite_simpson' else None
                met = '' if target is None else f'   target >= {target:g}x: {verdict(peer_s / our_s >= target)}'
                print(f'  {label:11} {r.impl} {r.method} / {ref.impl} {ref.method}: {ms(peer_s)} / {ms(our_s)} ms'
                      f' = {peer_s / our_s:.1f}x{met}{"" if valid(r, ours) else "   (INVALID: costs differ)"}')
    for ref in (o for o in ours_50 if o.method == 'hermite_simpson'):
        for label, our_s in (('solve', ref.solve_s), ('build+solve', ref.build_solve_s)):
            print(f'  {label:11} {ref.impl} hermite_simpson: {ms(our_s)} ms   target <= {ms(ABSOLUTE[label])} ms: '
                  f'{verdict(our_s <= ABSOLUTE[label])}')


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--repeats', type=int, default=7, help='solver calls per median (>= 5)')
    ap.add_argument('--methods', nargs='+', default=list(transcription.METHODS), choices=list(transcription.METHODS),
                    help='methods to run (default: all)')
    ap.add_argument('--knots', nargs='+', type=int, default=list(KNOTS), help=f'values of N (default: {KNOTS})')
    args = ap.parse_args()
    if args.repeats < 5:
        ap.error('--repeats: need at least 5 for a median')
    start = time.perf_counter()
    params = cartpole_params()
    pl = planner.Planner(params)
    problem = problem_of(pl)
    print(f'command: {shlex.join([Path(sys.executable).name, *sys.argv])}   (medians of {args.repeats} solves; '
          f'{versions(("casadi", "drake"))}; {machine.state()})')
    print(f'problem: {problem}\n')
    cases = [OursCase(pl, m, N) for m in args.methods for N in args.knots]
    for impl, (methods, changes) in VARIANTS.items():
        variant = planner.Planner(dict(params, **changes))
        cases += [OursCase(variant, m, N, impl) for m in args.methods if m in methods for N in args.knots]
    drake = drake_cases(problem, args.knots) if 'hermite_simpson' in args.methods else []
    rows = measure(cases + opti.cases(problem, args.knots, args.methods) + drake, args.repeats)
    ours = {(r.method, r.N): r for r in rows if r.impl == 'ours'}
    print_table(rows, ours)
    print(LEGEND)
    print_ratios(rows, ours)
    print(f'\ntotal benchmark time {time.perf_counter() - start:.0f} s; at the end: {machine.state()}')


if __name__ == '__main__':
    main()
