"""``nmpc-ros prepare``: build the robot's controller once, so that its compiled solvers are cached."""
import time

from .. import config, problems
from ..control import settings
from ..control.supervisor import ControlLoop


def add_parser(sub):
    p = sub.add_parser('prepare', help="build (and cache) the solvers of a robot's controller ahead of use")
    p.add_argument('--robot', default='cartpole', help='config/<robot>.yaml (default cartpole)')
    p.set_defaults(run=run)


def run(args) -> int:
    if not config.has_section(config.robot_file(args.robot), 'nmpc_node'):
        print(f'{args.robot}: no nmpc_node section, nothing to prepare')
        return 0
    params = settings.configured(args.robot)
    start = time.perf_counter()
    ControlLoop(problems.model_of(params), params)
    print(f'{args.robot}: controller ready ({params["solver"]}) in {time.perf_counter() - start:.1f} s')
    return 0
