"""Subscribe to every topic of the graph as raw CDR, matching each publisher's QoS.

Shared by the recorder and the Foxglove bridge. A topic is subscribed once it
has a publisher, so that the subscription's QoS can be adapted to the offers,
as rosbag2 does: reliable only if every publisher is reliable (a reliable
reader does not match a best-effort writer), transient-local only if every
publisher is. New topics are picked up at each discovery tick.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription

from rotor_bag.msgdefs import DefinitionError, message_class
from rotor_bag.writer import QosDescription
from rotor_base.errors import ConfigError
from rotor_base.paramspec import spec

# Called with (topic, ros_type, cdr bytes, message info).
Sink = Callable[[str, str, bytes, dict[str, Any]], None]

# Messages a callback takes from its reader after the one it was called with (bounded, so
# that timers and the other topics are served in between).
DRAIN_MAX = 200


@dataclass(frozen=True)
class TapParams:
    """Which topics to take and how deep the readers' histories are."""

    topics: str = spec("", "comma-separated topic names to take (empty: every topic)")
    regex: str = spec("", "also take topics whose name matches this regular expression")
    exclude: str = spec("", "leave out topics whose name matches this regular expression")
    discovery_period: float = spec(0.2, "how often to look for new topics [s]",
                                   positive=True, high=60.0)
    depth: int = spec(20000, "history depth of each reader (a slow disk or a burst is "
                      "absorbed, not dropped)", low=1, high=10_000_000)

    def __post_init__(self) -> None:
        for name in ("regex", "exclude"):
            try:
                re.compile(getattr(self, name))
            except re.error as err:
                raise ConfigError(f"parameter '{name}' = {getattr(self, name)!r}: not a "
                                  f"regular expression ({err})") from err

    def wants(self, topic: str) -> bool:
        """Whether ``topic`` is selected."""
        if self.exclude and re.search(self.exclude, topic):
            return False
        names = {t.strip() for t in self.topics.split(",") if t.strip()}
        if not names and not self.regex:
            return True
        return topic in names or bool(self.regex and re.search(self.regex, topic))


def describe_qos(qos: QoSProfile) -> QosDescription:
    """A publisher's QoS (as discovery reports it) in rosbag2's terms."""
    def name(policy: Any) -> str:
        return str(policy.name).lower() if hasattr(policy, "name") else str(policy)

    def ns(d: Any) -> int:
        value = getattr(d, "nanoseconds", 0)
        return int(value) if value else 9_223_372_036_854_775_807

    return QosDescription(history=name(qos.history), depth=int(qos.depth),
                          reliability=name(qos.reliability), durability=name(qos.durability),
                          liveliness=name(qos.liveliness), deadline_ns=ns(qos.deadline),
                          lifespan_ns=ns(qos.lifespan),
                          lease_ns=ns(qos.liveliness_lease_duration))


def adapted_qos(offers: list[QoSProfile], depth: int) -> QoSProfile:
    """The reader QoS that matches every offer and loses the least."""
    reliable = all(o.reliability == ReliabilityPolicy.RELIABLE for o in offers)
    latched = all(o.durability == DurabilityPolicy.TRANSIENT_LOCAL for o in offers)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE)


class TopicTap:
    """Discovers topics on behalf of ``node`` and feeds their raw messages to ``sink``.

    ``on_new_topic(topic, ros_type, offers, type_hash)`` is called before the
    first message of a topic; it returns False to skip the topic.
    """

    def __init__(self, node: Node, params: TapParams, sink: Sink,
                 on_new_topic: Callable[[str, str, list[QoSProfile], str], bool], *,
                 with_info: bool = True) -> None:
        self.node = node
        # The message info (receive and source times) comes only with the standard
        # executor; the EventsExecutor calls back with the message alone.
        self.with_info = with_info
        self.params = params
        self.sink = sink
        self.on_new_topic = on_new_topic
        self.subscribed: dict[str, str] = {}
        self.skipped: set[str] = set()
        self._own = node.get_fully_qualified_name()
        node.create_timer(params.discovery_period, self.discover)

    def discover(self) -> None:
        """Subscribe the selected topics that have appeared since the last call."""
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self.subscribed or topic in self.skipped or not self.params.wants(topic):
                continue
            infos = [i for i in self.node.get_publishers_info_by_topic(topic)
                     if f"{i.node_namespace.rstrip('/')}/{i.node_name}" != self._own]
            if not infos:
                continue                    # no publisher yet: its QoS is unknown
            ros_type = types[0]
            offers = [i.qos_profile for i in infos]
            type_hash = str(getattr(infos[0], "topic_type_hash", "") or "")
            try:
                msg_class = message_class(ros_type)
            except DefinitionError as err:
                self.node.get_logger().warning(f"not taking '{topic}': {err}")
                self.skipped.add(topic)
                continue
            if not self.on_new_topic(topic, ros_type, offers, type_hash):
                self.skipped.add(topic)
                continue
            held: list[Subscription] = []
            if self.with_info:
                def callback(data: bytes, info: dict[str, Any], t: str = topic,
                             r: str = ros_type, sub: list[Subscription] = held) -> None:
                    self.sink(t, r, data, info)
                    self._drain(sub[0], t, r)
            else:
                def callback(data: bytes, t: str = topic,  # type: ignore[misc]
                             r: str = ros_type) -> None:
                    self.sink(t, r, data, {})
            held.append(self.node.create_subscription(
                msg_class, topic, callback,  # type: ignore[arg-type]
                adapted_qos(offers, self.params.depth), raw=True))
            self.subscribed[topic] = ros_type

    def _drain(self, sub: Subscription, topic: str, ros_type: str) -> None:
        """Take what else the reader holds, at most :data:`DRAIN_MAX` messages.

        The standard executor (the one that passes the message info) takes one
        message per wake-up and rebuilds its wait set each time, which cost the
        recorder ten times what writing the bag did (0.55 ms a message,
        measured): taking the backlog here makes one wake-up serve many.
        """
        for _ in range(DRAIN_MAX):
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
            if taken is None:
                return
            self.sink(topic, ros_type, taken[0], dict(taken[1]))

