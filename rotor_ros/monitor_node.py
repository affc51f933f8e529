"""A node that watches a rig's topics during a run, for ``rig``'s summary."""

from __future__ import annotations

from collections.abc import Callable, Mapping

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from rotor_base import contract
from rotor_base.answers import AnswerPairing
from rotor_base.stamps import msg_ns
from rotor_ros.qos import contract_qos


class Monitor(Node):
    """Keeps every sample of some JointState topics, keyed by stamp [ns].

    Parameters
    ----------
    context : rclpy.context.Context
    namespace : str
        The rig's namespace.
    topics : mapping of str to str
        Topic name to the JointState field to keep (``position`` or ``velocity``).
    """

    def __init__(self, context: Context, namespace: str, topics: Mapping[str, str]) -> None:
        super().__init__("rig_monitor", namespace=namespace, context=context)
        qos = contract_qos(depth=1000)
        self.samples: dict[str, dict[int, list[float]]] = {t: {} for t in topics}
        self.commands = 0
        # Each command by the stamp of the sample it answers (motor_voltage carries no
        # stamp; rotor_base.answers): for a controller that has no state topic of its
        # own, the rows' voltages (rig --controller). Set to lock-step by the run.
        self.pairing = AnswerPairing(lockstep=False)
        for topic, field in topics.items():
            self.create_subscription(
                JointState, topic,
                lambda m, store=self.samples[topic], f=field, t=topic: self._store(
                    store, m, f, self.pairing.sample if t == contract.TOPIC_ENCODERS
                    else None), qos)
        self.create_subscription(Float64MultiArray, contract.TOPIC_MOTOR_VOLTAGE,
                                 self._on_cmd, qos)
        # The nodes' newest diagnostics, by status name: the run's counters (a lock-step
        # plant's timeouts, a waiting controller's) for the summary.
        self.diagnostics: dict[str, dict[str, str]] = {}
        self.create_subscription(DiagnosticArray, contract.TOPIC_DIAGNOSTICS,
                                 self._on_diagnostics, qos)
        # Not waited for before the plant starts: the plant publishes them (and every
        # node publishes diagnostics).
        self.plant_topics = (contract.TOPIC_ENCODERS, contract.TOPIC_TACHOMETERS,
                             contract.TOPIC_DIAGNOSTICS)

    def all_matched(self, recorder: str | None = None) -> bool:
        """Every subscription not fed by the plant has all its publishers matched.

        With ``recorder`` (a fully qualified node name), that node must also
        subscribe each of these topics, matched with all publishers.
        """
        for sub in self.subscriptions:
            if sub.topic_name.rsplit("/", 1)[-1] in self.plant_topics:
                continue
            infos = self.get_publishers_info_by_topic(sub.topic_name)
            if not infos or sub.get_publisher_count() < len(infos):
                return False
            if recorder is not None:
                subs = {f"{i.node_namespace.rstrip('/')}/{i.node_name}"
                        for i in self.get_subscriptions_info_by_topic(sub.topic_name)}
                if recorder not in subs:
                    return False
        return True

    @property
    def answers(self) -> dict[int, list[float]]:
        """Each command by the stamp [ns] of the sample it answered."""
        return self.pairing.answers

    def _on_cmd(self, msg: Float64MultiArray) -> None:
        self.commands += 1
        self.pairing.answer([float(v) for v in msg.data])

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            self.diagnostics[status.name] = {kv.key: kv.value for kv in status.values}

    def counter(self, key: str) -> int:
        """The sum of integer diagnostics ``key`` over the nodes that report it."""
        total = 0
        for values in self.diagnostics.values():
            try:
                total += int(values.get(key, "0"))
            except ValueError:
                continue
        return total

    @staticmethod
    def _store(into: dict[int, list[float]], msg: JointState, field: str,
               then: Callable[[int], None] | None) -> None:
        ns = msg_ns(msg.header.stamp)
        into[ns] = [float(v) for v in getattr(msg, field)]
        if then is not None:
            then(ns)


class MonitorSession:
    """The ``rig`` command's window on the graph: an rclpy context of its own, a
    :class:`Monitor` in it, spun by an ``EventsExecutor``.

    Parameters
    ----------
    domain_id : int
        ROS domain of the graph.
    namespace, topics
        As for :class:`Monitor`.
    """

    def __init__(self, domain_id: int, namespace: str, topics: Mapping[str, str]) -> None:
        from rclpy.experimental import EventsExecutor

        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.executor = EventsExecutor(context=self.context)
        self.monitor = Monitor(self.context, namespace, topics)
        self.executor.add_node(self.monitor)

    def spin_once(self, timeout: float) -> None:
        """Handle what has arrived, waiting at most ``timeout`` [s]."""
        self.executor.spin_once(timeout_sec=timeout)

    def close(self) -> None:
        """Stop the executor, destroy the monitor and shut the context down.

        In that order (rclpy's own): the executor first takes its message callbacks off
        the monitor's subscriptions, which Fast DDS's threads call into, before they are
        destroyed.
        """
        self.executor.shutdown(timeout_sec=5.0)
        self.monitor.destroy_node()
        rclpy.shutdown(context=self.context)
