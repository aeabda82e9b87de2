"""Benchmark (issue 4, Acceptance: Benchmark): closed-loop cart-pole NMPC from hanging rest, ours (fatrop,
ipopt, rti, rti_split through the node's ControlLoop) against do-mpc and a textbook CasADi Opti NMPC on the same
problem and plant. Prints per-step solve times, the closed-loop outcome of each and the speed ratios.

    python bench/nmpc_closed_loop.py [--runs R] [--dompc-lterm interval|integrand] [--jit] [--only NAME ...]

The problem is nmpc_node's configuration (config/cartpole.yaml), checked against the issue's numbers. The
plant is the independent Kelly equations (bench/peers/common.py), RK4 at 1 ms, the command held over each
50 ms period. Each run builds every controller afresh and steps all of them in lockstep (step k of each,
then k + 1), so a burst of load elsewhere hits all alike; R runs (default 3) are pooled.
"""
import argparse
import math
import os
import shlex
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')  # as nmpc_node runs (nodes/entry.py); before numpy loads
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench import machine  # noqa: E402
from bench.peers.closed_loop import Controller, Loop, Plant, Tracking, outcome, stats_ms  # noqa: E402
from bench.peers.common import versions  # noqa: E402
from bench.peers.opti_nmpc import OptiNMPC  # noqa: E402
from nmpc_ros import problems  # noqa: E402
from nmpc_ros.control import settings  # noqa: E402
from nmpc_ros.control.supervisor import ControlLoop  # noqa: E402

# The issue's benchmark problem; the configuration must say the same.
SPEC = {'horizon_steps': 40, 'dt': 0.05, 'Q': [10.0, 10.0, 0.1, 0.1], 'R': [0.01], 'Qf': [100.0, 100.0, 1.0, 1.0],
        'setpoint': [0.0, math.pi, 0.0, 0.0], 'integrator': 'rk4', 'integrator_steps': 1,
        'method': 'multiple_shooting'}
DURATION = 5.0                     # [s] of closed loop
OURS = ('fatrop', 'ipopt', 'rti', 'rti_split')  # fatrop: the node's default
JIT = {'fatrop.jit': True, 'fatrop.compiler': 'shell', 'fatrop.jit_options': {'flags': ['-O2']}}
TARGETS = {'do-mpc': 5.0, 'opti ipopt': 3.0}  # how many times faster ours (fatrop) should be than each
SPLIT_TARGET = {'median_ms': 1.0, 'p99_ms': 3.0, 'do-mpc': 13.0}  # issue 13 target 1, for ours rti_split's wall
LEGEND = """\
wall: the whole controller work per control step (ours as nmpc_node does it: ControlLoop.step (wrap,
  reference, NMPC.step, clamp), then once the command is out after_command + prepare (the predicted horizon,
  the next step's warm start, and rti_split's preparation: linearizing and condensing its QP); do-mpc
  make_step(); opti set_value + opti.solve() + set_initial). solver: the nlpsol call alone (ours
  StepResult.solve_time, for rti_split the feedback phase, the QP a state waits for; peers ipopt's t_wall_total). Statistics over steps 1..99 of every run; step 0 (the first solve from a
  cold guess; opti's also builds its ipopt) is excluded and shown on its own (median over runs).
build: one-time set-up (ours ControlLoop(), do-mpc model + MPC.setup(), opti declaring the problem).
outcome (worst over runs): settle = time from which |theta - pi| < 0.05 rad for good (1 ms plant samples),
  final = |theta - pi| at 5 s, max|u| commanded, NaN in any state or command; ok = settled, |u| <= 20, no NaN;
  dθ = max |theta - theta of ours fatrop| over the closed loop (how alike the closed loops are)."""


def node_params(solver: str) -> dict:
    """nmpc_node's validated parameters from config/cartpole.yaml with ``solver``; exits if the
    configuration is not the issue's benchmark problem."""
    p = settings.configured('cartpole', solver=solver)
    wrong = {k: p[k] for k, v in SPEC.items() if (p[k] != v if isinstance(v, str) else not np.allclose(p[k], v))}
    if wrong:
        raise SystemExit(f'bench: config/cartpole.yaml nmpc_node differs from the benchmark problem: {wrong}')
    return p


