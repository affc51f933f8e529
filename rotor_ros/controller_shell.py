"""The controller kit's shell: what every controller node of a rig does, around a ROS-free
law (docs/controllers.md).

A law is a :class:`rotor_base.protocols.Controller`: ``command_for(sample)`` returns a
command (a sequence of volts, or an output with ``voltage`` and optionally ``saturated``
and ``status``), or ``None`` for no answer. The shell owns the rest, as ``tsmc_node`` did
for itself before it became the shell's first user:

- the contract's QoS, and a publisher history deep enough for a starved reader;
- stamp pairing: one sample is the ``encoders`` message and, for a rig with tachometers,
  the ``tachometers`` message of the same stamp (an encoder sample whose tachometer sample
  never came runs with the last tachometer reading, counted ``unpaired_samples``);
- one answer per sample, published on ``motor_voltage``, in the order of the samples; a
  law that must wait for something before its next answer (``mfc_node`` for the
  identifier's estimate in lock-step) holds the samples until :meth:`ready`;
- the stale-sample rule (``max_sample_age``: a backlog after a freeze is not answered);
- lock-step joining: the samples are taken only once ``motor_voltage`` reaches the plant
  (:class:`rotor_ros.links.LinkGate`; a law adds its own links), so that the plant has the
  first answer;
- the law told when the plant's watchdog held the motors (no answer for longer than
  ``motors_held_after``: its optional ``motors_held`` hook, :mod:`rotor_base.motors_held`,
  as the offline loops call it);
- diagnostics (``<node>: controller``), ``SCHED_FIFO`` (``realtime_priority``), and the
  clean exits of :func:`rotor_ros.runner.run_node`.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from rotor_base import contract
from rotor_base.motors_held import MotorsHeld, MotorsHeldParams
from rotor_base.protocols import Controller, ControllerOutputError, Sample, command_of
from rotor_base.rt_sched import SchedParams, apply_realtime_priority
from rotor_base.staleness import SampleAgeParams, is_stale
from rotor_base.stamps import msg_ns, msg_seconds, stamp_seconds
from rotor_ros.diagnostics import controller_diagnostics
from rotor_ros.links import PLANT_LINK, Heard, Link, LinkGate, PlantLinkParams
from rotor_ros.messages import pick
from rotor_ros.params import declare_and_load
from rotor_ros.qos import contract_qos


class ControllerShell(Node):
    """A controller node of ``rig`` around the law :meth:`make_law` builds.

    Parameters
    ----------
    name : str
        The node's name (``tsmc_node``, ``law_node``).
    rig : rotor_base.contract.RigContract
        The rig's contract: namespace, joints, command.
    law_params : sequence of (dataclass, prefix)
        The law's own parameter groups, declared and validated with the shell's
        (:func:`rotor_ros.params.declare_and_load`) and handed to :meth:`make_law`.
    hardware_id : str
        The diagnostics' ``hardware_id``.
    """

    def __init__(self, name: str, rig: contract.RigContract,
                 law_params: Sequence[tuple[type, str]] = (), hardware_id: str = "") -> None:
        super().__init__(name, namespace=rig.namespace,
                         automatically_declare_parameters_from_overrides=True)
        self.rig = rig
        self.hardware_id = hardware_id or name
        *loaded, sched, self.age, link, held = declare_and_load(
            self, [*law_params, (SchedParams, ""), (SampleAgeParams, ""),
                   (PlantLinkParams, ""), (MotorsHeldParams, "")])
        self.motors = MotorsHeld(held.motors_held_after)
        self.done, self.exit_code = False, 0      # read by rotor_ros.runner.run_node
        self.law: Controller = self.make_law(*loaded)
        self.counts = {"samples": 0, "bad_samples": 0, "saturated_samples": 0,
                       "unpaired_samples": 0, "stale_samples": 0, "unanswered_samples": 0,
                       "motors_held": 0}
        self._enc: JointState | None = None
        self._tach: JointState | None = None
        # Samples waiting for ready(), oldest first, and since when the oldest waits.
        self.held: deque[tuple[JointState, JointState | None]] = deque()
        self.held_since: float | None = None
        qos = contract_qos()
        pub_qos = contract_qos(contract.PUBLISHER_DEPTH)
        self.pub_cmd = self.create_publisher(Float64MultiArray, contract.TOPIC_MOTOR_VOLTAGE,
                                             pub_qos)
        self.make_publishers(pub_qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, contract.TOPIC_DIAGNOSTICS, qos)
        # The plant's word that its watchdog held the motors while our answers were lost on
        # the way (rotor_base.motors_held): samples flowed, so no gap shows it.
        self.sub_diag = self.create_subscription(DiagnosticArray, contract.TOPIC_DIAGNOSTICS,
                                                 self._on_diagnostics, qos)
        # The plant must have our answers from the first one on (rotor_ros.links): take
        # the samples (which the plant waits for) only once motor_voltage reaches it.
        self.gate = LinkGate(self, self.join_links(), self.join_timeout(link),
                             lambda: self._subscribe_samples(qos))
        self.create_timer(0.5, self._publish_diagnostics)
        self.last_status = "safe"
        self.last_sample: float | None = None
        self.scheduling = apply_realtime_priority(sched.realtime_priority, self.get_logger())
        topics = [contract.TOPIC_ENCODERS, *([contract.TOPIC_TACHOMETERS]
                                             if rig.tacho_joints else [])]
        self.get_logger().info("controller up, waiting for samples on " + " and ".join(
            self.resolve_topic_name(t) for t in topics))

    # ------------------------------------------------------------------ the law's hooks
    def make_law(self, *params: Any) -> Controller:
        """The law, from the validated ``law_params`` groups (one instance each)."""
        raise NotImplementedError

    def make_publishers(self, qos: QoSProfile) -> None:
        """Create the law's own publishers (a state topic), and any subscription that
        :meth:`join_links` names; none by default."""

    def publish_extra(self, enc: JointState, out: Any) -> None:
        """Publish what the law adds to its answer to ``enc`` (a state topic stamped
        with the sample); nothing by default."""

    def join_links(self) -> list[Link | Heard]:
        """What must be matched before the node takes the samples: ``motor_voltage``
        with the plant; a law adds the links its answers depend on (its writers that
        must reach a peer, its readers that must hear one: subscriptions made in
        :meth:`make_publishers`, which runs before the gate)."""
        return [Link(self.pub_cmd, PLANT_LINK, patient=True)]

    def join_timeout(self, link: PlantLinkParams) -> float:
        """How long [s] to wait for :meth:`join_links` before taking the samples anyway."""
        return link.plant_link_timeout

    def ready(self) -> bool:
        """Whether the oldest held sample may be answered now (always, by default)."""
        return True

    def before_law(self, stamp_ns: int) -> None:
        """Called before the law answers the sample stamped ``stamp_ns`` [ns]."""

    def extra_diagnostics(self) -> dict[str, str]:
        """Key-values the law adds to the node's diagnostics."""
        return {}

    # ------------------------------------------------------------------------ samples
    def _subscribe_samples(self, qos: QoSProfile) -> None:
        self.create_subscription(JointState, contract.TOPIC_ENCODERS, self._on_encoders, qos)
        if self.rig.tacho_joints:
            self.create_subscription(JointState, contract.TOPIC_TACHOMETERS, self._on_tacho,
                                     qos)

    def _on_encoders(self, msg: JointState) -> None:
        if not self.rig.tacho_joints:
            self._take(msg, None)
            return
        if self._enc is not None:
            # The tachometer sample of the pending encoder sample never came:
            # run on the pending one with the last tachometer reading.
            self.counts["unpaired_samples"] += 1
            self._take(self._enc, self._tach)
        self._enc = msg
        self._try_pair()

    def _on_tacho(self, msg: JointState) -> None:
        self._tach = msg
        self._try_pair()

    def _try_pair(self) -> None:
        if self._enc is not None and self._tach is not None and \
                self._enc.header.stamp == self._tach.header.stamp:
            enc, self._enc = self._enc, None
            self._take(enc, self._tach)

    def _take(self, enc: JointState, tach: JointState | None) -> None:
        self.held.append((enc, tach))
        self.drain()

    def drain(self) -> None:
        """Answer the held samples, oldest first, while :meth:`ready` (call it when what
        the law waited for has come)."""
        answered = False
        while self.held and self.ready():
            self._run(*self.held.popleft())
            answered = True
        if not self.held:
            self.held_since = None
        elif answered or self.held_since is None:
            self.held_since = time.monotonic()

    def answer_next(self) -> None:
        """Answer the oldest held sample now, ready or not (a law that gave up waiting),
        then the rest while ready."""
        if self.held:
            self.held_since = None
            self._run(*self.held.popleft())
            self.drain()

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if not status.name.endswith(": plant"):
                continue
            values = {kv.key: kv.value for kv in status.values}
            try:
                span = int(values.get("held_from", "0")), int(values.get("held_to", "0"))
            except ValueError:
                continue          # a driver's own words there: not a span
            if span[1] > 0:
                self.motors.plant_held(stamp_seconds(span[0]), stamp_seconds(span[1]))

    def _run(self, enc: JointState, tach: JointState | None) -> None:
        ns = msg_ns(enc.header.stamp)
        if is_stale(ns, time.time_ns(), self.age):
            # A backlog after a freeze: answering it would drive the rig on the past.
            self.counts["stale_samples"] += 1
            self.last_status = "stale"
            return
        self.before_law(ns)
        angles = pick(enc, self.rig.encoder_joints, "position")
        speeds: list[float] | None = []
        if self.rig.tacho_joints:
            speeds = (pick(tach, self.rig.tacho_joints, "velocity")
                      if tach is not None else None)
        t = msg_seconds(enc.header.stamp)
        # No answer for longer than the plant's watchdog time: the motors were off; the
        # law is told before it answers (rotor_base.motors_held; the offline loops alike).
        self.counts["motors_held"] += self.motors.before_answer(self.law, t)
        if angles is None or speeds is None:
            # A law that knows what to do with a bad sample (hold, or go safe) says so;
            # any other gets no call and the sample no answer.
            bad = getattr(self.law, "bad_sample", None)
            out = bad(t) if callable(bad) else None
            self.counts["bad_samples"] += out is None
        else:
            out = self.law.command_for(Sample(t, tuple(angles), tuple(speeds)))
        self._publish(enc, out)

    def _publish(self, enc: JointState, out: Any) -> None:
        self.counts["samples"] += 1
        self.last_sample = time.monotonic()
        if out is None:
            self.counts["unanswered_samples"] += 1
            return
        try:
            volts, saturated = command_of(out, msg_seconds(enc.header.stamp))
        except ControllerOutputError as err:
            # The law's bug, not the rig's: stop in one line (exit 1), as a bad
            # parameter stops a node in one line at start-up.
            self.get_logger().fatal(f"stopping: {err}")
            self.done, self.exit_code = True, 1
            return
        status = str(getattr(out, "status", "ok"))
        self.counts["bad_samples"] += status != "ok"
        self.counts["saturated_samples"] += bool(saturated)
        self.last_status = status
        self.pub_cmd.publish(Float64MultiArray(data=list(volts)))
        self.motors.answered(msg_seconds(enc.header.stamp))
        self.publish_extra(enc, out)

    def _publish_diagnostics(self) -> None:
        values = {k: str(v) for k, v in self.counts.items()}
        values.update(status=self.last_status, scheduling=self.scheduling)
        if not self.gate.joined:
            values["waiting_for"] = self.gate.waiting_for
        values.update(self.extra_diagnostics())
        listens = (contract.TOPIC_ENCODERS,
                   *((contract.TOPIC_TACHOMETERS,) if self.rig.tacho_joints else ()))
        self.pub_diag.publish(controller_diagnostics(
            self, self.hardware_id, self.last_sample, self.last_status, values,
            listens=listens))

