"""``nmpc-ros plan``: solve a trajectory optimization in-process, or through the running planner node.

Defaults (method, knots, horizon, start, goal) come from the robot's config in both modes, so that the
two give the same answer to the same command line.
"""
import json
import sys

import numpy as np

from .. import planner, problems
from ..plotting import plot_trajectory
from ..planner import METHODS

DENSE_PLOT = 400
JSON_KEYS = ('success', 'method', 'robot', 't', 'x', 'u', 'cost', 'solve_time_s', 'iterations')


def add_parser(sub):
    p = sub.add_parser('plan', help='optimize a trajectory (in-process, or --service through planner_node)')
    p.add_argument('--robot', default='cartpole', help='config/<robot>.yaml (default cartpole)')
    p.add_argument('--method', choices=sorted(METHODS), help='transcription or ilqr/ddp (default: the config\'s)')
    p.add_argument('--knots', type=int, help='number of intervals N (default: the config\'s)')
    time = p.add_mutually_exclusive_group()
    time.add_argument('--horizon', type=float, help='final time T [s] (default: the config\'s)')
    time.add_argument('--free-time', action='store_true', help='free final time within the config\'s time_bounds')
    p.add_argument('--start', type=float, nargs='+', help='initial state, state order (default: the config\'s)')
    p.add_argument('--goal', type=float, nargs='+', help='final state; nan leaves a component free')
    p.add_argument('--json', metavar='FILE', help='write the result as JSON')
    p.add_argument('--plot', metavar='FILE', help='write a PNG of states and controls against time')
    p.add_argument('--service', action='store_true', help='ask the running planner node instead of solving here')
    p.add_argument('--service-name', default='/planner_node/plan_trajectory', help='service to call with --service')
    p.add_argument('--wait', type=float, default=10.0, help='with --service: how long to wait for it [s]')
    p.set_defaults(run=run)


def run(args) -> int:
    cfg = planner.configured(args.robot)
    request = dict(start=args.start, goal=args.goal, knots=args.knots or cfg['knots'],
                   method=args.method or cfg['method'],
                   horizon=0.0 if args.free_time else (cfg['horizon'] if args.horizon is None else args.horizon))
    dense = DENSE_PLOT if args.plot else 0
    if args.service:
        from . import service_call
        result = service_call.plan(args.service_name, request, dense, args.wait)
        model = problems.model_of(cfg)
    else:
        pl = planner.Planner(cfg)
        try:
            plan = pl.plan(dense_samples=dense, **request)
        except planner.PlanRequestError as e:
            print(f'invalid request: {e}', file=sys.stderr)
            return 1
        result = dict(plan.to_json(), dense=plan.dense)
        model = pl.model
    result.update(robot=args.robot, method=request['method'])
    print(result['message'])
    if args.json:
        with open(args.json, 'w') as f:
            json.dump({k: result[k] for k in JSON_KEYS}, f, indent=1)
    if args.plot and result['t']:
        plot_trajectory(args.plot, np.array(result['t']), np.array(result['x']), np.array(result['u']),
                        model.state_names, model.control_names,
                        f'{args.robot}: {request["method"]}, cost {result["cost"]:.4g}', dense=result['dense'])
    return 0 if result['success'] else 1