def problem_of(p: dict, model) -> Tracking:
    """The configured problem as the peers' plain numbers; refuses what they do not implement."""
    lo, hi = np.array(p['state_lower']), np.array(p['state_upper'])
    if not (lo[0] == -hi[0] and np.all(np.isinf(lo[1:])) and np.all(np.isinf(hi[1:]))):
        raise SystemExit('bench: the peers implement |x| <= x_max on the cart position only')
    if p['state_bound_penalty'] <= 0 or -model.u_min[0] != model.u_max[0] or model.params['gear'] != 1.0:
        raise SystemExit('bench: the peers implement soft state bounds and |u| <= u_max on a direct force')
    m = model.params
    return Tracking(m['m_cart'], m['m_pole'], m['length'], m['g'], p['horizon_steps'] * p['dt'], float(model.u_max[0]),
                    float(hi[0]), [0.0] * 4, list(p['setpoint']), p['Q'], p['R'][0], p['Qf'], p['horizon_steps'],
                    p['state_bound_penalty'], DURATION)


class Ours(Controller):
    """nmpc_ros's ControlLoop in setpoint mode, built with nmpc_node's parameters and ``solver``;
    ``options``: extra solver_options entries ('<solver>.<option>': value), named by ``label``."""

    def __init__(self, solver: str, options: dict = None, label: str = ''):
        self.p = node_params(solver)
        # stepped once per interval here, as every controller in this benchmark: the loop prepares each next step
        # for one interval later (at the node's configured rate, 50 Hz, it would prepare for a state 0.02 s on)
        self.p['rate'] = 1.0 / self.p['dt']
        self.p['solver_options'].update(options or {})
        self.name = f'ours {solver}{label}'
        self.phases = []
        self.note = ('rti: one SQP iteration (qrqp) per step' if solver == 'rti' else solver) + \
            ', warm start: the previous primal+dual solution moved one interval (NMPC.warm_start)'
        if options:
            self.note += f'; not the node\'s default: solver_options {options}'

    def build(self):
        self.loop = ControlLoop(problems.model_of(self.p), self.p)
        self.phases.append([])  # this run's, per step [s]: ControlLoop.step (to the command), after_command, prepare

    def control(self, t, x):
        started = time.perf_counter()
        cmd = self.loop.step(t, x, 0.0, t)
        commanded = time.perf_counter()
        self.loop.after_command()  # as nmpc_node, once the command is published
        horizon = time.perf_counter()
        self.loop.prepare()
        self.phases[-1].append((commanded - started, horizon - commanded, time.perf_counter() - horizon))
        return cmd.u[0], cmd.level == 'OK', cmd.solve_time, cmd.iterations


def peers(p: Tracking, lterm: str) -> list:
    """The peer controllers; do-mpc left out with a note when it is not installed."""
    found = [OptiNMPC(p)]
    try:
        from bench.peers.dompc import DoMPC
    except ImportError as e:
        print(f'do-mpc: not available ({e}); pip install -r bench/requirements.txt -c constraints.txt\n')
        return found
    return [DoMPC(p, lterm)] + found


def run_once(controllers: list, p: Tracking, plant: Plant, rotate: int) -> dict:
    """One closed loop of every controller, built afresh and stepped in lockstep; name -> Loop."""
    order = controllers[rotate % len(controllers):] + controllers[:rotate % len(controllers)]
    loops = [Loop(c, plant, p) for c in order]
    for k in range(p.steps):
        for loop in loops:
            loop.step(k)
    return {loop.c.name: loop for loop in loops}


def deviation(recs: list, reference: list) -> float:
    """max |theta - theta_ref| (wrapped to [0, pi]) [rad] over the runs' plant samples (the reference: ours
    fatrop's runs)."""
    def gap(r, q):
        d = np.array(r.x)[:, 1] - np.array(q.x)[:, 1]
        return float(np.max(np.abs((d + math.pi) % (2 * math.pi) - math.pi)))
    return max(gap(r, q) for r, q in zip(recs, reference))


