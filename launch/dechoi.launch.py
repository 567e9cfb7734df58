"""``ros2 launch dechoi_ros dechoi.launch.py``: the dechoi graph on a full ROS 2 install (colcon).

Starts the nodes of ``dechoi_ros.nodes.launcher.GRAPH`` (the same graph and
parameter file as ``dechoi launch --mode children``; a test checks they match).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

NODES = ("obstacle_predictor", "dynaplan", "trajectory_generator", "action_generator")


def generate_launch_description() -> LaunchDescription:
    default = os.path.join(get_package_share_directory("dechoi_ros"), "config", "dechoi.yaml")
    params = LaunchConfiguration("params_file")
    return LaunchDescription(
        [DeclareLaunchArgument("params_file", default_value=default, description="node parameters (YAML)")]
        + [Node(package="dechoi_ros", executable=name, name=name, namespace="dechoi", output="screen",
                parameters=[params]) for name in NODES]
    )
