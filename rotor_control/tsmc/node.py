"""``tsmc_node``: terminal sliding mode controller of the TRMS, on the topic contract.

    ros2 run rotor_plant tsmc_node --ros-args -r __ns:=/trms --params-file config/tsmc.yaml

Subscribes ``encoders`` and ``tachometers``; for each sample (both topics
with the same stamp) publishes ``motor_voltage`` and ``tsmc_state``, whose
``name``/``position`` pairs are the sliding variables and the torque command
(docs/contract.md). Works unchanged against the emulator in real-time or
lock-step mode and against a real-rig driver.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from rotor_base import contract
from rotor_base.protocols import Sample
from rotor_base.rt_sched import SchedParams, apply_realtime_priority
from rotor_base.staleness import SampleAgeParams, is_stale
from rotor_base.stamps import msg_seconds
from rotor_control.tsmc.controller import TsmcController, TsmcOutput, TsmcParams
from rotor_ros.diagnostics import controller_diagnostics
from rotor_ros.links import PLANT_LINK, Link, LinkGate, PlantLinkParams
from rotor_ros.messages import joint_state
from rotor_ros.params import declare_and_load
from rotor_ros.qos import contract_qos
from rotor_ros.runner import run_node

TOPIC_STATE = contract.TOPIC_TSMC_STATE
STATE_NAMES = contract.TSMC_STATE_NAMES


def _stamp_s(msg: JointState) -> float:
    return msg_seconds(msg.header.stamp)


def _pick(msg: JointState, names: Sequence[str], field: str) -> list[float] | None:
    values = getattr(msg, field)
    try:
        return [float(values[list(msg.name).index(n)]) for n in names]
    except (ValueError, IndexError):
        return None


class TsmcNode(Node):
    """Thin node around :class:`TsmcController`."""

    def __init__(self) -> None:
        c = contract.TRMS
        super().__init__("tsmc_node", namespace=c.namespace,
                         automatically_declare_parameters_from_overrides=True)
        self.params, sched, self.age, link = declare_and_load(
            self, [(TsmcParams, ""), (SchedParams, ""), (SampleAgeParams, ""),
                   (PlantLinkParams, "")])
        self.ctrl = TsmcController(self.params)
        self.counts = {"samples": 0, "bad_samples": 0, "saturated_samples": 0,
                       "unpaired_samples": 0, "stale_samples": 0}
        self._enc: JointState | None = None
        self._tach: JointState | None = None
        qos = contract_qos()
        pub_qos = contract_qos(contract.PUBLISHER_DEPTH)
        self.pub_cmd = self.create_publisher(Float64MultiArray, contract.TOPIC_MOTOR_VOLTAGE,
                                             pub_qos)
        self.pub_state = self.create_publisher(JointState, TOPIC_STATE, pub_qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, contract.TOPIC_DIAGNOSTICS, qos)
        # The plant must have our answers from the first one on (rotor_ros.links): take
        # the samples (which the plant waits for) only once motor_voltage reaches it.
        self.gate = LinkGate(self, [Link(self.pub_cmd, PLANT_LINK, patient=True)],
                             link.plant_link_timeout, lambda: self._subscribe_samples(qos))
        self.create_timer(0.5, self._publish_diagnostics)
        self.last_status = "safe"
        self.last_sample: float | None = None
        self.scheduling = apply_realtime_priority(sched.realtime_priority, self.get_logger())
        self.get_logger().info(
            "TSMC controller up, waiting for samples on "
            f"{self.resolve_topic_name(contract.TOPIC_ENCODERS)} and "
            f"{self.resolve_topic_name(contract.TOPIC_TACHOMETERS)}")

    def _subscribe_samples(self, qos: QoSProfile) -> None:
        self.create_subscription(JointState, contract.TOPIC_ENCODERS, self._on_encoders, qos)
        self.create_subscription(JointState, contract.TOPIC_TACHOMETERS, self._on_tacho, qos)

    def _on_encoders(self, msg: JointState) -> None:
        if self._enc is not None:
            # The tachometer sample of the pending encoder sample never came:
            # run on the pending one with the last tachometer reading.
            self.counts["unpaired_samples"] += 1
            self._run(self._enc, self._tach)
        self._enc = msg
        self._try_pair()

    def _on_tacho(self, msg: JointState) -> None:
        self._tach = msg
        self._try_pair()

    def _try_pair(self) -> None:
        if self._enc is not None and self._tach is not None and \
                self._enc.header.stamp == self._tach.header.stamp:
            enc, self._enc = self._enc, None
            self._run(enc, self._tach)

    def _run(self, enc: JointState, tach: JointState | None) -> None:
        c = contract.TRMS
        stamp = enc.header.stamp.sec * 1_000_000_000 + enc.header.stamp.nanosec
        if is_stale(stamp, time.time_ns(), self.age):
            # A backlog after a freeze: answering it would drive the rig on the past.
            self.counts["stale_samples"] += 1
            self.last_status = "stale"
            return
        angles = _pick(enc, c.encoder_joints, "position")
        speeds = _pick(tach, c.tacho_joints, "velocity") if tach is not None else None
        t = _stamp_s(enc)
        if angles is None or speeds is None:
            out = self.ctrl.bad_sample(t)
        else:
            out = self.ctrl.command_for(Sample(t, tuple(angles), tuple(speeds)))
        self._publish(enc, out)

    def _publish(self, enc: JointState, out: TsmcOutput) -> None:
        self.counts["samples"] += 1
        self.last_sample = time.monotonic()
        self.counts["bad_samples"] += out.status != "ok"
        self.counts["saturated_samples"] += out.saturated
        self.last_status = out.status
        self.pub_cmd.publish(Float64MultiArray(data=list(out.voltage)))
        values = [*map(float, out.xi), *out.tau, *out.voltage, float(out.saturated),
                  contract.STATUS_CODES[out.status]]
        self.pub_state.publish(joint_state(STATE_NAMES, enc.header.stamp, position=values))

    def _publish_diagnostics(self) -> None:
        values = {k: str(v) for k, v in self.counts.items()}
        values.update(status=self.last_status, scheduling=self.scheduling)
        if not self.gate.joined:
            values["waiting_for"] = self.gate.waiting_for
        self.pub_diag.publish(controller_diagnostics(
            self, "tsmc", self.last_sample, self.last_status, values,
            listens=(contract.TOPIC_ENCODERS, contract.TOPIC_TACHOMETERS)))


def main(args: Sequence[str] | None = None) -> None:
    """Entry point of ``tsmc_node``."""
    sys.exit(run_node(TsmcNode, args))


if __name__ == "__main__":
    main()
