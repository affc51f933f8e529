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

A user of the controller kit (:class:`rotor_ros.controller_shell.ControllerShell`), as
``tsmc_node`` is: the shell takes the samples, holds them while the law waits for an
estimate (:meth:`MfcNode.ready`), answers each once and owns the node's plumbing; this
module adds the law, its state topic and the estimates.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence

from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState

from rotor_base import contract
from rotor_base.errors import ConfigError
from rotor_base.stamps import msg_ns
from rotor_control.mfc.controller import MfcController, MfcOutput, MfcParams
from rotor_control.mfc.estimates import EstimateInbox, MfcNodeParams
from rotor_ros.controller_shell import ControllerShell
from rotor_ros.links import Heard, Link, PlantLinkParams
from rotor_ros.messages import joint_state, pick
from rotor_ros.qos import contract_qos
from rotor_ros.runner import run_node

_NAN = float("nan")


def _stamp_ns(msg: JointState) -> int:
    return msg_ns(msg.header.stamp)


def state_values(out: MfcOutput, model_updates: int) -> list[float]:
    """The ``mfc_state`` values, in the order of :data:`contract.MFC_STATE_NAMES`."""
    law = out.law
    e = law.e[:4] if law is not None else (_NAN,) * 4
    u = (law.u1, law.u2) if law is not None else (_NAN, _NAN)
    guards = (float(law.cos_guard), float(law.thrust_guard)) if law is not None else (0.0, 0.0)
    return [*e, *out.reference, *u, *out.voltage, *out.rates, float(out.saturated), *guards,
            contract.STATUS_CODES[out.status], float(model_updates)]


class MfcNode(ControllerShell):
    """The kit's shell around :class:`MfcController`, with ``mfc_state`` and, with
    adaptation, the identifier's estimates."""

    def __init__(self) -> None:
        super().__init__("mfc_node", contract.HELI3DOF, [(MfcNodeParams, ""), (MfcParams, "")],
                         hardware_id="mfc")
        self.counts.update(guarded_samples=0, estimates_used=0, estimates_rejected=0,
                           estimate_waits_timed_out=0)
        if self.inbox.wait:
            self.create_timer(0.05, self._check_wait)
        self.get_logger().info(f"model-following controller, adaptation "
                               f"{'on' if self.node_params.adaptation else 'off'}")

    # ------------------------------------------------------------ the shell's hooks
    def make_law(self, node_params: MfcNodeParams,  # type: ignore[override]
                 params: MfcParams) -> MfcController:
        """The model-following law, and the inbox of the identifier's estimates."""
        self.node_params, self.params = node_params, params
        self.ctrl = MfcController(params)
        self.inbox = EstimateInbox(node_params.adaptation and node_params.wait_for_estimates)
        return self.ctrl

    def make_publishers(self, qos: QoSProfile) -> None:
        """``mfc_state``, and with adaptation the subscription of the identifier's
        estimates (here, before the shell's gate, which waits for it in lock-step)."""
        self.pub_state = self.create_publisher(JointState, contract.TOPIC_MFC_STATE, qos)
        self.sub_estimates = (self.create_subscription(
            JointState, contract.TOPIC_RLS_ESTIMATES, self._on_estimates,
            contract_qos(depth=100)) if self.node_params.adaptation else None)

    def join_links(self) -> list[Link | Heard]:
        """With ``wait_for_estimates`` the identifier must hear ``mfc_state`` and we its
        verdicts, or they stall (rotor_ros.links)."""
        links: list[Link | Heard] = [*super().join_links()]
        if self.inbox.wait and self.sub_estimates is not None:
            links += [Link(self.pub_state, contract.TOPIC_RLS_ESTIMATES),
                      Heard(self.sub_estimates, contract.TOPIC_RLS_ESTIMATES)]
        return links

    def join_timeout(self, link: PlantLinkParams) -> float:
        """Waiting for the identifier too: at least ``estimate_wait_timeout``."""
        own = link.plant_link_timeout
        return max(own, self.node_params.estimate_wait_timeout) if self.inbox.wait else own

    def ready(self) -> bool:
        """In lock-step with adaptation: only once the identifier spoke on the last sample
        answered (as rotor_sim orders them)."""
        return self.inbox.ready()

    def before_law(self, stamp_ns: int) -> None:
        """The estimate due at this sample (the first sample stamped after it)."""
        values = self.inbox.due(stamp_ns)
        if values is None:
            return
        try:
            self.ctrl.set_model(values)
            self.counts["estimates_used"] += 1
        except ConfigError as err:
            self.counts["estimates_rejected"] += 1
            self.get_logger().warning(f"estimates not used: {err}", throttle_duration_sec=5.0)

    def publish_extra(self, enc: JointState, out: MfcOutput) -> None:
        """``mfc_state`` stamped with the sample; the inbox told it was answered."""
        law = out.law
        self.counts["guarded_samples"] += bool(out.status == "ok" and law is not None
                                               and (law.cos_guard or law.thrust_guard))
        self.inbox.answered(_stamp_ns(enc))
        self.pub_state.publish(joint_state(contract.MFC_STATE_NAMES, enc.header.stamp,
                                           position=state_values(out, self.ctrl.model_updates)))

    def extra_diagnostics(self) -> dict[str, str]:
        """The model in use, p1..p13."""
        return {f"p{i + 1}": repr(v) for i, v in enumerate(self.ctrl.p)}

    # ------------------------------------------------------------------ estimates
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
        self.drain()

    def _check_wait(self) -> None:
        # The identifier died or lags beyond reason: answer rather than hold the rig.
        if (self.held and self.held_since is not None
                and time.monotonic() - self.held_since > self.node_params.estimate_wait_timeout):
            self.counts["estimate_waits_timed_out"] += 1
            self.get_logger().warning(
                f"no rls_estimates for the last sample within "
                f"{self.node_params.estimate_wait_timeout:g} s: answering without them "
                "(the run is no longer deterministic)", throttle_duration_sec=5.0)
            self.answer_next()


def main(args: Sequence[str] | None = None) -> None:
    """Entry point of ``mfc_node``."""
    sys.exit(run_node(MfcNode, args))


if __name__ == "__main__":
    main()
