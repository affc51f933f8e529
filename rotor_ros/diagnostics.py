"""The controllers' diagnostics: one status, its level from the samples' freshness."""

from __future__ import annotations

import time
from collections.abc import Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from rotor_base import contract

# A controller that has had no sample for this long reports it (wall seconds).
STALE_AFTER = 0.5
# A controller that never had a sample says where it listens after this long [s].
NO_SAMPLE_WARNING = 5.0


def data_status(last_sample: float | None, last_status: str, now: float) -> tuple[int, str]:
    """Diagnostic level and message of a sample-driven controller.

    ``last_sample``: ``time.monotonic()`` of the last sample (None: none yet).
    Without samples the controller sends nothing, and the plant's watchdog
    turns the motors off; this makes the silence visible.
    """
    if last_sample is None:
        return DiagnosticStatus.WARN, "no_data: no sample received yet"
    if now - last_sample > STALE_AFTER:
        return DiagnosticStatus.WARN, f"no_data: no sample for {now - last_sample:.1f} s"
    level = DiagnosticStatus.OK if last_status == "ok" else DiagnosticStatus.WARN
    return level, last_status


def controller_diagnostics(node: Node, hardware_id: str, last_sample: float | None,
                           last_status: str, values: dict[str, str],
                           listens: Sequence[str] = ()) -> DiagnosticArray:
    """The ``DiagnosticArray`` a controller node publishes: one status named
    ``"<node>: controller"``, its level and message from :func:`data_status`,
    ``values`` as key-values, stamped with the node's clock now. ``listens``: the sample
    topics (relative names) of a node that has not subscribed them yet (it waits to join,
    rotor_ros.links); the warning for a node without samples names them with its
    subscriptions."""
    level, message = data_status(last_sample, last_status, time.monotonic())
    # One status word: the key says what the message says (no_data, not the
    # last sample's "ok" or the start-up "safe").
    values = {**values, "status": message.split(":", 1)[0]}
    now = time.monotonic()
    since = getattr(node, "rotor_diagnostics_since", None)
    if since is None:
        node.rotor_diagnostics_since = since = now  # type: ignore[attr-defined]
    if last_sample is None and now - since > NO_SAMPLE_WARNING:
        # What it listens to for samples: not the diagnostics it hears for the plant's word.
        diag = node.resolve_topic_name(contract.TOPIC_DIAGNOSTICS)
        topics = ", ".join(sorted(({s.topic_name for s in node.subscriptions} - {diag})
                                  | {node.resolve_topic_name(t) for t in listens}))
        node.get_logger().warning(f"no sample yet on {topics}: is a plant or a rig driver "
                                  f"running in namespace '{node.get_namespace()}'?", once=True)
    msg = DiagnosticArray(status=[DiagnosticStatus(
        level=level, name=f"{node.get_name()}: controller", message=message,
        hardware_id=hardware_id, values=[KeyValue(key=k, value=v) for k, v in values.items()])])
    msg.header.stamp = node.get_clock().now().to_msg()
    return msg
