"""``trms_node``: the emulated Twin Rotor MIMO System on the topic contract.

    ros2 run rotor_plant trms_node --ros-args -r __ns:=/trms --params-file config/trms.yaml

Publishes ``encoders`` (pitch, yaw [rad], quantised, zero at start-up),
``tachometers`` (main_rotor, tail_rotor [rad/s]) and ``diagnostics``;
subscribes ``motor_voltage`` ([main, tail] V). See docs/contract.md.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

from builtin_interfaces.msg import Time as TimeMsg

from rotor_plant import contract
from rotor_plant.plant_node import PlantNode
from rotor_plant.ros_common import joint_state, run_node
from rotor_plant.trms_rig import TrmsReading, TrmsRig, TrmsRigParams


def _messages(node: PlantNode, r: TrmsReading, stamp: TimeMsg) -> list[tuple[Any, Any]]:
    c = node.contract
    return [(node.pub_encoders, joint_state(c.encoder_joints, stamp, position=(r.pitch, r.yaw))),
            (node.pub_tacho, joint_state(c.tacho_joints, stamp,
                                         velocity=(r.main_speed, r.tail_speed)))]


def make_node() -> PlantNode:
    """The TRMS plant node (parameters from the command line / params file)."""
    return PlantNode("trms_node", contract.TRMS, TrmsRigParams, TrmsRig, TrmsReading,
                     _messages)


def main(args: Sequence[str] | None = None) -> None:
    """Entry point of ``trms_node``."""
    sys.exit(run_node(make_node, args))


if __name__ == "__main__":
    main()
