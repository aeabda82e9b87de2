"""Start the nmpc_ros nodes for one robot on a full ROS 2 install.

    ros2 launch nmpc_ros nmpc_ros.launch.py robot:=cartpole mode:=track

Each node gets the parameters of share/nmpc_ros/config/<robot>.yaml. If any node exits, the launch shuts
down, as ``nmpc-ros launch`` does. (On a pip-only machine without ``launch``, use ``nmpc-ros launch``.)
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from nmpc_ros import config

PACKAGE = 'nmpc_ros'
# Executables in lib/nmpc_ros, started in this order (those the robot's config has a section for).
NODES = ['sim_node', 'planner_node', 'nmpc_node']


def nodes(context):
    params = str(config.robot_file(LaunchConfiguration('robot').perform(context)))  # names the known robots
    mode = LaunchConfiguration('mode').perform(context)
    extra = {'nmpc_node': [{'mode': mode}] if mode else []}
    return [Node(package=PACKAGE, executable=name, name=name, parameters=[params] + extra.get(name, []),
                 output='screen', on_exit=Shutdown(reason=f'{name} exited'))
            for name in NODES if config.has_section(params, name)]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('robot', default_value='cartpole', description='config/<robot>.yaml to use'),
        DeclareLaunchArgument('mode', default_value='', description="nmpc_node mode: setpoint, track, tvlqr, "
                              "open_loop ('' = the config's)"),
        OpaqueFunction(function=nodes),
    ])
