"""``law_node``: any ROS-free TRMS control law on the rig, through the controller kit.

    ros2 run rotor_plant law_node --ros-args -p law:=my_pkg.my_law:MyLaw -p pitch_offset:=0.0

``law`` names a class (or a function) that builds a :class:`rotor_base.protocols.
Controller` from a :class:`rotor_base.protocols.ControllerContext`: the same object
``rotor_sim trms --controller`` and ``simulate()`` run offline. The kit's shell
(:class:`rotor_ros.controller_shell.ControllerShell`) pairs the samples, answers each once
on ``motor_voltage`` and does the rest of what a controller node does; ``rig trms
--controller`` starts it (docs/controllers.md). A law answering ``None`` sends nothing for
that sample (counted ``unanswered_samples``; the plant's watchdog turns the motors off).
"""

from __future__ import annotations

import math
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
from rotor_ros.controller_shell import ControllerShell
from rotor_ros.runner import run_node


@dataclass(frozen=True)
class LawNodeParams:
    """Which law the node runs, and what it is told of the rig."""

    law: str = spec("", "the law to run, module:Class (a class or function taking a "
                    "rotor_base.protocols.ControllerContext; the module on the node's "
                    "PYTHONPATH)")
    pitch_offset: float = spec(0.0, "pitch where the pitch encoder reads 0 [rad], handed to "
                               "the law as encoder_offsets[0] (rig sets the scenario's)",
                               low=-math.pi / 2, high=math.pi / 2)
    yaw_offset: float = spec(0.0, "yaw where the yaw encoder reads 0 [rad], handed to the "
                             "law as encoder_offsets[1]", low=-math.pi, high=math.pi)
    sample_period: float = spec(contract.TRMS.sample_period, "time between two samples the "
                                "law is told [s] (the plant's 1/sensor_rate)",
                                low=1e-4, high=1.0)


class LawNode(ControllerShell):
    """The kit's shell around the law ``law`` names."""

    def __init__(self) -> None:
        super().__init__("law_node", contract.TRMS, [(LawNodeParams, "")], hardware_id="law")

    def make_law(self, params: LawNodeParams) -> Controller:  # type: ignore[override]
        """The law ``params.law`` names, built from the node's context."""
        self.params = params
        context = ControllerContext("trms", contract.TRMS, params.sample_period,
                                    contract.TRMS.voltage_limits,
                                    (params.pitch_offset, params.yaw_offset))
        law = build_controller(load_controller(params.law or "(not set)", "law"), context)
        self.get_logger().info(f"law {params.law}: {type(law).__name__}")
        return law


def main(args: Sequence[str] | None = None) -> None:
    """Entry point of ``law_node``."""
    sys.exit(run_node(LawNode, args))


if __name__ == "__main__":
    main()
