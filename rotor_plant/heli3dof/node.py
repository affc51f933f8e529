"""``heli3dof_node``: the emulated Quanser 3-DOF helicopter on the topic contract.

    ros2 run rotor_plant heli3dof_node --ros-args -r __ns:=/heli3dof \
        --params-file config/heli3dof.yaml

Publishes ``encoders`` (elevation, pitch, travel [rad], quantised to 12, 12
and 13 bits) and ``diagnostics``; subscribes ``motor_voltage`` ([front, back]
V, clamped to (0, 5) V). No tachometers: the real rig has none. See
docs/contract.md.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from rotor_plant.heli3dof.rig import PLANT
from rotor_plant.plant_node import PlantNode
from rotor_ros.runner import run_node


def make_node() -> PlantNode:
    """The helicopter plant node (parameters from the command line / params file)."""
    return PlantNode(PLANT)


def main(args: Sequence[str] | None = None) -> None:
    """Entry point of ``heli3dof_node``."""
    sys.exit(run_node(make_node, args))


if __name__ == "__main__":
    main()
