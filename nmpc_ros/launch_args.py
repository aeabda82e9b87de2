"""What ``launch/nmpc_ros.launch.py`` starts, as plain data (no ``launch`` import, so it is testable here).

Each launch argument takes effect through a parameters file of the node it concerns, keyed by that node's
name and given after the robot's file: for one node, ROS 2 applies the ``/**`` section of every file
before the node's own sections, and a later file's section beats an earlier one. (A plain dict in
launch_ros' ``parameters`` would go under ``/**`` and lose to the robot file's node section.)
"""
import tempfile

import yaml

from . import config

NODES = ('sim_node', 'planner_node', 'nmpc_node')   # executables in lib/nmpc_ros, started in this order
# (name, default, description) of each launch argument.
ARGUMENTS = (
    ('robot', 'cartpole', 'config/<robot>.yaml to use'),
    ('mode', '', "nmpc_node mode: setpoint, track, tvlqr, open_loop ('' = the config's)"),
    ('use_sim_time', 'true', "planner_node and nmpc_node run on sim_node's /clock (true) or wall time (false)"),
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


def node_file(node: str, values: dict) -> str:
    """Path of a new parameters file giving ``values`` to ``node`` only (left in the temp folder, as
    launch_ros leaves its own)."""
    with tempfile.NamedTemporaryFile('w', prefix=f'nmpc_ros_{node}_', suffix='.yaml', delete=False) as f:
        yaml.safe_dump({node: {'ros__parameters': values}}, f)
        return f.name


def nodes(arguments: dict) -> list:
    """[{executable, name, parameters}] for launch_ros' Node, one per node the robot's file configures;
    ``arguments`` maps each name of ARGUMENTS to its text (missing: the default)."""
    robot_params = str(config.robot_file(arguments.get('robot') or ARGUMENTS[0][1]))  # names the known robots
    extra = overrides(arguments)
    return [{'executable': n, 'name': n,
             'parameters': [robot_params] + ([node_file(n, extra[n])] if n in extra else [])}
            for n in NODES if config.has_section(robot_params, n)]
