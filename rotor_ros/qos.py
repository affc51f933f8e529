"""QoS of the topic contract (docs/contract.md)."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from rotor_base import contract


def contract_qos(depth: int = contract.QOS_DEPTH) -> QoSProfile:
    """QoS of every contract topic: reliable, keep-last ``depth``, volatile.

    Readers take the default depth; the nodes' publishers
    ``contract.PUBLISHER_DEPTH`` (see there).
    """
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def reference_qos() -> QoSProfile:
    """QoS of the helicopter's ``reference`` topic: the contract's, keep-last
    ``contract.PUBLISHER_DEPTH``, and transient local, so that a reader matched late
    still receives the reference from the first sample on (a lock-step controller waits
    for the reference of each sample it answers)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=contract.PUBLISHER_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
