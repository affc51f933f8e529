"""Waiting for a controller before a plant starts its run: shared by the emulated
plant node and drivers whose rig clock starts on request (the UDP example).

A plant that starts sampling before its controller (and any observer or
recorder) is matched loses the first samples to them, and with them the start
of the run that the figures are measured from.
"""

from __future__ import annotations

import time
from typing import Any

from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from rotor_base import contract
from rotor_driver.shell_node import PlantShell

# How often the reason for waiting is logged [s of wall time].
_WAIT_LOG_PERIOD = 2.0


class ControllerWait(PlantShell):
    """A plant shell that can tell whether a controller is connected. Set
    ``await_subscribers`` (comma-separated fully qualified node names that must
    subscribe the samples too) before asking."""

    def __init__(self, name: str, rig_contract: contract.RigContract) -> None:
        super().__init__(name, rig_contract)
        self.await_subscribers = ""
        self.waiting_for = ""
        self._connected_ticks = 0
        self._last_wait_log = 0.0
        self._ignored: set[tuple[str, str]] = set()

    def controller_connected(self) -> bool:
        """A node that commands the motors subscribes the samples, all matched.

        Graph information and endpoint matching arrive separately in DDS; both
        are checked so that the first sample is not lost to a half-made match.
        Endpoints whose QoS can never match the plant's (a best-effort
        ``motor_voltage`` publisher, a transient-local sample subscriber) are
        left out and reported, not waited for. ``waiting_for`` says what is missing.
        """
        cmd_topic = self.resolve_topic_name(contract.TOPIC_MOTOR_VOLTAGE)
        cmd_pubs = [i for i in self.get_publishers_info_by_topic(cmd_topic)
                    if self._compatible(i, cmd_topic, "publishes",
                                        i.qos_profile.reliability
                                        != ReliabilityPolicy.BEST_EFFORT,
                                        "BEST_EFFORT, the plant subscribes RELIABLE")]
        commanders = {(i.node_namespace, i.node_name) for i in cmd_pubs}
        if not commanders:
            return self._waiting(f"a publisher on {cmd_topic} (RELIABLE)")
        if self.sub_cmd.get_publisher_count() < len(cmd_pubs):
            return self._waiting(f"the match of {cmd_topic} with {self._names(commanders)}")
        pubs = [self.pub_encoders] + ([self.pub_tacho] if self.pub_tacho else [])
        required = [n.strip() for n in self.await_subscribers.split(",") if n.strip()]
        for pub in pubs:
            subs = [i for i in self.get_subscriptions_info_by_topic(pub.topic_name)
                    if self._compatible(i, pub.topic_name, "subscribes",
                                        i.qos_profile.durability
                                        != DurabilityPolicy.TRANSIENT_LOCAL,
                                        "TRANSIENT_LOCAL, the plant publishes VOLATILE")]
            if not any((i.node_namespace, i.node_name) in commanders for i in subs):
                return self._waiting(f"a subscriber of {pub.topic_name} among "
                                     f"{self._names(commanders)}")
            present = {f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in subs}
            missing = [name for name in required if name not in present]
            if missing:
                return self._waiting(f"{', '.join(missing)} to subscribe {pub.topic_name} "
                                     "(await_subscribers)")
            if pub.get_subscription_count() < len(subs):
                return self._waiting(f"the matches of {pub.topic_name}")
        self.waiting_for = ""
        return True

    @staticmethod
    def _names(nodes: set[tuple[str, str]]) -> str:
        return ", ".join(sorted(f"{ns.rstrip('/')}/{n}" for ns, n in nodes))

    def _compatible(self, info: Any, topic: str, verb: str, ok: bool, why: str) -> bool:
        if not ok:
            who = f"{info.node_namespace.rstrip('/')}/{info.node_name}"
            if (who, topic) not in self._ignored:
                self._ignored.add((who, topic))
                self.get_logger().warning(f"not waiting for {who}: it {verb} {topic} {why} "
                                          "(QoS incompatible, it can never match)")
        return ok

    def _waiting(self, what: str) -> bool:
        self.waiting_for = what
        now = time.monotonic()
        if now - self._last_wait_log > _WAIT_LOG_PERIOD:
            self._last_wait_log = now
            self.get_logger().info(f"waiting for {what}")
        return False

    def _connected_steadily(self) -> bool:
        # Three consecutive 10 ms checks: a match seen once may still be settling.
        self._connected_ticks = self._connected_ticks + 1 if self.controller_connected() else 0
        return self._connected_ticks >= 3

