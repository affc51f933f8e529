"""Launch the emulated 3-DOF helicopter, its model-following controller and (optionally)
the identifier (ROS 2 distro users).

    ros2 launch rotor_plant heli3dof.launch.py [mode:=lockstep] \
        [adaptation:=integral_disturbance] [scenario:=paper_comparison] [seed:=0]

The graph ``rig heli3dof`` starts, built by rig's own code
(``rotor_compose.bringup.launch_graph``): separate processes in the /heli3dof namespace,
the shipped parameter files, the scenario's settings and the time mode's (in lock-step
with an identifier, the controller waits for its verdict on each sample).
``adaptation:=none`` (default) runs no identifier and the controller keeps its nominal
model. Unlike rig's run it does not end by itself: stop it with Ctrl-C.
"""

from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch_ros.actions import Node

from launch import LaunchContext, LaunchDescription


def _nodes(context: LaunchContext) -> list[Node]:
    from rotor_compose.bringup.launch_graph import launch_nodes

    cfg = context.launch_configurations
    return [Node(package="rotor_plant", executable=n.executable, namespace=n.namespace,
                 parameters=[*([n.params_file] if n.params_file else []), n.parameters],
                 output="screen")
            for n in launch_nodes("heli3dof", cfg["mode"], cfg["scenario"] or None,
                                  int(cfg["seed"]), cfg["adaptation"])]


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        DeclareLaunchArgument("mode", default_value="realtime",
                              description="plant time mode: realtime or lockstep"),
        DeclareLaunchArgument("adaptation", default_value="none",
                              description="none, differential, integral or "
                              "integral_disturbance"),
        DeclareLaunchArgument("scenario", default_value="",
                              description="a scenario of config/heli3dof_scenarios.yaml "
                              "(default rig's, nominal)"),
        DeclareLaunchArgument("seed", default_value="0", description="sensor noise seed"),
        OpaqueFunction(function=_nodes),
    ])
