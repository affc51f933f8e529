"""``bag_replay``: publish a recorded run's sensor topics on the topic contract.

    ros2 run rotor_plant bag_replay --ros-args -p bag:=runs/run \
        [-p rate:=1.0] [-p topics:=encoders,tachometers] [-p wait_for_subscribers:=1]

A plant back end made of a recording: the contract's sensor topics of every
rig in the bag (``encoders`` and, for the TRMS, ``tachometers``), under their
recorded names, with their original timing (receive times scaled by
``rate``; each topic in its recorded order), as the very bytes recorded. A
controller started against it runs as it would against the plant, open loop
(its commands go nowhere). The node exits when the bag is played (code 0); a
bag it cannot read (as ``bag_review``: foreign, damaged before its first
message, a topic without schema or of a type not installed) is one line and
exit code 2. Messages that do not decode are skipped with a warning, as
``bag_review`` skips them.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass

from rclpy.node import Node

from rotor_bag.delivery import delivery_times
from rotor_bag.reader import BagContents, BagError, checked_type, message_class, read_bag
from rotor_base import contract
from rotor_base.errors import ConfigError
from rotor_base.paramspec import spec
from rotor_ros.params import declare_and_load
from rotor_ros.qos import contract_qos
from rotor_ros.runner import run_node
from rotor_ros.serde import deserialize


@dataclass(frozen=True)
class ReplayParams:
    """What to play and how fast."""

    bag: str = spec("", "the bag to play (required): its folder or its .mcap file")
    rate: float = spec(1.0, "playback speed (1 = as recorded)", positive=True, high=1000.0)
    topics: str = spec("encoders,tachometers", "comma-separated contract topic names "
                       "(relative: each rig's namespace is prepended) or absolute names")
    wait_for_subscribers: int = spec(0, "start only once this many subscriptions match the "
                                     "first topic", low=0, high=1000)


def _decodable(bag: BagContents, topic: str) -> list[tuple[int, bytes]]:
    """``(log_time, bytes)`` of the messages on ``topic`` that decode as its type."""
    cls = message_class(checked_type(bag, topic))
    out = []
    for log, _, data in bag.messages[topic]:
        try:
            deserialize(data, cls)
        except Exception:  # the C type support raises anything on bad bytes
            bag.skipped[topic] = bag.skipped.get(topic, 0) + 1
            continue
        out.append((log, data))
    return out


class ReplayNode(Node):
    """Plays the selected topics of a bag once, then sets ``done``."""

    def __init__(self) -> None:
        super().__init__("bag_replay", automatically_declare_parameters_from_overrides=True)
        (self.params,) = declare_and_load(self, [(ReplayParams, "")])
        if not self.params.bag:
            raise ConfigError("parameter 'bag' is empty: expected the bag to play")
        try:
            bag = read_bag(self.params.bag)
        except BagError as err:
            raise ConfigError(str(err)) from err
        if not bag.complete:
            self.get_logger().warning(f"{self.params.bag} is incomplete ({bag.problem}); "
                                      "playing what was read")
        wanted = self._topics(bag.messages)
        if not wanted:
            raise ConfigError(f"bag '{self.params.bag}' has none of the topics "
                              f"{self.params.topics!r}")
        try:
            # What bag_review would read: every message decoded once (a bag whose
            # bytes lie is refused or its bad messages skipped, as there).
            decodable = {t: _decodable(bag, t) for t in wanted}
            classes = {t: message_class(bag.types[t]) for t in wanted}
        except BagError as err:
            raise ConfigError(f"bag '{self.params.bag}': {err}") from err
        if bag.undecodable:
            self.get_logger().warning(f"{self.params.bag}: {bag.undecodable} messages do not "
                                      "decode; skipping them")
        qos = contract_qos(depth=100)
        self.pubs = {t: self.create_publisher(classes[t], t, qos) for t in wanted}
        # Each topic in the order it was recorded (its log times may go back where
        # another recorder wrote the middleware's receive times: rotor_bag.delivery),
        # the topics interleaved by time; the sort is stable, so ties keep that order.
        self.queue = [(log, t, data) for t in wanted
                      for log, (_, data) in zip(delivery_times(m[0] for m in decodable[t]),
                                                decodable[t], strict=True)]
        self.queue.sort(key=lambda e: e[0])
        self.first = next(iter(self.pubs.values()))
        self.done = False
        self.published = 0
        self.t0_bag = self.queue[0][0] if self.queue else 0
        self.t0_wall: float | None = None
        self.finished_at: float | None = None
        self.create_timer(0.0005, self._tick)
        self.get_logger().info(f"playing {len(self.queue)} messages of {', '.join(wanted)}")

    def _topics(self, available: dict[str, list]) -> list[str]:
        out = []
        for name in (n.strip() for n in self.params.topics.split(",") if n.strip()):
            if name.startswith("/"):
                out += [name] if name in available else []
                continue
            for rig in (contract.TRMS, contract.HELI3DOF):
                full = f"{rig.namespace}/{name}"
                if available.get(full):
                    out.append(full)
        return out

    def _tick(self) -> None:
        if self.done:
            return
        if self.t0_wall is None:
            if self.first.get_subscription_count() < self.params.wait_for_subscribers:
                return
            self.t0_wall = time.monotonic()
        now_ns = self.t0_bag + (time.monotonic() - self.t0_wall) * self.params.rate * 1e9
        while self.published < len(self.queue) and self.queue[self.published][0] <= now_ns:
            _, topic, data = self.queue[self.published]
            self.pubs[topic].publish(data)
            self.published += 1
        if self.published == len(self.queue):
            # Leave the publishers up a moment: reliable samples still in flight
            # would be lost with them.
            if self.finished_at is None:
                self.finished_at = time.monotonic()
                self.get_logger().info(f"played {self.published} messages")
            elif time.monotonic() - self.finished_at > 1.0:
                self.done = True


def main(args: Sequence[str] | None = None) -> None:
    """Entry point of ``bag_replay``."""
    sys.exit(run_node(ReplayNode, args))


if __name__ == "__main__":
    main()
