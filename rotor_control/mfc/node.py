"""``mfc_node``: model-following controller of the 3-DOF helicopter, on the topic contract.

    ros2 run rotor_plant mfc_node --ros-args -r __ns:=/heli3dof \
        --params-file config/mfc.yaml [-p adaptation:=true]

Subscribes ``encoders``; for each sample publishes ``motor_voltage`` ([front,
back] V) and ``mfc_state`` (tracking errors, reference, law inputs, guards:
docs/contract.md). With ``adaptation`` on it also subscribes
``rls_estimates`` and uses each estimate from the first sample stamped after it
(:mod:`rotor_control.mfc.estimates`); with it off it keeps the nominal model of its
config. With ``wait_for_estimates`` (lock-step, set by ``rig --mode lockstep``) it
answers sample k+1 only after the identifier's message on sample k, as ``rotor_sim``
orders them: adaptive lock-step runs are then deterministic. It then subscribes the
samples only once its ``mfc_state`` reaches the identifier (:mod:`rotor_ros.links`).
"""

from __future__ import annotations

import sys
import time
from collections import deque
from collections.abc import Sequence

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from rotor_base import contract
from rotor_base.errors import ConfigError
from rotor_base.protocols import Sample
from rotor_base.rt_sched import SchedParams, apply_realtime_priority
from rotor_base.staleness import SampleAgeParams, is_stale
from rotor_base.stamps import msg_ns, stamp_seconds
from rotor_control.mfc.controller import MfcController, MfcOutput, MfcParams
from rotor_control.mfc.estimates import EstimateInbox, MfcNodeParams
from rotor_ros.diagnostics import controller_diagnostics
from rotor_ros.links import PLANT_LINK, Link, LinkGate, PlantLinkParams
from rotor_ros.messages import joint_state
from rotor_ros.params import declare_and_load
from rotor_ros.qos import contract_qos
from rotor_ros.runner import run_node

_NAN = float("nan")


def _stamp_ns(msg: JointState) -> int:
    return msg_ns(msg.header.stamp)


def pick(msg: JointState, names: Sequence[str]) -> list[float] | None:
    """``position`` values of ``names`` in a JointState, or None if any is missing."""
    try:
        return [float(msg.position[list(msg.name).index(n)]) for n in names]
    except (ValueError, IndexError):
        return None


def state_values(out: MfcOutput, model_updates: int) -> list[float]:
    """The ``mfc_state`` values, in the order of :data:`contract.MFC_STATE_NAMES`."""
    law = out.law
    e = law.e[:4] if law is not None else (_NAN,) * 4
    u = (law.u1, law.u2) if law is not None else (_NAN, _NAN)
    guards = (float(law.cos_guard), float(law.thrust_guard)) if law is not None else (0.0, 0.0)
    return [*e, *out.reference, *u, *out.voltage, *out.rates, float(out.saturated), *guards,
            contract.STATUS_CODES[out.status], float(model_updates)]


