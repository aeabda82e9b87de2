"""`ros2 run` and `ros2 launch` on the default set-up (AMENT_PREFIX_PATH = the venv), without the tools.

The `ros2` CLI and launch_ros are not installable here, so their look-ups are restated from their sources
(Jazzy): ros2run/ros2pkg walk `<prefix>/lib/<package>` for executable files with that name; launch_ros'
ExecutableInPackage needs that folder and searches it like `which`; ros2launch walks
`<prefix>/share/<package>` for the launch file's name. The prefix comes from the ament index, as in
all three. The launch file itself is evaluated with stand-ins for the few `launch` classes it uses, and the
nodes it describes are started with the command line launch_ros builds for them; their parameters are read
back from the running nodes.
"""
import importlib.util
import os
import shutil
import sys
import types
from importlib.metadata import distribution
from pathlib import Path

import pytest
import yaml
from ament_index_python.packages import get_package_prefix, get_package_share_directory
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from nmpc_ros import config, launch_args
from rosproc import BIN

PACKAGE = 'nmpc_ros'
CONSOLE_SCRIPTS = sorted(e.name for e in distribution(PACKAGE).entry_points if e.group == 'console_scripts')


def ros2run_executable(package: str, name: str) -> str:
    """ros2run.api.get_executable_path over ros2pkg.api.get_executable_paths."""
    base = os.path.join(get_package_prefix(package), 'lib', package)
    found = []
    for dirpath, dirnames, filenames in os.walk(base):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith('.'))
        found += [os.path.join(dirpath, f) for f in sorted(filenames)
                  if os.access(os.path.join(dirpath, f), os.X_OK) and f == name]
    assert len(found) == 1, f'ros2 run {package} {name}: found {found} under {base}'
    return found[0]


def launch_ros_executable(package: str, name: str) -> str:
    """launch_ros.substitutions.ExecutableInPackage.perform."""
    libexec = os.path.join(get_package_prefix(package), 'lib', package)
    assert os.path.exists(libexec), f"libexec directory '{libexec}' does not exist"
    found = shutil.which(name, path=libexec)
    assert found, f"executable '{name}' not found on the libexec directory '{libexec}'"
    return found


def ros2launch_file(package: str, name: str) -> str:
    """ros2launch.api.get_share_file_path_from_package: exactly one file of that name in the share folder."""
    found = [os.path.join(root, f) for root, _, files in os.walk(get_package_share_directory(package))
             for f in files if f == name]
    assert len(found) == 1, f'{name} in the share folder of {package}: {found}'
    return found[0]


def launch_ros_argv(spec: dict) -> list:
    """The command launch_ros.actions.Node(package='nmpc_ros', **spec) runs: executable, node name and
    namespace, a --params-file per parameters entry (all files here: a dict would land under /**), then
    the remappings."""
    argv = [launch_ros_executable(PACKAGE, spec['executable']), '--ros-args', '-r', f'__node:={spec["name"]}']
    if spec.get('namespace'):
        argv += ['-r', f'__ns:={spec["namespace"]}']
    for entry in spec['parameters']:
        assert isinstance(entry, str) and os.path.isfile(entry), entry
        argv += ['--params-file', entry]
    for old, new in spec.get('remappings', []):
        argv += ['-r', f'{old}:={new}']
    return argv


