"""Start the nmpc_ros nodes for one robot on a full ROS 2 install.

    ros2 launch nmpc_ros nmpc_ros.launch.py robot:=cartpole mode:=track

Each node gets the parameters of share/nmpc_ros/config/<robot>.yaml. If any node exits, the launch shuts
down, as ``nmpc-ros launch`` does. (On a pip-only machine without ``launch``, use ``nmpc-ros launch``.)
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = 'nmpc_ros'
# Executables in lib/nmpc_ros, started in this order.
NODES = ['sim_node', 'planner_node', 'nmpc_node']


def robot_config(robot: str) -> str:
    """share/nmpc_ros/config/<robot>.yaml, or a clear error naming the robots that exist."""
    folder = os.path.join(get_package_share_directory(PACKAGE), 'config')
    path = os.path.join(folder, robot + '.yaml')
    if not os.path.isfile(path):
        known = sorted(f[:-len('.yaml')] for f in os.listdir(folder) if f.endswith('.yaml'))
        raise RuntimeError(f'unknown robot {robot!r}: no {path}; known robots: {", ".join(known)}')
    return path


def nodes(context):
    params = robot_config(LaunchConfiguration('robot').perform(context))
    mode = LaunchConfiguration('mode').perform(context)
    extra = {'nmpc_node': [{'mode': mode}] if mode else []}
    return [Node(package=PACKAGE, executable=name, name=name, parameters=[params] + extra.get(name, []),
                 output='screen', on_exit=Shutdown(reason=f'{name} exited')) for name in NODES]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('robot', default_value='cartpole', description='config/<robot>.yaml to use'),
        DeclareLaunchArgument('mode', default_value='', description="nmpc_node mode: setpoint, track, tvlqr, "
                              "open_loop ('' = the config's)"),
        OpaqueFunction(function=nodes),
    ])
