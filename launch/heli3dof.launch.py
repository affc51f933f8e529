"""Launch the emulated 3-DOF helicopter, its model-following controller and (optionally)
the identifier (ROS 2 distro users).

    ros2 launch rotor_plant heli3dof.launch.py [mode:=lockstep] \
        [adaptation:=integral_disturbance]

The same graph as ``rig heli3dof``: separate processes in the /heli3dof
namespace with the shipped parameter files. ``adaptation:=none`` (default)
runs no identifier and the controller keeps its nominal model.
"""

from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument
from launch.conditions import LaunchConfigurationNotEquals
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node

from launch import LaunchDescription


def generate_launch_description() -> LaunchDescription:
    config = Path(get_package_share_directory("rotor_plant")) / "config"
    mode = LaunchConfiguration("mode")
    adaptation = LaunchConfiguration("adaptation")
    adaptive = PythonExpression(["'", adaptation, "' != 'none'"])
    return LaunchDescription([
        DeclareLaunchArgument("mode", default_value="realtime",
                              description="plant time mode: realtime or lockstep"),
        DeclareLaunchArgument("adaptation", default_value="none",
                              description="none, differential, integral or "
                              "integral_disturbance"),
        Node(package="rotor_plant", executable="heli3dof_node", namespace="heli3dof",
             parameters=[str(config / "heli3dof.yaml"), {"mode": mode}], output="screen"),
        Node(package="rotor_plant", executable="mfc_node", namespace="heli3dof",
             parameters=[str(config / "mfc.yaml"), {"adaptation": adaptive}],
             output="screen"),
        Node(package="rotor_plant", executable="rls_node", namespace="heli3dof",
             parameters=[str(config / "rls.yaml"), {"form": adaptation}], output="screen",
             condition=LaunchConfigurationNotEquals("adaptation", "none")),
    ])
