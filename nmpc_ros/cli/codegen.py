"""``nmpc-ros codegen``: the C sources of a robot's NMPC step (nmpc_ros/codegen), ready for `make`."""
import shutil
from pathlib import Path

from .. import config, problems
from ..codegen import sources
from ..control import settings
from ..control.nmpc import NMPC
from .arguments import output_folder


def add_parser(sub):
    p = sub.add_parser('codegen', help="write self-contained C code of a robot's NMPC step (RTI), with a "
                                       'header, a Makefile and an example')
    p.add_argument('--robot', default='cartpole', help='config/<robot>.yaml (default cartpole)')
    p.add_argument('--out', required=True, help='folder to write the sources to (created)')
    p.set_defaults(run=run)


def run(args) -> int:
    output_folder('--out', args.out)
    if not config.has_section(config.robot_file(args.robot), 'nmpc_node'):
        raise ValueError(f'{args.robot}: no nmpc_node section to generate a controller from')
    params = settings.configured(args.robot, solver='codegen')
    model = problems.model_of(params)
    resolved = settings.resolve(model, params)
    # built (and compiled, once) exactly as the 'codegen' solver: the cache entry holds checked sources
    step = NMPC(model, params, params['horizon_steps'], params['dt'], params['method']).solver.solver
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    built = step.library.parent
    names = sorted(f.name for f in built.iterdir() if f.suffix in ('.c', '.h') or f.name == 'Makefile')
    for name in names:
        shutil.copyfile(built / name, out / name)
    sources.write_target(out, resolved['setpoint'], resolved['setpoint_control'])
    print(f'{args.robot}: wrote {", ".join(names + ["example_target.h"])} to {out}\n'
          f'build: make -C {out}    run: {out}/example [-v] [steps] [x0 ...]')
    return 0
