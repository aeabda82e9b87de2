"""``nmpc-ros plan``: solve a trajectory optimization in-process, or through the running planner node.

Defaults (method, knots, horizon, start, goal) come from the robot's config in both modes, so that the
two give the same answer to the same command line. A plan is an answer, not a command: only with
``--execute`` is it handed to the running controller (nmpc_node's ~/plan topic).
"""
import json
import sys

import numpy as np

from .. import planner, problems
from ..plotting import plot_trajectory
from .arguments import output_file, positive_seconds, seconds

DENSE_PLOT = 400
JSON_KEYS = ('success', 'method', 'robot', 't', 'x', 'u', 'cost', 'solve_time_s', 'iterations')


def add_parser(sub):
    p = sub.add_parser('plan', help='optimize a trajectory (in-process, or --service through planner_node)')
    p.add_argument('--robot', default='cartpole', help='config/<robot>.yaml (default cartpole)')
    p.add_argument('--method', choices=sorted(planner.METHODS), help='transcription, ilqr/ddp or flatness (default: the config\'s)')
    p.add_argument('--knots', type=int, help='number of intervals N (default: the config\'s)')
    time = p.add_mutually_exclusive_group()
    time.add_argument('--horizon', type=float, help='final time T [s] (default: the config\'s)')
    time.add_argument('--free-time', action='store_true', help='free final time within the config\'s time_bounds '
                      '(default: as the config says)')
    p.add_argument('--start', type=float, nargs='+', help='initial state, state order (default: the config\'s)')
    p.add_argument('--goal', type=float, nargs='+', help='final state; nan leaves a component free')
    p.add_argument('--json', metavar='FILE', help='write the result as JSON')
    p.add_argument('--plot', metavar='FILE', help='write a PNG of states and controls against time')
    p.add_argument('--service', action='store_true', help='ask the running planner node instead of solving here')
    p.add_argument('--service-name', default='/planner_node/plan_trajectory',
                   help='with --service: the planner\'s action (the service\'s twin) to ask; it reports progress')
    p.add_argument('--wait', type=seconds, default=10.0, help='with --service: how long to wait for it [s]')
    p.add_argument('--timeout', type=positive_seconds, default=600.0,
                   help='with --service: give up when no answer comes within this long [s] (default 600)')
    p.add_argument('--progress', type=seconds, default=1.0, metavar='SECONDS',
                   help='print the solver\'s iterations of a solve running longer than this (default 1 s)')
    p.add_argument('--execute', metavar='CONTROLLER', nargs='?', const='/nmpc_node',
                   help='plan from the robot\'s current state (unless --start) and hand a successful plan to the '
                        'running controller (default /nmpc_node) on its ~/plan topic; prints whether it follows it '
                        '(track/tvlqr/open_loop modes; it must start near the current state)')
    p.set_defaults(run=run)


def progress(after: float = 1.0, every: float = 0.5):
    """A solver listener that prints the iterations of a solve taking longer than ``after`` s (stderr),
    at most every ``every`` s."""
    last = [-float('inf')]

    def listener(iteration, objective, violation, elapsed):
        if elapsed >= after and elapsed - last[0] >= every:
            last[0] = elapsed
            print(f'  iteration {iteration}: objective {objective:.6g}, constraint violation {violation:.2e} '
                  f'({elapsed:.1f} s)', file=sys.stderr, flush=True)
        return False
    return listener


def run(args) -> int:
    cfg = planner.configured(args.robot)
    request = dict(start=args.start, goal=args.goal, knots=args.knots or cfg['knots'],
                   method=args.method or cfg['method'], horizon=args.horizon,
                   free_final_time=True if args.free_time else None, robot=args.robot)
    dense = DENSE_PLOT if args.plot or args.execute else 0
    try:   # before the solve, not after it
        output_file('--json', args.json)
        output_file('--plot', args.plot)
    except ValueError as e:
        print(f'invalid option: {e}', file=sys.stderr)
        return 1
    if args.horizon is not None and not args.horizon > 0:
        print(f'invalid request: horizon: must be > 0 s, got {args.horizon}', file=sys.stderr)
        return 1
    if args.service and args.knots is not None and not 0 <= args.knots < 2 ** 32:  # (the request's uint32)
        print(f"invalid request: knots: must be within [{planner.MIN_KNOTS}, the planner's max_knots], got "
              f'{args.knots}', file=sys.stderr)
        return 1
    model = problems.model_of(cfg)
    if args.execute and args.start is None:  # a plan to follow starts where the robot is
        from . import service_call
        try:
            namespace = service_call.split_name(args.execute)[0]   # the controller's robot
            request['start'] = service_call.current_state(model, args.wait, namespace).tolist()
        except TimeoutError as e:
            print(e, file=sys.stderr)
            return 1
    if args.service:
        from . import service_call
        try:
            result = service_call.plan(args.service_name, request, dense, args.wait, progress(args.progress),
                                         args.timeout)
        except TimeoutError as e:
            print(e, file=sys.stderr)
            return 1
        if result is None or not result['t']:
            print(result['message'] if result else 'no answer', file=sys.stderr)
            return 1
    else:
        try:
            plan = planner.Planner(cfg).plan(dense_samples=dense, listener=progress(args.progress), **request)
        except planner.PlanRequestError as e:
            print(f'invalid request: {e}', file=sys.stderr)
            return 1
        result = dict(plan.to_json(), dense=plan.dense)
    result.update(robot=args.robot, method=request['method'])
    print(result['message'])
    if args.execute and result['success']:
        from . import service_call
        try:
            accepted, verdict = service_call.execute(args.execute, model.joint_names, result, args.wait)
        except TimeoutError as e:
            print(e, file=sys.stderr)
            return 1
        print(f'{args.execute}: {verdict}', file=sys.stdout if accepted else sys.stderr)
        if not accepted:
            return 1
    if args.json:
        with open(args.json, 'w') as f:
            json.dump({k: result[k] for k in JSON_KEYS}, f, indent=1)
    if args.plot and result['t']:
        plot_trajectory(args.plot, np.array(result['t']), np.array(result['x']), np.array(result['u']),
                        model.state_names, model.control_names,
                        f'{args.robot}: {request["method"]}, cost {result["cost"]:.4g}', dense=result['dense'], nq=model.nq)
    return 0 if result['success'] else 1
