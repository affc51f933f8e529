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
from typing import Any

from builtin_interfaces.msg import Time as TimeMsg

from rotor_plant import contract
from rotor_plant.heli_rig import HeliReading, HeliRig, HeliRigParams
from rotor_plant.plant_node import PlantNode
from rotor_plant.ros_common import joint_state, run_node


def _messages(node: PlantNode, r: HeliReading, stamp: TimeMsg) -> list[tuple[Any, Any]]:
    return [(node.pub_encoders, joint_state(node.contract.encoder_joints, stamp,
                                            position=(r.elevation, r.pitch, r.travel)))]


def make_node() -> PlantNode:
    """The helicopter plant node (parameters from the command line / params file)."""
    return PlantNode("heli3dof_node", contract.HELI3DOF, HeliRigParams, HeliRig, HeliReading,
                     _messages)


def main(args: Sequence[str] | None = None) -> None:
    """Entry point of ``heli3dof_node``."""
    sys.exit(run_node(make_node, args))


if __name__ == "__main__":
    main()
