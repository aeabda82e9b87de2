"""ament_python package nmpc_ros: core library, nodes, CLI and the MuJoCo simulator node."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'nmpc_ros'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(include=['nmpc_ros', 'nmpc_ros.*', 'sim_node', 'sim_node.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
        ('share/' + PACKAGE + '/config/models', glob('config/models/*.xml')),
        ('share/' + PACKAGE + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='nmpc_ros maintainers',
    maintainer_email='maintainers@nmpc-ros.dev',
    description='NMPC and trajectory optimization (CasADi) with a MuJoCo simulator, as ROS 2 nodes.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sim_node = sim_node.node:main',
            'nmpc_node = nmpc_ros.nodes.nmpc_node:main',
            'planner_node = nmpc_ros.nodes.planner_node:main',
            'nmpc-ros = nmpc_ros.cli.main:main',
        ],
    },
)
