"""What ``launch/nmpc_ros.launch.py`` starts, as plain data (no ``launch`` import, so it is testable here).

Each launch argument takes effect through a parameters file of the node it concerns, keyed by that node's
name and given after the robot's file: for one node, ROS 2 applies the ``/**`` section of every file
before the node's own sections, and a later file's section beats an earlier one. (A plain dict in
launch_ros' ``parameters`` would go under ``/**`` and lose to the robot file's node section.)

With a ``namespace`` (e.g. robot1) every node runs as /robot1/<node>, so all of its relative topics and
services move under /robot1, and its /clock is remapped to /robot1/clock, the clock its own simulator
publishes (each simulator has a time of its own; /diagnostics stays global). A section keyed by a plain
node name (``nmpc_node:``, as in config/<robot>.yaml) does not reach /robot1/nmpc_node (rcl matches the
full name, or ``/**``), so each node then gets one file keyed by its full name with everything it would
have had.
"""
import tempfile

import yaml
from rclpy.validate_namespace import InvalidNamespaceException, validate_namespace

from . import config

NODES = ('sim_node', 'planner_node', 'nmpc_node')   # executables in lib/nmpc_ros, started in this order
# (name, default, description) of each launch argument.
ARGUMENTS = (
    ('robot', 'cartpole', 'config/<robot>.yaml to use'),
    ('mode', '', "nmpc_node mode: setpoint, track, tvlqr, open_loop ('' = the config's)"),
    ('use_sim_time', 'true', "planner_node and nmpc_node run on sim_node's /clock (true) or wall time (false)"),
    ('namespace', '', "put the robot's nodes under this namespace, e.g. robot1 (/robot1/joint_states, ...; "
                      "its clock /robot1/clock); '' = none"),
)
SIM_TIME_NODES = ('planner_node', 'nmpc_node')   # sim_node is the clock itself


def overrides(arguments: dict) -> dict:
    """{node: {parameter: value}} that the launch arguments (name -> text) set beyond the robot's file."""
    sim_time = arguments.get('use_sim_time') or ARGUMENTS[2][1]
    if sim_time not in ('true', 'false'):
        raise config.ParameterError(f'use_sim_time: must be true or false, got {sim_time!r}')
    out = {n: {'use_sim_time': sim_time == 'true'} for n in SIM_TIME_NODES}
    if arguments.get('mode'):
        out['nmpc_node']['mode'] = arguments['mode']
    return out


def namespace(text: str) -> str:
    """'' (none) or the absolute namespace that ``text`` names ('robot1' or '/robot1' -> '/robot1');
    raises ParameterError with rcl's reason for a name ROS refuses."""
    name = text if text.startswith('/') else '/' + text
    if name == '/':
        return ''
    try:
        validate_namespace(name)
    except InvalidNamespaceException as e:
        raise config.ParameterError(f'namespace {text!r}: {e}') from None
    return name


def remappings(ns: str) -> list:
    """[(from, to)] for each node of a robot in namespace ``ns``: its simulator's clock."""
    return [('/clock', f'{ns}/clock')]


def node_file(node: str, values: dict, folder=None) -> str:
    """Path of a new parameters file in ``folder`` (None: the temp folder) giving ``values`` (nested or dotted
    names) to ``node`` only, a name or a full name /robot1/nmpc_node. The caller removes it (the launch file
    leaves it in the temp folder, as launch_ros leaves its own)."""
    prefix = f'nmpc_ros_{node.strip("/").replace("/", "_")}_'
    with tempfile.NamedTemporaryFile('w', prefix=prefix, suffix='.yaml', dir=folder, delete=False) as f:
        yaml.safe_dump({node: {'ros__parameters': config.unflatten(values)}}, f)
        return f.name


def nodes(arguments: dict) -> list:
    """[{executable, name, parameters} (and namespace, remappings)] for launch_ros' Node, one per node the
    robot's file configures; ``arguments`` maps each name of ARGUMENTS to its text (missing: the default)."""
    robot_params = str(config.robot_file(arguments.get('robot') or ARGUMENTS[0][1]))  # names the known robots
    extra, ns = overrides(arguments), namespace(arguments.get('namespace', ''))
    configured = [n for n in NODES if config.has_section(robot_params, n)]
    if not ns:
        return [{'executable': n, 'name': n,
                 'parameters': [robot_params] + ([node_file(n, extra[n])] if n in extra else [])} for n in configured]
    return [{'executable': n, 'name': n, 'namespace': ns, 'remappings': remappings(ns),
             'parameters': [node_file(f'{ns}/{n}', {**config.node_values(robot_params, n), **extra.get(n, {})})]}
            for n in configured]
