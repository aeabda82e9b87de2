"""Start the nmpc_ros nodes for one robot on a full ROS 2 install.

    ros2 launch nmpc_ros nmpc_ros.launch.py robot:=cartpole mode:=track

Each node gets the parameters of share/nmpc_ros/config/<robot>.yaml, then those the launch arguments set
(nmpc_ros/launch_args.py says which node each concerns). If any node exits, the launch shuts down, as
``nmpc-ros launch`` does. (On a pip-only machine without ``launch``, use ``nmpc-ros launch``.)
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from nmpc_ros import launch_args


def nodes(context):
    arguments = {name: LaunchConfiguration(name).perform(context) for name, _, _ in launch_args.ARGUMENTS}
    return [Node(package='nmpc_ros', output='screen', on_exit=Shutdown(reason=f'{spec["name"]} exited'), **spec)
            for spec in launch_args.nodes(arguments)]


def generate_launch_description():
    return LaunchDescription([DeclareLaunchArgument(name, default_value=default, description=text)
                              for name, default, text in launch_args.ARGUMENTS] + [OpaqueFunction(function=nodes)])
