"""Lock-step links between nodes: a node joins the run only once its messages reach its peer.

A lock-step handshake that runs through two nodes (the model-following controller waits
for the identifier's verdict on each sample, the identifier pairs each sample with the
controller's answer) loses a message published before the writer has matched the
peer's reader: the topics are volatile, so a writer does not send a late-matched reader
what it published before. The plant waits only for the readers of its own samples; it
cannot see whether two other nodes have matched each other. Measured: on a loaded machine
the identifier's first verdicts reached nobody, the controller held its answers, and
the plant, past its ``lockstep_timeout``, advanced without them; the answers were
applied one sample late and the run left ``rotor_sim``'s rows at 0.2 s.

:class:`LinkGate` is what each node of such a link does instead: it subscribes the
samples (which the plant waits for) only once each of its writers on the link is
matched by the peer (a node known by another topic it has), or after ``timeout`` s.

The controller's own answer has the same race: the plant starts once the controller's
readers of its samples are matched, and the controller's command writer may match the
plant's reader only later, so the first answer reached nobody and the plant waited its
``lockstep_timeout`` for it (10 s at load 7, then the run was one sample late). Each of
our controllers therefore gates its samples on :data:`PLANT_LINK` too
(:class:`PlantLinkParams`).

A writer's match is one side of it. Discovery runs on each side apart, so a writer can
count a reader that has not yet matched the writer back; the reader drops what comes
from a writer it does not know, and a volatile reader does not ask for it again once it
does. Measured: in a loaded suite the identifier never heard the controller's first
``mfc_state``, although the controller's writer counted its reader; the identifier held
each later sample for it, and the controller waited 5 s for 49 verdicts in a row. A
node of a link therefore also waits for its own readers of the peer's messages
(:class:`Heard`): the node can see its reader's side, and the peer its writer's.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rclpy.subscription import Subscription

from rotor_base import contract
from rotor_base.paramspec import spec

# Checks of the links [s], and how many consecutive ones must pass: a match seen once
# may still be settling (as the plant's own wait for its controller).
_PERIOD = 0.01
_STEADY = 3
_LOG_PERIOD = 2.0


@dataclass(frozen=True)
class PlantLinkParams:
    """How long a controller waits for its command writer to reach the plant."""

    plant_link_timeout: float = spec(
        5.0, "wall seconds a controller waits, once a publisher of encoders exists and "
        "before it subscribes the samples, until that plant subscribes its motor_voltage "
        "and the match is made; then it joins anyway, with a warning (a bag replay, which "
        "takes no commands). While no publisher of encoders exists it waits without limit",
        low=0.0, high=600.0)


# The topic that names the plant: its publisher is the plant, and only it.
PLANT_LINK = contract.TOPIC_ENCODERS


def fqn(namespace: str, name: str) -> str:
    """Fully qualified node name from the graph's ``node_namespace`` and ``node_name``."""
    return f"{namespace.rstrip('/')}/{name}"


@dataclass(frozen=True)
class Link:
    """A writer that must reach the peer: the nodes that publish ``peer_topic``.

    Attributes
    ----------
    writer : rclpy.publisher.Publisher
        The node's publisher (reliable, volatile).
    peer_topic : str
        A topic (relative to the node's namespace) that the peer, and only it, publishes:
        ``mfc_state`` names the controller, ``rls_estimates`` the identifier.
    patient : bool
        While no peer exists, wait for one without limit (the gate's ``timeout`` runs from
        when it appears). The plant: nothing it sends can be lost before it exists, and
        ``rig`` (or a user) starts it after the controller, later than any timeout on a
        loaded machine.
    """

    writer: Publisher
    peer_topic: str
    patient: bool = False


@dataclass(frozen=True)
class Heard:
    """A reader that must hear the peer: matched with every writer of its topic that can
    match it, among them one of the nodes that publish ``peer_topic``.

    Attributes
    ----------
    reader : rclpy.subscription.Subscription
        The node's subscription (reliable, volatile) of the peer's messages.
    peer_topic : str
        As :attr:`Link.peer_topic`.
    patient : bool
        As :attr:`Link.patient`.
    """

    reader: Subscription
    peer_topic: str
    patient: bool = False


def type_name(msg_type: type) -> str:
    """A message class's ROS type name, as the graph gives it: ``sensor_msgs/msg/JointState``."""
    return f"{msg_type.__module__.split('.')[0]}/msg/{msg_type.__name__}"


