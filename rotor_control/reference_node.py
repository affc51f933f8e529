"""``reference_node``: the helicopter scenario's reference signals on a topic, for any
controller.

    ros2 run rotor_plant reference_node --ros-args -r __ns:=/heli3dof \
        --params-file config/mfc.yaml -r __node:=mfc_node    # its reference.* section

Subscribes ``encoders`` and answers each sample with ``reference`` (sensor_msgs/
JointState, stamped with the sample's stamp, joints ``elevation, travel``): ``position``
the reference model's outputs (4) driven by the square waves (23), ``velocity`` their
rates, exactly as :class:`rotor_base.reference_model.TrackingReference` gives them to a
law offline and to the figures of every run. A controller that tracks the reference
pairs it with the sample by stamp, as a TRMS controller pairs the tachometers; our
controllers and a kit law compute the same signals from the same ``reference.*``
parameters themselves, so neither waits for this node. ``rig heli3dof`` starts it in
every helicopter graph, with the parameters the controller is told, and the plant waits
for it to subscribe, so its first message is the first sample's.

The samples' stamps drive the model (each interval advanced exactly); a lost sample only
lengthens one interval. The first sample starts the run's clock and, with
``reference_start: measured`` (the default, as ``mfc_node``), the model at rest at the
measured elevation and travel.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from sensor_msgs.msg import JointState

from rotor_base import contract
from rotor_base.errors import ConfigError
from rotor_base.paramspec import spec
from rotor_base.reference_model import ReferenceParams, TrackingReference
from rotor_base.stamps import msg_seconds
from rotor_ros.messages import joint_state, pick
from rotor_ros.params import declare_and_load
from rotor_ros.qos import contract_qos, reference_qos
from rotor_ros.runner import run_node

_READ = ("elevation", "travel")      # the encoder joints the model starts from


@dataclass(frozen=True)
class ReferenceNodeParams:
    """Where the reference model starts."""

    reference_start: str = spec("measured", "initial reference outputs: 'measured' (the "
                                "first sample's elevation and travel, at rest) or 'zero'")

    def __post_init__(self) -> None:
        if self.reference_start not in ("measured", "zero"):
            raise ConfigError(f"parameter 'reference_start' is '{self.reference_start}': "
                              "expected 'measured' or 'zero'")


class ReferenceNode(Node):
    """Publishes the reference at each encoder sample's stamp."""

    def __init__(self) -> None:
        super().__init__("reference_node", namespace=contract.HELI3DOF.namespace,
                         automatically_declare_parameters_from_overrides=True)
        node, reference = declare_and_load(self, [(ReferenceNodeParams, ""),
                                                  (ReferenceParams, "reference")])
        self.track = TrackingReference(reference,
                                       start_measured=node.reference_start == "measured")
        self.counts = {"samples": 0, "bad_samples": 0}
        qos = contract_qos()
        # Transient local: a controller's reader that matches this writer only after the
        # first samples (discovery is slow on a loaded machine; the plant waits for the
        # readers of its own samples, not for this link) still gets them, in order, from
        # the writer's history; a volatile reader (the recorder, a viewer) matches too.
        self.pub = self.create_publisher(JointState, contract.TOPIC_REFERENCE,
                                         reference_qos())
        self.pub_diag = self.create_publisher(DiagnosticArray, contract.TOPIC_DIAGNOSTICS,
                                              qos)
        # Every sample is answered, late or not (the signals are a function of the stamps,
        # and the plant does not wait for this node): a reader of the default depth fell
        # more than 10 samples behind on a loaded machine and lost 9-34 of 1000.
        self.create_subscription(JointState, contract.TOPIC_ENCODERS, self._on_sample,
                                 contract_qos(contract.PUBLISHER_DEPTH))
        self.create_timer(0.5, self._publish_diagnostics)
        self.get_logger().info("reference up, answering "
                               + self.resolve_topic_name(contract.TOPIC_ENCODERS))

    def _on_sample(self, msg: JointState) -> None:
        angles = pick(msg, _READ)
        t = msg_seconds(msg.header.stamp)
        last = self.track.t_last
        if angles is None or (last is not None and not t > last):
            # A sample without the joints cannot start or drive the model; the next good
            # one advances it over the whole interval. A stamp not after the last one
            # answered (a repeated sample, a second publisher) is not answered again: a
            # controller pairing by stamp would get two references for one sample.
            self.counts["bad_samples"] += 1
            return
        ref = self.track.step(t, *angles)
        self.counts["samples"] += 1
        self.pub.publish(joint_state(contract.REFERENCE_JOINTS, msg.header.stamp,
                                     ref.outputs, ref.rates))

    def _publish_diagnostics(self) -> None:
        status = DiagnosticStatus(level=DiagnosticStatus.OK,
                                  name=f"{self.get_name()}: reference",
                                  hardware_id="reference", message="ok",
                                  values=[KeyValue(key=k, value=str(v))
                                          for k, v in self.counts.items()])
        out = DiagnosticArray(status=[status])
        out.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(out)


def main(args: Sequence[str] | None = None) -> None:
    """Entry point of ``reference_node``."""
    sys.exit(run_node(ReferenceNode, args))


if __name__ == "__main__":
    main()
