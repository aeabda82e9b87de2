"""``nmpc-ros prepare``: build the robot's controller once, so that its compiled solvers are cached."""
import time

from .. import config, problems
from ..control import settings
from ..control.supervisor import ControlLoop


def add_parser(sub):
    p = sub.add_parser('prepare', help="build (and cache) the solvers of a robot's controller ahead of use: the "
                                       'configured one and every other with jit: true in its solver_options')
    p.add_argument('--robot', default='cartpole', help='config/<robot>.yaml (default cartpole)')
    p.set_defaults(run=run)


def run(args) -> int:
    if not config.has_section(config.robot_file(args.robot), 'nmpc_node'):
        print(f'{args.robot}: no nmpc_node section, nothing to prepare')
        return 0
    params = settings.configured(args.robot)
    compiled = [name for name, options in problems.unflatten(params['solver_options']).items()
                if name != params['solver'] and isinstance(options, dict) and options.get('jit')]
    for solver in [params['solver']] + compiled:
        start = time.perf_counter()
        p = settings.configured(args.robot, solver=solver)
        ControlLoop(problems.model_of(p), p)
        print(f'{args.robot}: controller ready ({solver}) in {time.perf_counter() - start:.1f} s')
    return 0