def launch_file_nodes(configurations: dict) -> list:
    """The launch_ros Node keyword arguments that ``nmpc_ros.launch.py`` gives for the launch arguments
    ``configurations`` (name -> text; the declared defaults fill the rest)."""
    def stand_in(**attributes):
        return types.SimpleNamespace(**attributes)

    modules = {
        'launch': stand_in(LaunchDescription=list),
        'launch.actions': stand_in(
            DeclareLaunchArgument=lambda name, default_value, description: stand_in(
                name=name, default=default_value, description=description),
            OpaqueFunction=lambda function: stand_in(function=function), Shutdown=lambda reason: reason),
        'launch.substitutions': stand_in(LaunchConfiguration=lambda name: stand_in(
            perform=lambda context: context.launch_configurations[name])),
        'launch_ros': stand_in(), 'launch_ros.actions': stand_in(Node=lambda **kwargs: kwargs),
    }
    saved = {name: sys.modules.get(name) for name in modules}
    sys.modules.update(modules)
    try:
        spec = importlib.util.spec_from_file_location('launch_file', ros2launch_file(PACKAGE, 'nmpc_ros.launch.py'))
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        entities = module.generate_launch_description()
    finally:
        for name, old in saved.items():
            sys.modules.pop(name) if old is None else sys.modules.__setitem__(name, old)
    declared = {e.name: e.default for e in entities if hasattr(e, 'default')}
    assert declared == {name: default for name, default, _ in launch_args.ARGUMENTS}
    assert set(configurations) <= set(declared), configurations
    context = types.SimpleNamespace(launch_configurations=dict(declared, **configurations))
    return [node for e in entities if hasattr(e, 'function') for node in e.function(context)]


@pytest.mark.parametrize('name', CONSOLE_SCRIPTS)
def test_ros2_run_and_launch_ros_find_every_executable(name):
    path = ros2run_executable(PACKAGE, name)
    assert path == launch_ros_executable(PACKAGE, name) == os.path.join(sys.prefix, 'lib', PACKAGE, name)
    assert os.path.realpath(path) == os.path.realpath(BIN / name)   # the console script pip installed


def test_ros2_launch_finds_the_launch_file():
    path = Path(ros2launch_file(PACKAGE, 'nmpc_ros.launch.py'))
    assert path.parent == Path(sys.prefix) / 'share' / PACKAGE / 'launch'


def argument_files(nodes: list) -> dict:
    """{node name: the parameters its files after the robot's give it}."""
    return {n['name']: {k: v for f in n['parameters'][1:] for k, v in
                        yaml.safe_load(Path(f).read_text())[n['name']]['ros__parameters'].items()} for n in nodes}


def test_launch_file_describes_the_configured_nodes_with_the_argument_files_last():
    default = launch_file_nodes({})
    assert [n['name'] for n in default] == ['sim_node', 'planner_node', 'nmpc_node']
    robot_file = str(config.robot_file('cartpole'))
    assert all(n['package'] == PACKAGE and n['parameters'][0] == robot_file for n in default)
    assert argument_files(default) == {'sim_node': {}, 'planner_node': {'use_sim_time': True},
                                       'nmpc_node': {'use_sim_time': True}}
    assert argument_files(launch_file_nodes({'mode': 'track', 'use_sim_time': 'false'})) == {
        'sim_node': {}, 'planner_node': {'use_sim_time': False}, 'nmpc_node': {'use_sim_time': False, 'mode': 'track'}}
    assert [n['name'] for n in launch_file_nodes({'robot': 'pendulum'})] == ['sim_node', 'planner_node', 'nmpc_node']
    with pytest.raises(config.ParameterError, match='use_sim_time: must be true or false'):
        launch_file_nodes({'use_sim_time': 'yes'})


def test_every_launch_argument_takes_effect_in_the_running_node(ros, spawn):
    """robot:=pendulum, mode:=track and use_sim_time (default true), read back from sim_node and nmpc_node
    started as launch_ros would."""
    sim = next(n for n in launch_file_nodes({'robot': 'pendulum'}) if n['name'] == 'sim_node')
    spawn(launch_ros_argv(sim))
    ros.messages(JointState, '/joint_states', 1, timeout=30.0)
    assert ros.parameters('sim_node', ['robot', 'mjcf']) == {'robot': 'pendulum', 'mjcf': 'models/pendulum.xml'}
    nmpc = next(n for n in launch_file_nodes({'mode': 'track'}) if n['name'] == 'nmpc_node')
    spawn(launch_ros_argv(nmpc))
    ros.messages(Float64MultiArray, '/effort_controller/commands', 1, timeout=30.0)
    assert ros.parameters('nmpc_node', ['mode', 'use_sim_time', 'rate']) == \
        {'mode': 'track', 'use_sim_time': True, 'rate': 50.0}
