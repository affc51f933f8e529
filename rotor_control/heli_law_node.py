"""``heli_law_node``: any ROS-free helicopter control law on the rig, through the
controller kit (``law_node``'s twin on ``/heli3dof``).

    ros2 run rotor_plant heli_law_node --ros-args -p law:=my_pkg.my_law:MyLaw \
        --params-file config/mfc.yaml     # for its reference.* section, or -p reference...

The law is built from a :class:`rotor_base.protocols.ControllerContext` whose
``reference`` holds the scenario's reference: the parameters ``reference.*`` (the square
waves (23) and the reference model's poles, named as in ``config/mfc.yaml``; ``rig
heli3dof --controller`` sets the paper's). ``rotor_base.reference_model.
TrackingReference`` gives the law the reference signals sample by sample, as
``simulate()`` and ``rotor_sim heli3dof --controller`` run it offline.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass

from rotor_base import contract
from rotor_base.paramspec import spec
from rotor_base.protocols import (
    Controller,
    ControllerContext,
    build_controller,
    load_controller,
)
from rotor_base.reference_model import ReferenceParams
from rotor_ros.controller_shell import ControllerShell
from rotor_ros.runner import run_node


@dataclass(frozen=True)
class HeliLawNodeParams:
    """Which law the node runs, and what it is told of the rig."""

    law: str = spec("", "the law to run, module:Class (a class or function taking a "
                    "rotor_base.protocols.ControllerContext; the module on the node's "
                    "PYTHONPATH)")
    sample_period: float = spec(contract.HELI3DOF.sample_period, "time between two samples "
                                "the law is told [s] (the plant's 1/sensor_rate)",
                                low=1e-4, high=1.0)


class HeliLawNode(ControllerShell):
    """The kit's shell around the helicopter law ``law`` names."""

    def __init__(self) -> None:
        super().__init__("law_node", contract.HELI3DOF,
                         [(HeliLawNodeParams, ""), (ReferenceParams, "reference")],
                         hardware_id="law")

    def make_law(self, params: HeliLawNodeParams,  # type: ignore[override]
                 reference: ReferenceParams) -> Controller:
        """The law ``params.law`` names, built from the node's context."""
        self.params = params
        # The helicopter's encoders are absolute: no offsets.
        context = ControllerContext("heli3dof", contract.HELI3DOF, params.sample_period,
                                    contract.HELI3DOF.voltage_limits, (0.0, 0.0, 0.0),
                                    reference=reference)
        law = build_controller(load_controller(params.law or "(not set)", "law"), context)
        self.get_logger().info(f"law {params.law}: {type(law).__name__}")
        return law


def main(args: Sequence[str] | None = None) -> None:
    """Entry point of ``heli_law_node``."""
    sys.exit(run_node(HeliLawNode, args))


if __name__ == "__main__":
    main()
