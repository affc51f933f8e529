"""Launch the emulated TRMS and its terminal sliding mode controller (ROS 2 distro users).

    ros2 launch rotor_plant trms.launch.py [mode:=lockstep]

The same graph as ``rig trms``: plant and controller as separate processes in
the /trms namespace, with the shipped parameter files. The controller's
encoder offsets in config/tsmc.yaml are those of a rig switched on at rest.
"""

from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription


def generate_launch_description() -> LaunchDescription:
    config = Path(get_package_share_directory("rotor_plant")) / "config"
    mode = LaunchConfiguration("mode")
    return LaunchDescription([
        DeclareLaunchArgument("mode", default_value="realtime",
                              description="plant time mode: realtime or lockstep"),
        Node(package="rotor_plant", executable="trms_node", namespace="trms",
             parameters=[str(config / "trms.yaml"), {"mode": mode}], output="screen"),
        Node(package="rotor_plant", executable="tsmc_node", namespace="trms",
             parameters=[str(config / "tsmc.yaml")], output="screen"),
    ])
