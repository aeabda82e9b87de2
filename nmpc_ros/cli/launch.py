"""``nmpc-ros launch``: the project's nodes as separate processes, with one robot's parameters."""
from . import processes

NODES = {'sim': 'sim_node', 'planner': 'planner_node'}
DEFAULT_NODES = ['sim', 'planner']


def add_parser(sub):
    p = sub.add_parser('launch', help='start the nodes for a robot; Ctrl-C stops them all')
    p.add_argument('--robot', default='cartpole', help='config/<robot>.yaml to use (default cartpole)')
    p.add_argument('--duration', type=float, default=0.0, help='stop after this many seconds (0 = until Ctrl-C)')
    p.add_argument('--nodes', nargs='+', choices=sorted(NODES), default=DEFAULT_NODES, help='which nodes to start')
    p.add_argument('--params', action='append', default=[], metavar='FILE',
                   help='extra ROS parameters file applied after the robot\'s (repeatable)')
    p.set_defaults(run=run)


def run(args) -> int:
    procs = processes.start(args.robot, [NODES[n] for n in args.nodes], args.params)
    return processes.supervise(procs, args.duration)
