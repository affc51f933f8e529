"""Launch the emulated TRMS and its terminal sliding mode controller (ROS 2 distro users).

    ros2 launch rotor_plant trms.launch.py [mode:=lockstep] [scenario:=from_rest] [seed:=0]

The graph ``rig trms`` starts, built by rig's own code
(``rotor_compose.bringup.launch_graph``): plant and controller as separate processes in
the /trms namespace, the shipped parameter files, the scenario's settings and the time
mode's. Unlike rig's run it does not end by itself (no ``stop_after``): stop it with
Ctrl-C.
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
            for n in launch_nodes("trms", cfg["mode"], cfg["scenario"] or None,
                                  int(cfg["seed"]))]


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        DeclareLaunchArgument("mode", default_value="realtime",
                              description="plant time mode: realtime or lockstep"),
        DeclareLaunchArgument("scenario", default_value="",
                              description="a scenario of config/trms_scenarios.yaml "
                              "(default rig's, pitch_disturbance)"),
        DeclareLaunchArgument("seed", default_value="0", description="sensor noise seed"),
        OpaqueFunction(function=_nodes),
    ])