def summarize(name: str, loops: list, reference: list, u_max: float) -> dict:
    """Pooled statistics of one controller's runs (see LEGEND); ``reference``: ours fatrop's Loops."""
    recs = [lp.rec for lp in loops]
    outs = [outcome(r, u_max) for r in recs]
    settles = [o['settle_s'] for o in outs]
    iters = [i for r in recs for i in r.iterations[1:] if i is not None]
    return {'name': name, 'note': loops[0].c.note, 'build_s': float(np.median([lp.build_s for lp in loops])),
            'step0_ms': 1e3 * float(np.median([r.wall[0] for r in recs])),
            'wall': stats_ms([w for r in recs for w in r.wall[1:]]),
            'wall_p99_ms': 1e3 * float(np.percentile([w for r in recs for w in r.wall[1:]], 99)),
            'solver': stats_ms([s for r in recs for s in r.solver[1:]]),
            'iters': float(np.median(iters)) if iters else math.nan,
            'failed': sum(not ok for r in recs for ok in r.ok), 'steps': sum(len(r.ok) for r in recs),
            'settle_s': None if None in settles else max(settles), 'final_err': max(o['final_err'] for o in outs),
            'max_u': max(o['max_u'] for o in outs), 'nan': any(o['nan'] for o in outs),
            'success': all(o['success'] for o in outs), 'dev': deviation(recs, [lp.rec for lp in reference])}


def fmt(v, spec='.1f') -> str:
    return '-' if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, spec)


def print_table(rows: list):
    head = (f'{"controller":15} {"build s":>7} {"step0 ms":>8} {"wall median/p95/max ms":>23} '
            f'{"solver median/p95/max ms":>25} {"iters":>5} {"failed":>8} {"settle s":>8} {"final rad":>9} '
            f'{"max|u|":>6} {"NaN":>3} {"dθ rad":>7} ok')
    print(head)
    print('-' * len(head))
    for r in rows:
        wall, sol = '/'.join(fmt(v) for v in r['wall']), '/'.join(fmt(v) for v in r['solver'])
        print(f'{r["name"]:15} {r["build_s"]:7.2f} {r["step0_ms"]:8.1f} {wall:>23} {sol:>25} {fmt(r["iters"], "g"):>5} '
              f'{r["failed"]:>3}/{r["steps"]:<4} {fmt(r["settle_s"], ".2f"):>8} {r["final_err"]:9.1e} '
              f'{r["max_u"]:6.2f} {"yes" if r["nan"] else "no":>3} {r["dev"]:7.1e} {"y" if r["success"] else "N"}')
    print('\nwhat each is:')
    for r in rows:
        print(f'  {r["name"]:15} {r["note"]}')


def print_ratios(rows: list):
    """Peer median / our median (> 1: ours faster), on the wall time and on the solver time; the targets
    are judged for ours fatrop (the node's default), the jit row is for information."""
    by_name = {r['name']: r for r in rows}
    print('\nratios, peer median / our median, steps 1..99 (> 1: ours faster):')
    for ours in (by_name[n] for n in ('ours fatrop', 'ours fatrop+jit') if n in by_name):
        for r in (r for r in rows if r['name'] in TARGETS):
            wall, solver = r['wall'][0] / ours['wall'][0], r['solver'][0] / ours['solver'][0]
            target = TARGETS[r['name']]
            verdict = (f'target >= {target:g}x: {"met" if wall >= target else "NOT met"}'
                       if ours['name'] == 'ours fatrop' else '(information)')
            same = 'same outcome' if r['success'] == ours['success'] else 'DIFFERENT outcome'
            print(f'  {r["name"]:10} / {ours["name"]:15} wall {fmt(r["wall"][0])} / {fmt(ours["wall"][0])} ms = '
                  f'{wall:4.1f}x  {verdict:22} solver alone {solver:4.1f}x; {same}')


