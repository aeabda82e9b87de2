"""colcon builds nmpc_ros and nmpc_interfaces into a temporary workspace, with the layout ``ros2 run`` uses;
the installed sim_node starts from there and publishes /joint_states.

A plain ``colcon build`` cannot find nmpc_interfaces (colcon does not look inside a package's folder, and
nmpc_ros' files must stay at the repository's top), so it must fail loudly with the command that works;
the workspace is then built with exactly that command. The two builds take 20-75 s (machine load).
"""
import os
import re
import shlex
import shutil
import subprocess
import sys
import time

import pytest
from sensor_msgs.msg import JointState

from rosproc import BIN, REPO, node_argv, run, running

pytestmark = pytest.mark.slow   # two colcon builds, 20-75 s (make test-slow; CI runs it)
COPY_IGNORE = shutil.ignore_patterns('.venv', '.git', 'build', 'install', 'log', 'out', '__pycache__', '*.egg-info',
                                     '.pytest_cache')


def colcon(ws, args, env):
    """``colcon <args>`` run in the workspace ``ws`` (its own logs and settings) with the venv's CMake prefix."""
    argv = [BIN / 'colcon', '--log-base', ws / 'log'] + list(args) + [
        '--cmake-args', f'-DPython3_EXECUTABLE={sys.executable}', '-DBUILD_TESTING=OFF']
    env = dict(env, CMAKE_PREFIX_PATH=sys.prefix, COLCON_HOME=str(ws / 'colcon_home'))
    return run([str(a) for a in argv], timeout=600.0, cwd=ws, env=env)


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    """(workspace folder, build seconds) after the build the plain ``colcon build`` asks for."""
    ws = tmp_path_factory.mktemp('colcon_ws')
    shutil.copytree(REPO, ws / 'src' / 'nmpc_ros', ignore=COPY_IGNORE)
    # A ROS install where nmpc_interfaces was never built: the venv's copy out of the ament index (building
    # nmpc_ros does not need the index otherwise).
    env = {k: v for k, v in os.environ.items() if k != 'AMENT_PREFIX_PATH'}
    plain = colcon(ws, ['build'], env)
    output = plain.stdout + plain.stderr
    assert plain.returncode != 0, output[-5000:]
    fix = re.search(r'nmpc_ros needs nmpc_interfaces.*\n\s+(colcon build --base-paths [^\n]+)', output)
    assert fix, output[-5000:]
    shutil.rmtree(ws / 'build'), shutil.rmtree(ws / 'install')
    start = time.monotonic()
    result = colcon(ws, shlex.split(fix.group(1))[1:], os.environ)  # the ROS install (the venv) on the index again
    assert result.returncode == 0, (result.stdout + result.stderr)[-5000:]
    return ws, time.monotonic() - start


def sourced_env(ws) -> dict:
    """The environment a shell gets from ``. install/local_setup.sh`` on top of this one."""
    out = subprocess.run(['bash', '-c', f'. "{ws}/install/local_setup.sh" && env -0'], capture_output=True,
                         check=True).stdout.decode()
    return dict(item.split('=', 1) for item in out.split('\0') if '=' in item)


def test_colcon_installs_ros2_run_layout(workspace, record_property):
    ws, seconds = workspace
    install = ws / 'install'
    figure = f'colcon build of nmpc_interfaces + nmpc_ros: {seconds:.1f} s'
    print(figure)
    record_property('figure', figure)
    for exe in ('sim_node', 'nmpc-ros'):
        path = install / 'nmpc_ros' / 'lib' / 'nmpc_ros' / exe
        assert path.is_file() and os.access(path, os.X_OK), path
    for pkg in ('nmpc_ros', 'nmpc_interfaces'):
        assert (install / pkg / 'share' / 'ament_index' / 'resource_index' / 'packages' / pkg).is_file()
    share = install / 'nmpc_ros' / 'share' / 'nmpc_ros'
    for f in ('package.xml', 'config/cartpole.yaml', 'config/models/cartpole.xml', 'launch/nmpc_ros.launch.py'):
        assert (share / f).is_file(), f


def test_installed_sim_node_starts_and_publishes(ros, workspace):
    ws, _ = workspace
    install = ws / 'install'
    env = sourced_env(ws)
    # Resolve like `ros2 run nmpc_ros sim_node`: the ament index gives the prefix; Python imports come from it.
    probe = run([sys.executable, '-c', 'import sim_node, nmpc_interfaces.srv\n'
                 'from ament_index_python.packages import get_package_prefix as p\n'
                 'print(p("nmpc_ros")); print(sim_node.__file__); print(nmpc_interfaces.srv.__file__)'], env=env, cwd=ws)
    assert probe.returncode == 0, probe.stderr
    prefix, module, interfaces = probe.stdout.split()
    assert prefix == str(install / 'nmpc_ros')
    assert module.startswith(str(install / 'nmpc_ros')) and interfaces.startswith(str(install / 'nmpc_interfaces'))
    exe = os.path.join(prefix, 'lib', 'nmpc_ros', 'sim_node')
    params = os.path.join(prefix, 'share', 'nmpc_ros', 'config', 'cartpole.yaml')
    with running(node_argv(exe, params), env=env, cwd=ws) as p:
        msgs = ros.messages(JointState, '/joint_states', 20, timeout=30.0)
        assert p.interrupt() == 0, p.output
    assert all(list(m.name) == ['slider', 'hinge'] for m in msgs)
    assert 'joints slider, hinge' in p.output
