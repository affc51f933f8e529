"""``rls_node``: on-line identifier of the 3-DOF helicopter (RLS, Sections 4-5).

    ros2 run rotor_plant rls_node --ros-args -r __ns:=/heli3dof \
        --params-file config/rls.yaml [-p form:=integral_disturbance]

Subscribes ``encoders`` (every Ts), ``mfc_state`` (stamped with each sample:
the command that answered it, and the tracking errors e1, e2 for the
forgetting factor) and ``motor_voltage`` (the command in force, used when no
``mfc_state`` comes: another controller). After each update (every T) it publishes
``rls_estimates``: a JointState whose ``name``/``position`` pairs are
p1..p13, the covariance traces of the three axes, lambda and the update
count (docs/contract.md); with ``every_sample`` (lock-step, set by ``rig --mode
lockstep``) after every sample it observes, an update or not, so that the controller
can wait for its verdict (:mod:`rotor_control.mfc.estimates`). Service ``~/reset``
(std_srvs/Trigger) restores the initial estimates and covariances.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from rotor_base import contract
from rotor_base.paramspec import spec
from rotor_base.stamps import msg_ns, split_ns, stamp_seconds
from rotor_ident.identifier import HeliIdentifier, IdentParams
from rotor_ident.pairing import InputPairing, PairedSample
from rotor_ros.links import Heard, Link, LinkGate
from rotor_ros.messages import joint_state, pick
from rotor_ros.params import declare_and_load
from rotor_ros.qos import contract_qos
from rotor_ros.runner import run_node

# Samples waiting for the controller's answer before falling back to motor_voltage
# (0.1 s at 500 Hz: the controller has stopped or lost messages).
_MAX_PENDING = 50


@dataclass(frozen=True)
class RlsNodeParams:
    """Node-level parameters of ``rls_node``."""

    every_sample: bool = spec(False, "publish rls_estimates after every sample observed, "
                              "not only after an update (lock-step: mfc_node's "
                              "wait_for_estimates waits for it; set by `rig --mode "
                              "lockstep`); the identifier then subscribes the samples only "
                              "once rls_estimates reaches the controller and the "
                              "controller's mfc_state reaches the identifier")
    peer_wait_timeout: float = spec(5.0, "every_sample: subscribe the samples anyway after "
                                    "this long (wall) without a controller (a node that "
                                    "publishes mfc_state) matched on rls_estimates [s]",
                                    positive=True)


class RlsNode(Node):
    """Thin node around :class:`HeliIdentifier`."""

    def __init__(self) -> None:
        super().__init__("rls_node", namespace=contract.HELI3DOF.namespace,
                         automatically_declare_parameters_from_overrides=True)
        self.params, self.node_params = declare_and_load(
            self, [(IdentParams, ""), (RlsNodeParams, "")])
        self.ident = HeliIdentifier(self.params)
        self.pairing = InputPairing(_MAX_PENDING)
        self.bad_messages = 0
        qos = contract_qos()
        pub_qos = contract_qos(contract.PUBLISHER_DEPTH)
        # The identifier is not in the control loop: nothing makes the plant wait
        # for it, so its readers keep a deep history (2 s at 500 Hz) rather than
        # lose samples (a gap restarts the integral windows) when it lags.
        deep = contract_qos(depth=1000)
        self.pub_est = self.create_publisher(JointState, contract.TOPIC_RLS_ESTIMATES, pub_qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, contract.TOPIC_DIAGNOSTICS, qos)
        sub_state = self.create_subscription(JointState, contract.TOPIC_MFC_STATE,
                                             self._on_state, deep)
        self.gate: LinkGate | None = None
        if self.node_params.every_sample:
            # The controller waits for each verdict: the first must reach it, and its
            # first mfc_state must reach us, or every sample waits for it (rotor_ros.links).
            # The plant waits for the samples' subscription.
            self.gate = LinkGate(self, [Link(self.pub_est, contract.TOPIC_MFC_STATE),
                                        Heard(sub_state, contract.TOPIC_MFC_STATE)],
                                 self.node_params.peer_wait_timeout,
                                 lambda: self._subscribe_samples(deep))
        else:
            self._subscribe_samples(deep)
        self.create_subscription(Float64MultiArray, contract.TOPIC_MOTOR_VOLTAGE,
                                 self._on_command, deep)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_timer(0.5, self._publish_diagnostics)
        self.get_logger().info(f"identifier up: {self.params.form} form, "
                               f"T = {self.params.update_period:g} s")

    def _subscribe_samples(self, qos: QoSProfile) -> None:
        self.create_subscription(JointState, contract.TOPIC_ENCODERS, self._on_encoders, qos)

    def _on_command(self, msg: Float64MultiArray) -> None:
        if len(msg.data) != 2:
            self.bad_messages += 1
            return
        self.pairing.command(float(msg.data[0]), float(msg.data[1]))

    def _on_state(self, msg: JointState) -> None:
        v = pick(msg, ("e1", "e2", "voltage_front", "voltage_back"))
        if v is None:
            self.bad_messages += 1
            return
        self._observe(self.pairing.state(msg_ns(msg.header.stamp), *v))

    def _on_encoders(self, msg: JointState) -> None:
        angles = pick(msg, contract.HELI3DOF.encoder_joints)
        if angles is None:
            self.bad_messages += 1
            return
        self._observe(self.pairing.sample(msg_ns(msg.header.stamp),
                                          (angles[0], angles[1], angles[2])))

    def _observe(self, samples: list[PairedSample]) -> None:
        for s in samples:
            updated = self.ident.observe(stamp_seconds(s.ns), s.angles, s.u_held, s.errors)
            if updated or self.node_params.every_sample:
                values = [*self.ident.estimates(), *self.ident.traces(), self.ident.lam,
                          float(self.ident.counts["updates"])]
                sec, nanosec = split_ns(s.ns)
                self.pub_est.publish(joint_state(contract.RLS_ESTIMATE_NAMES,
                                                 TimeMsg(sec=sec, nanosec=nanosec),
                                                 position=values))

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        del request
        self.ident.reset()
        response.success = True
        response.message = "estimates and covariances back to their initial values"
        self.get_logger().info("identifier reset")
        return response

    def _publish_diagnostics(self) -> None:
        values = [KeyValue(key=k, value=str(v)) for k, v in self.ident.counts.items()]
        values.append(KeyValue(key="bad_messages", value=str(self.bad_messages)))
        values.append(KeyValue(key="unpaired_samples", value=str(self.pairing.unpaired)))
        values.append(KeyValue(key="lambda", value=repr(self.ident.lam)))
        if self.gate is not None and not self.gate.joined:
            values.append(KeyValue(key="waiting_for", value=self.gate.waiting_for))
        values += [KeyValue(key=f"trace_{n}", value=repr(v))
                   for n, v in zip(("elevation", "pitch", "travel"), self.ident.traces(),
                                   strict=True)]
        msg = DiagnosticArray(status=[DiagnosticStatus(
            level=DiagnosticStatus.OK, name=f"{self.get_name()}: identifier",
            message=f"{self.params.form}, {self.ident.counts['updates']} updates",
            hardware_id="rls", values=values)])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(msg)


def main(args: Sequence[str] | None = None) -> None:
    """Entry point of ``rls_node``."""
    sys.exit(run_node(RlsNode, args))


if __name__ == "__main__":
    main()