class MfcNode(Node):
    """Thin node around :class:`MfcController`."""

    def __init__(self) -> None:
        c = contract.HELI3DOF
        super().__init__("mfc_node", namespace=c.namespace,
                         automatically_declare_parameters_from_overrides=True)
        self.node_params, self.params, sched, self.age, link = declare_and_load(
            self, [(MfcNodeParams, ""), (MfcParams, ""), (SchedParams, ""),
                   (SampleAgeParams, ""), (PlantLinkParams, "")])
        self.ctrl = MfcController(self.params)
        self.counts = {"samples": 0, "bad_samples": 0, "saturated_samples": 0,
                       "guarded_samples": 0, "estimates_used": 0, "estimates_rejected": 0,
                       "stale_samples": 0, "estimate_waits_timed_out": 0}
        qos = contract_qos()
        pub_qos = contract_qos(contract.PUBLISHER_DEPTH)
        self.pub_cmd = self.create_publisher(Float64MultiArray, contract.TOPIC_MOTOR_VOLTAGE,
                                             pub_qos)
        self.pub_state = self.create_publisher(JointState, contract.TOPIC_MFC_STATE, pub_qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, contract.TOPIC_DIAGNOSTICS, qos)
        if self.node_params.adaptation:
            self.create_subscription(JointState, contract.TOPIC_RLS_ESTIMATES,
                                     self._on_estimates, contract_qos(depth=100))
        self.inbox = EstimateInbox(self.node_params.adaptation
                                   and self.node_params.wait_for_estimates)
        # Samples held in lock-step until the identifier has spoken, and since when.
        self.held: deque[JointState] = deque()
        self.held_since: float | None = None
        # The plant must have our answers from the first one on, and with
        # wait_for_estimates the identifier too, or its verdicts stall (rotor_ros.links):
        # join the run (subscribe the samples, which the plant waits for) only once
        # motor_voltage reaches the plant and mfc_state the identifier.
        links = [Link(self.pub_cmd, PLANT_LINK, patient=True)]
        if self.inbox.wait:
            self.create_timer(0.05, self._check_wait)
            links.append(Link(self.pub_state, contract.TOPIC_RLS_ESTIMATES))
        self.gate = LinkGate(self, links,
                             max(link.plant_link_timeout, self.node_params.estimate_wait_timeout)
                             if self.inbox.wait else link.plant_link_timeout,
                             lambda: self._subscribe_samples(qos))
        self.create_timer(0.5, self._publish_diagnostics)
        self.last_status = "safe"
        self.last_sample: float | None = None
        self.scheduling = apply_realtime_priority(sched.realtime_priority, self.get_logger())
        self.get_logger().info(
            f"model-following controller up (adaptation "
            f"{'on' if self.node_params.adaptation else 'off'}), waiting for samples on "
            f"{self.resolve_topic_name(contract.TOPIC_ENCODERS)}")

    def _subscribe_samples(self, qos: QoSProfile) -> None:
        self.create_subscription(JointState, contract.TOPIC_ENCODERS, self._on_encoders, qos)

    def _on_estimates(self, msg: JointState) -> None:
        # Applied at the first sample stamped after the estimate, as rotor_sim does,
        # whatever the order in which the two topics arrive.
        values = pick(msg, contract.RLS_ESTIMATE_NAMES[:13])
        if values is None:
            self.counts["estimates_rejected"] += 1
            self.get_logger().warning("estimates not used: message lacks some of p1..p13",
                                      throttle_duration_sec=5.0)
            return
        count = pick(msg, ("updates",))
        self.inbox.offer(_stamp_ns(msg), tuple(values), None if count is None else count[0])
        self._drain()

    def _apply_estimate(self, sample_ns: int) -> None:
        values = self.inbox.due(sample_ns)
        if values is None:
            return
        try:
            self.ctrl.set_model(values)
            self.counts["estimates_used"] += 1
        except ConfigError as err:
            self.counts["estimates_rejected"] += 1
            self.get_logger().warning(f"estimates not used: {err}", throttle_duration_sec=5.0)

    def _on_encoders(self, msg: JointState) -> None:
        self.held.append(msg)
        self._drain()

    def _drain(self) -> None:
        answered = False
        while self.held and self.inbox.ready():
            self._answer(self.held.popleft())
            answered = True
        if not self.held:
            self.held_since = None
        elif answered or self.held_since is None:
            self.held_since = time.monotonic()

    def _check_wait(self) -> None:
        # The identifier died or lags beyond reason: answer rather than hold the rig.
        if (self.held and self.held_since is not None
                and time.monotonic() - self.held_since > self.node_params.estimate_wait_timeout):
            self.counts["estimate_waits_timed_out"] += 1
            self.get_logger().warning(
                f"no rls_estimates for the last sample within "
                f"{self.node_params.estimate_wait_timeout:g} s: answering without them "
                "(the run is no longer deterministic)", throttle_duration_sec=5.0)
            self.held_since = None
            self._answer(self.held.popleft())
            self._drain()

    def _answer(self, msg: JointState) -> None:
        angles = pick(msg, contract.HELI3DOF.encoder_joints)
        ns = _stamp_ns(msg)
        if is_stale(ns, time.time_ns(), self.age):
            # A backlog after a freeze: answering it would drive the rig on the past.
            self.counts["stale_samples"] += 1
            self.last_status = "stale"
            return
        self._apply_estimate(ns)
        t = stamp_seconds(ns)
        out = (self.ctrl.bad_sample(t) if angles is None
               else self.ctrl.command_for(Sample(t, tuple(angles))))
        self.counts["samples"] += 1
        self.last_sample = time.monotonic()
        self.counts["bad_samples"] += out.status != "ok"
        self.counts["saturated_samples"] += out.saturated
        law = out.law
        self.counts["guarded_samples"] += bool(out.status == "ok" and law is not None
                                               and (law.cos_guard or law.thrust_guard))
        self.last_status = out.status
        self.inbox.answered(ns)
        self.pub_cmd.publish(Float64MultiArray(data=list(out.voltage)))
        self.pub_state.publish(joint_state(contract.MFC_STATE_NAMES, msg.header.stamp,
                                           position=state_values(out, self.ctrl.model_updates)))

    def _publish_diagnostics(self) -> None:
        values = {k: str(v) for k, v in self.counts.items()}
        values.update(status=self.last_status, scheduling=self.scheduling)
        if not self.gate.joined:
            values["waiting_for"] = self.gate.waiting_for
        values.update({f"p{i + 1}": repr(v) for i, v in enumerate(self.ctrl.p)})
        self.pub_diag.publish(controller_diagnostics(self, "mfc", self.last_sample,
                                                     self.last_status, values,
                                                     listens=(contract.TOPIC_ENCODERS,)))


def main(args: Sequence[str] | None = None) -> None:
    """Entry point of ``mfc_node``."""
    sys.exit(run_node(MfcNode, args))


if __name__ == "__main__":
    main()
