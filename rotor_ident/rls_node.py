"""``rls_node``: on-line identifier of the 3-DOF helicopter (RLS, Sections 4-5).

    ros2 run rotor_plant rls_node --ros-args -r __ns:=/heli3dof \
        --params-file config/rls.yaml [-p form:=integral_disturbance]

Subscribes ``encoders`` (every Ts), ``mfc_state`` (stamped with each sample:
the command that answered it, and the tracking errors e1, e2 for the
forgetting factor) and ``motor_voltage`` (the command in force, used when no
``mfc_state`` comes: another controller). After each update (every T) it publishes
``rls_estimates``: a JointState whose ``name``/``position`` pairs are
p1..p13, the covariance traces of the three axes, lambda and the update
count (docs/contract.md). Service ``~/reset`` (std_srvs/Trigger) restores the
initial estimates and covariances.
"""

from __future__ import annotations

import sys
from collections import deque
from collections.abc import Sequence

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from rotor_ident.identifier import HeliIdentifier, IdentParams
from rotor_plant import contract
from rotor_plant.plant_core import stamp_seconds
from rotor_plant.ros_common import contract_qos, joint_state, run_node
from rotor_plant.ros_params import declare_and_load

# Samples waiting for the controller's answer before falling back to motor_voltage
# (0.1 s at 500 Hz: the controller has stopped or lost messages).
_MAX_PENDING = 50


def _pick(msg: JointState, names: Sequence[str]) -> list[float] | None:
    try:
        return [float(msg.position[list(msg.name).index(n)]) for n in names]
    except (ValueError, IndexError):
        return None


class RlsNode(Node):
    """Thin node around :class:`HeliIdentifier`."""

    def __init__(self) -> None:
        super().__init__("rls_node", namespace=contract.HELI3DOF.namespace,
                         automatically_declare_parameters_from_overrides=True)
        (self.params,) = declare_and_load(self, [(IdentParams, "")])
        self.ident = HeliIdentifier(self.params)
        self.latest_u = (0.0, 0.0)
        self.errors = (0.0, 0.0)
        self.u_by_stamp: dict[int, tuple[float, float]] = {}
        self.e_by_stamp: dict[int, tuple[float, float]] = {}
        self.pending: deque[tuple[int, tuple[float, float, float]]] = deque()
        self.prev_ns: int | None = None
        self.seen_state = False
        self.unpaired = 0
        self.bad_messages = 0
        qos = contract_qos()
        pub_qos = contract_qos(contract.PUBLISHER_DEPTH)
        # The identifier is not in the control loop: nothing makes the plant wait
        # for it, so its readers keep a deep history (2 s at 500 Hz) rather than
        # lose samples (a gap restarts the integral windows) when it lags.
        deep = contract_qos(depth=1000)
        self.pub_est = self.create_publisher(JointState, contract.TOPIC_RLS_ESTIMATES, pub_qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, contract.TOPIC_DIAGNOSTICS, qos)
        self.create_subscription(JointState, contract.TOPIC_ENCODERS, self._on_encoders, deep)
        self.create_subscription(Float64MultiArray, contract.TOPIC_MOTOR_VOLTAGE,
                                 self._on_command, deep)
        self.create_subscription(JointState, contract.TOPIC_MFC_STATE, self._on_state, deep)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_timer(0.5, self._publish_diagnostics)
        self.get_logger().info(f"identifier up: {self.params.form} form, "
                               f"T = {self.params.update_period:g} s")

    def _on_command(self, msg: Float64MultiArray) -> None:
        if len(msg.data) != 2:
            self.bad_messages += 1
            return
        vf, vb = float(msg.data[0]), float(msg.data[1])
        self.latest_u = (vf + vb, vf - vb)

    def _on_state(self, msg: JointState) -> None:
        v = _pick(msg, ("e1", "e2", "voltage_front", "voltage_back"))
        if v is None:
            self.bad_messages += 1
            return
        ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self.seen_state = True
        self.u_by_stamp[ns] = (v[2] + v[3], v[2] - v[3])
        self.e_by_stamp[ns] = (v[0], v[1])
        self._drain()

    def _on_encoders(self, msg: JointState) -> None:
        angles = _pick(msg, contract.HELI3DOF.encoder_joints)
        if angles is None:
            self.bad_messages += 1
            return
        ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self.pending.append((ns, (angles[0], angles[1], angles[2])))
        self._drain()

    def _drain(self) -> None:
        """Feed pending samples in order, each with the input that followed the one before.

        The controller's ``mfc_state`` carries the command that answered each
        sample, stamped with that sample: pairing by stamp gives the input
        held over each interval however the topics interleave. Without a
        model-following controller (no ``mfc_state`` seen), or when it has
        stopped answering, the latest ``motor_voltage`` is used.
        """
        while self.pending:
            ns, angles = self.pending[0]
            prev = self.prev_ns
            if prev is None:
                u, e = (0.0, 0.0), (0.0, 0.0)
            elif prev in self.u_by_stamp:
                u, e = self.u_by_stamp[prev], self.e_by_stamp[prev]
            elif not self.seen_state or len(self.pending) > _MAX_PENDING:
                u, e = self.latest_u, self.errors
                self.unpaired += self.seen_state
            else:
                return                  # the controller's answer to `prev` is on its way
            self.pending.popleft()
            self.errors = e
            for old in [k for k in self.u_by_stamp if k <= (prev or 0)]:
                del self.u_by_stamp[old], self.e_by_stamp[old]
            self.prev_ns = ns
            self._observe(ns, angles, u, e)

    def _observe(self, ns: int, angles: tuple[float, float, float], u: tuple[float, float],
                 e: tuple[float, float]) -> None:
        if self.ident.observe(stamp_seconds(ns), angles, u, e):
            values = [*self.ident.estimates(), *self.ident.traces(), self.ident.lam,
                      float(self.ident.counts["updates"])]
            stamp = TimeMsg(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
            self.pub_est.publish(joint_state(contract.RLS_ESTIMATE_NAMES, stamp,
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
        values.append(KeyValue(key="unpaired_samples", value=str(self.unpaired)))
        values.append(KeyValue(key="lambda", value=repr(self.ident.lam)))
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