def print_split_target(rows: list, split):
    """Issue 13 target 1 for ours rti_split: its wall per step (feedback and preparation: all it does in a period)
    against SPLIT_TARGET, and do-mpc's median over it; ``split``: its Ours (the phases of every run), or None when it did not run."""
    by_name = {r['name']: r for r in rows}
    ours, peer = by_name.get('ours rti_split'), by_name.get('do-mpc')
    if split is None:
        return
    median, p99 = ours['wall'][0], ours['wall_p99_ms']
    ratio = peer['wall'][0] / median if peer else math.nan
    same = '' if peer is None else ('same outcome' if peer['success'] == ours['success'] else 'DIFFERENT outcome')
    verdict = all([median <= SPLIT_TARGET['median_ms'], p99 <= SPLIT_TARGET['p99_ms'], ratio >= SPLIT_TARGET['do-mpc']])
    phases = 1e3 * np.median(np.vstack([run[1:] for run in split.phases]), axis=0)
    print(f'\nissue 13 target 1, ours rti_split (wall: feedback + preparation): median {median:.3f} ms '
          f'(<= {SPLIT_TARGET["median_ms"]:g}), p99 {p99:.3f} ms (<= {SPLIT_TARGET["p99_ms"]:g}), do-mpc / ours '
          f'{ratio:.1f}x (>= {SPLIT_TARGET["do-mpc"]:g}x): {"met" if verdict else "NOT met"}; the feedback phase '
          f'alone (solver) {ours["solver"][0]:.3f} ms median; {same}')
    print(f'  its phases, medians: ControlLoop.step to the command {phases[0]:.3f} ms (the feedback QP in it), '
          f'after_command (the step\'s horizon from the QP) {phases[1]:.3f} ms, prepare (warm start, '
          f'linearization, condensing) {phases[2]:.3f} ms')


def git_state() -> str:
    """HEAD and the uncommitted files of the core, as measured."""
    def git(*args):
        return subprocess.run(['git', '-C', str(ROOT), *args], capture_output=True, text=True).stdout
    dirty = [line[3:] for line in git('status', '--porcelain', 'nmpc_ros', 'config').splitlines()]
    head = git('rev-parse', '--short', 'HEAD').strip()
    return f'HEAD {head}' + (f', uncommitted: {", ".join(dirty)}' if dirty else '')


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--runs', type=int, default=3, help='closed loops per controller (>= 1), pooled')
    ap.add_argument('--dompc-lterm', choices=('interval', 'integrand'), default='interval',
                    help="do-mpc's lterm: dt·L (default; the same problem) or L (unscaled)")
    ap.add_argument('--jit', action='store_true', help="add ours fatrop+jit (a C compiler; ~1 min build per run)")
    ap.add_argument('--only', nargs='+', metavar='NAME',
                    help="only these controllers, e.g. --only 'ours rti_split' do-mpc (default: all; dθ is then "
                         'against the first)')
    args = ap.parse_args()
    start = time.perf_counter()
    print(f'command: {shlex.join([Path(sys.executable).name, *sys.argv])}   '
          f'({versions(("casadi", "do-mpc"))}; core {git_state()})')
    print(f'at start: {machine.state()}')
    p0 = node_params('fatrop')
    p = problem_of(p0, problems.model_of(p0))
    print(f'problem: {p}; plant: Kelly equations, RK4 at 1 ms, ZOH\n')
    controllers = [Ours(s) for s in OURS] + ([Ours('fatrop', JIT, '+jit')] if args.jit else [])
    controllers += peers(p, args.dompc_lterm)
    if args.only:
        unknown = set(args.only) - {c.name for c in controllers}
        if unknown:
            raise SystemExit(f'bench: no controller {", ".join(sorted(unknown))}; known: '
                             f'{", ".join(c.name for c in controllers)}')
        controllers = [c for c in controllers if c.name in args.only]
    plant = Plant(p)
    runs = [run_once(controllers, p, plant, r) for r in range(args.runs)]
    reference = [run.get('ours fatrop', run[controllers[0].name]) for run in runs]
    rows = [summarize(c.name, [run[c.name] for run in runs], reference, p.u_max) for c in controllers]
    print_table(rows)
    print(LEGEND)
    print_ratios(rows)
    print_split_target(rows, next((c for c in controllers if c.name == 'ours rti_split'), None))
    print(f'\nat end: {machine.state()}; total benchmark time {time.perf_counter() - start:.0f} s')


if __name__ == '__main__':
    main()
