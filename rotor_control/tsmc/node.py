"""``tsmc_node``: terminal sliding mode controller of the TRMS, on the topic contract.

    ros2 run rotor_plant tsmc_node --ros-args -r __ns:=/trms --params-file config/tsmc.yaml

Subscribes ``encoders`` and ``tachometers``; for each sample (both topics
with the same stamp) publishes ``motor_voltage`` and ``tsmc_state``, whose
``name``/``position`` pairs are the sliding variables and the torque command
(docs/contract.md). Works unchanged against the emulator in real-time or
lock-step mode and against a real-rig driver. A user of the controller kit
(:class:`rotor_ros.controller_shell.ControllerShell`): the shell pairs the
samples, answers each once and owns the node's plumbing; this module adds the
law and its state topic.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState

from rotor_base import contract
from rotor_control.tsmc.controller import TsmcController, TsmcOutput, TsmcParams
from rotor_ros.controller_shell import ControllerShell
from rotor_ros.messages import joint_state
from rotor_ros.runner import run_node

TOPIC_STATE = contract.TOPIC_TSMC_STATE
STATE_NAMES = contract.TSMC_STATE_NAMES


class TsmcNode(ControllerShell):
    """The kit's shell around :class:`TsmcController`, with ``tsmc_state``."""

    def __init__(self) -> None:
        super().__init__("tsmc_node", contract.TRMS, [(TsmcParams, "")], hardware_id="tsmc")

    def make_law(self, params: TsmcParams) -> TsmcController:  # type: ignore[override]
        """The TSMC law of the node's parameters."""
        self.params = params
        self.ctrl = TsmcController(params)
        return self.ctrl

    def make_publishers(self, qos: QoSProfile) -> None:
        """``tsmc_state``."""
        self.pub_state = self.create_publisher(JointState, TOPIC_STATE, qos)

    def publish_extra(self, enc: JointState, out: TsmcOutput) -> None:
        """The sliding variables, torques and command, stamped with the sample."""
        values = [*map(float, out.xi), *out.tau, *out.voltage, float(out.saturated),
                  contract.STATUS_CODES[out.status]]
        self.pub_state.publish(joint_state(STATE_NAMES, enc.header.stamp, position=values))


def main(args: Sequence[str] | None = None) -> None:
    """Entry point of ``tsmc_node``."""
    sys.exit(run_node(TsmcNode, args))


if __name__ == "__main__":
    main()
