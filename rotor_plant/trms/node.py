"""``trms_node``: the emulated Twin Rotor MIMO System on the topic contract.

    ros2 run rotor_plant trms_node --ros-args -r __ns:=/trms --params-file config/trms.yaml

Publishes ``encoders`` (pitch, yaw [rad], quantised, zero at start-up),
``tachometers`` (main_rotor, tail_rotor [rad/s]) and ``diagnostics``;
subscribes ``motor_voltage`` ([main, tail] V). See docs/contract.md.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from rotor_plant.plant_node import PlantNode
from rotor_plant.trms.rig import PLANT
from rotor_ros.runner import run_node


def make_node() -> PlantNode:
    """The TRMS plant node (parameters from the command line / params file)."""
    return PlantNode(PLANT)


def main(args: Sequence[str] | None = None) -> None:
    """Entry point of ``trms_node``."""
    sys.exit(run_node(make_node, args))


if __name__ == "__main__":
    main()
