"""``toy_law_node``: a module:Class law on the toy, on the controller kit's shell."""

from __future__ import annotations

import sys
from dataclasses import dataclass

from rotor_base.paramspec import spec
from rotor_base.protocols import Controller, ControllerContext, build_controller, load_controller
from rotor_ros.controller_shell import ControllerShell
from rotor_ros.runner import run_node
from toy_rig.rig import TOY


@dataclass(frozen=True)
class ToyLawParams:
    """What rig tells the law node."""

    law: str = spec("", "module:Class")
    encoder_offsets: tuple[float, ...] = spec((0.0,), "angle where the encoder reads 0 [rad]")
    sample_period: float = spec(0.002, "[s]", low=1e-4, high=1.0)


class ToyLawNode(ControllerShell):
    """The shell around the law."""

    def __init__(self) -> None:
        super().__init__("law_node", TOY, [(ToyLawParams, "")], hardware_id="law")

    def make_law(self, params: ToyLawParams) -> Controller:  # type: ignore[override]
        """The law, built from the node's context."""
        ctx = ControllerContext("toy", TOY, params.sample_period, TOY.voltage_limits,
                                tuple(params.encoder_offsets))
        return build_controller(load_controller(params.law, "law"), ctx)


if __name__ == "__main__":
    sys.exit(run_node(ToyLawNode, None))
