"""ament_python package nmpc_ros: core library, nodes, CLI and the MuJoCo simulator node."""
import os
from glob import glob

from setuptools import find_packages, setup
from setuptools.command.develop import develop
from setuptools.command.install import install

PACKAGE = 'nmpc_ros'
INTERFACES = 'nmpc_interfaces'  # built from ./nmpc_interfaces, before this package


def interfaces_missing() -> bool:
    """True if nmpc_interfaces is not in the ament index of AMENT_PREFIX_PATH (where colcon puts the
    package's dependencies, and `make setup` the venv)."""
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    marker = os.path.join('share', 'ament_index', 'resource_index', 'packages', INTERFACES)
    return not any(os.path.isfile(os.path.join(p, marker)) for p in prefixes)


def checked(command):
    """``command`` (install, develop) refusing to install nmpc_ros without nmpc_interfaces, with the fix.

    A plain ``colcon build`` gets here without it: colcon never looks for packages inside a package's
    folder, and nmpc_interfaces/ sits inside this one (whose files must stay at the repository's top).
    """
    class Checked(command):
        def run(self):
            if interfaces_missing():
                here = os.path.dirname(os.path.realpath(__file__))
                raise SystemExit(
                    f'error: {PACKAGE} needs {INTERFACES}, which is not in the ament index: colcon does not discover '
                    f'packages nested in another package\'s folder. Build both from the workspace root with\n'
                    f'    colcon build --base-paths . {os.path.join(here, INTERFACES)}\n'
                    f'(or add that path to base-paths in ~/.colcon/defaults.yaml), or build {INTERFACES} '
                    f'first and put its prefix on AMENT_PREFIX_PATH (`make setup` does both, for a venv).')
            super().run()
    return Checked


setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(include=['nmpc_ros', 'nmpc_ros.*', 'sim_node', 'sim_node.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
        ('share/' + PACKAGE + '/config/models', glob('config/models/*.xml')),
        ('share/' + PACKAGE + '/config/dds', glob('config/dds/*.xml')),
        ('share/' + PACKAGE + '/launch', glob('launch/*.launch.py')),
    ],
    package_data={'nmpc_ros.codegen': ['c/*']},
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='nmpc_ros maintainers',
    maintainer_email='maintainers@nmpc-ros.dev',
    description='NMPC and trajectory optimization (CasADi) with a MuJoCo simulator, as ROS 2 nodes.',
    license='Apache-2.0',
    cmdclass={'install': checked(install), 'develop': checked(develop)},
    entry_points={
        'console_scripts': [
            'sim_node = nmpc_ros.nodes.entry:sim_node',   # (entry: quiet Ctrl-C while importing)
            'nmpc_node = nmpc_ros.nodes.entry:nmpc_node',
            'planner_node = nmpc_ros.nodes.entry:planner_node',
            'nmpc-ros = nmpc_ros.cli.main:main',
        ],
    },
)
