"""``nmpc-ros lqr-tree``: grow an LQR-tree over the robot's box of initial states, save it, verify it on MuJoCo."""
import json
import time

import numpy as np

from .. import config, planner, problems
from ..control.reference import PlanReference
from ..control.tvlqr import TVLQR
from ..verification import funnel, roa, settings, simulation
from ..verification.funnel import Branch
from ..verification.lqr_tree import OUTSIDE, Tree, TreeController, grow
from .arguments import output_file


def add_parser(sub):
    p = sub.add_parser('lqr-tree', help='grow an LQR-tree (plans, TVLQR, funnels), verify its coverage on MuJoCo')
    p.add_argument('--robot', default='pendulum', help='config/<robot>.yaml with an nmpc_ros_verification section')
    p.add_argument('--coverage', type=float, default=0.95, help='target fraction of covered samples (default 0.95)')
    p.add_argument('--budget', type=int, default=40, help='most plans to try (default 40)')
    p.add_argument('--verify', type=int, default=1000, help='fresh random starts simulated with the tree (default 1000)')
    p.add_argument('--seed', type=int, default=0, help='random seed (default 0)')
    p.add_argument('--out', metavar='TREE', required=True, help='write the tree here (.npz)')
    p.add_argument('--json', metavar='FILE', help='write growth and verification figures as JSON')
    p.add_argument('--plot', metavar='FILE', help='write a PNG of the tree and its funnels in the (angle, rate) plane')
    p.set_defaults(run=run)


def builder(p, model, goal):
    """plan_branch(x0) for grow: a Hermite-Simpson plan to the goal and its TVLQR. The goal's angles are
    tried at the nearest turn, then one turn ahead in the direction of motion, then one turn behind."""
    pl = planner.Planner(planner.configured(p['robot']))
    dt, T = p['control_dt'], p['tree_horizon']
    angles = np.isin(np.arange(model.nx), goal.angles)
    rates = np.isin(np.arange(model.nx), np.asarray(goal.angles, int) + model.nq)

    def plan_branch(x0):
        nearest = goal.x_goal + np.where(angles, x0 - goal.x_goal - roa.wrapped((x0 - goal.x_goal)[None],
                                                                                   goal.angles)[0], 0)
        ahead = np.zeros(model.nx)
        ahead[angles] = 2 * np.pi * np.where(x0[rates] >= 0, 1.0, -1.0)
        for target in (nearest, nearest + ahead, nearest - ahead):
            plan = pl.plan(start=x0, goal=target, horizon=T, knots=p['tree_knots'],
                           dense_samples=int(round(T / dt)) + 1)
            if plan.success:
                tv = TVLQR(model, PlanReference(*plan.dense), p['Q'], p['R'], angles=list(goal.angles))
                return Branch.from_tvlqr(tv, dt)
        return None
    return plan_branch


def run(args) -> int:
    if not 0 < args.coverage <= 1 or args.budget < 1 or args.verify < 0:
        raise ValueError('--coverage must be in (0, 1], --budget >= 1, --verify >= 0')
    for option in ('--out', '--json', '--plot'):
        output_file(option, getattr(args, option[2:]))
    p = settings.configured(args.robot)
    model = problems.model_of(p)
    goal = settings.goal_controller(model, p)
    box = settings.box(model, p)
    rng = np.random.default_rng(args.seed)
    cert = roa.certify(model, goal)
    tree = Tree(args.robot, goal, cert.rho)
    simulate = lambda pol, x0, T, t0: simulation.model_closed_loop(model, pol, x0, T, p['control_dt'], t0,  # noqa: E731
                                                                   substeps=2)
    stats = grow(tree, builder(p, model, goal), simulate, box, rng, args.coverage, args.budget)
    tree.save(args.out)
    print(f'{args.robot}: {stats["branches"]} branches from {stats["samples"]} samples in {stats["seconds"]:.0f} s, '
          f'{stats["window_coverage"]:.0%} of the last samples covered; saved to {args.out}')
    tried, kept = np.sum([funnel.verify(b, goal, cert.rho, simulate, rng) for b in tree.branches], axis=0)
    print(f'funnels: {kept}/{tried} fresh samples inside them stayed in them until the goal region '
          f'({kept / tried:.1%}, CasADi model)')
    lo, hi = box
    starts = lo + (hi - lo) * rng.random((args.verify, model.nx))
    ctl = TreeController(tree, args.verify)
    t0 = time.perf_counter()
    outside0 = tree.locate(starts)[0] < 0
    outside0 &= tree.goal.V(starts) > tree.rho_goal
    left = np.zeros(args.verify, bool)

    def policy(t, x):  # the tree's command, noting every start that ever leaves all funnels
        u = ctl(t, x)
        left[:] |= ctl.mode == OUTSIDE
        return u
    xs = simulation.mujoco_closed_loop(config.resolve(p['mjcf']), policy, starts, p['tree_horizon'] + p['settle_time'],
                                       p['control_dt'])
    ok = roa.converged(goal, xs[-1], p['tolerance']) & ~left  # the goal reached, by the tree alone
    result = dict(stats, robot=args.robot, rho_goal=cert.rho, funnel_samples=int(tried), funnel_samples_ok=int(kept),
                  verify_starts=args.verify,
                  verify_converged=int(np.sum(ok)), verify_fraction=float(np.mean(ok)) if args.verify else None,
                  verify_started_outside=int(np.sum(outside0)), verify_seconds=time.perf_counter() - t0,
                  left_the_funnels=int(np.sum(left)), failures=starts[~ok].tolist())
    print(f'verification on MuJoCo: {int(np.sum(ok))}/{args.verify} fresh starts reached the goal '
          f'without leaving the funnels ({result["verify_fraction"]:.1%}); {int(np.sum(outside0))} started outside '
          f'every funnel, {int(np.sum(left))} were outside at some time; '
          f'{result["verify_seconds"]:.0f} s')
    for x in starts[~ok][:20]:
        print(f'  failed from {np.round(x, 3).tolist()}')
    if args.json:
        with open(args.json, 'w') as f:
            json.dump(result, f, indent=1)
    if args.plot:
        from ..verification.plots import plot_tree
        plot_tree(args.plot, model, tree, starts, ok)
    return 0 if not args.verify or result['verify_fraction'] >= args.coverage else 1