def link_peers(node: Node, link: Link | Heard) -> set[str]:
    """Fully qualified names of the nodes (other than ``node``) that publish the peer topic."""
    peers = {fqn(i.node_namespace, i.node_name) for i in
             node.get_publishers_info_by_topic(node.resolve_topic_name(link.peer_topic))}
    peers.discard(node.get_fully_qualified_name())
    return peers


def link_missing(node: Node, link: Link | Heard) -> str:
    """What the link still lacks ('' if nothing).

    :class:`Link`: the writer must have a subscription from a node that publishes
    ``peer_topic``, and be matched with every reader of its topic that can match it (a
    transient-local reader never matches a volatile writer: not waited for).
    :class:`Heard`: the reader must have a writer of its type from such a node, and be
    matched with every writer of its topic that can match it (a best-effort writer or one
    of another type never matches a reliable reader: not waited for).
    """
    peers = link_peers(node, link)
    if not peers:
        return f"a publisher of {node.resolve_topic_name(link.peer_topic)}"
    if isinstance(link, Heard):
        return _reader_missing(node, link.reader, peers)
    topic = link.writer.topic_name
    readers = [i for i in node.get_subscriptions_info_by_topic(topic)
               if i.qos_profile.durability != DurabilityPolicy.TRANSIENT_LOCAL]
    names = {fqn(i.node_namespace, i.node_name) for i in readers}
    if not peers & names:
        return f"{', '.join(sorted(peers))} to subscribe {topic}"
    if link.writer.get_subscription_count() < len(readers):
        return f"the matches of {topic}"
    return ""


def _reader_missing(node: Node, reader: Subscription, peers: set[str]) -> str:
    topic = reader.topic_name
    ours = type_name(reader.msg_type)
    writers = [i for i in node.get_publishers_info_by_topic(topic)
               if i.topic_type == ours
               and i.qos_profile.reliability != ReliabilityPolicy.BEST_EFFORT]
    names = {fqn(i.node_namespace, i.node_name) for i in writers}
    if not peers & names:
        return f"{', '.join(sorted(peers))} to publish {topic} ({ours})"
    if reader.get_publisher_count() < len(writers):
        return f"our reader of {topic} to match its writers"
    return ""


class LinkGate:
    """Calls ``join`` once every link reaches its peer (steadily), or ``timeout`` s after
    the peers of the patient links exist.

    Parameters
    ----------
    node : rclpy.node.Node
    links : sequence of Link or Heard
    timeout : float
        Wall seconds after which ``join`` is called anyway, with a warning (the peer is
        not running: the node must not hold the rig for good).
    join : callable
        What the node does then (subscribe the samples).
    """

    def __init__(self, node: Node, links: Sequence[Link | Heard], timeout: float,
                 join: Callable[[], None]) -> None:
        self.node = node
        self.links = tuple(links)
        self.timeout = timeout
        self._join = join
        self.waiting_for = ""
        self.joined = False
        self.timed_out = False
        self._steady = 0
        self._since = time.monotonic()
        self._logged = self._since
        self._timer = node.create_timer(_PERIOD, self._check)

    def _check(self) -> None:
        if self.joined:
            # A tick queued before the timer was destroyed (the EventsExecutor queues a
            # late timer's expirations, as after a freeze) must not join a second time:
            # a second subscription answered each later sample twice (837 answers to a
            # plant's 500 samples in a loaded suite).
            return
        states = [(lk, link_missing(self.node, lk)) for lk in self.links]
        missing = next((m for _, m in states if m), "")
        self._steady = 0 if missing else self._steady + 1
        self.waiting_for = missing
        now = time.monotonic()
        if any(m and lk.patient and not link_peers(self.node, lk) for lk, m in states):
            self._since = now            # a patient link's peer is not there yet: no clock
        if self._steady >= _STEADY:
            self._open(False)
        elif missing and now - self._since > self.timeout:
            self.node.get_logger().warning(
                f"joining the graph: no {missing} within {self.timeout:g} s: joining "
                "without it (its first messages may be lost; a lock-step run may not be "
                "deterministic)")
            self._open(True)
        elif missing and now - self._logged > _LOG_PERIOD:
            self._logged = now
            # In both modes: the first answer must reach the plant (not only in lock-step).
            self.node.get_logger().info(f"joining the graph: waiting for {missing}")

    def _open(self, timed_out: bool) -> None:
        self.node.destroy_timer(self._timer)
        self.joined, self.timed_out, self.waiting_for = True, timed_out, ""
        self._join()
