"""What a plain rclpy controller does before it takes the samples (docs/contract.md,
lock-step): the examples' nodes share it.

The plant starts sending samples once the controller's sample readers match its writers.
The controller's ``motor_voltage`` writer may match the plant's reader later, and an
answer sent before that reaches nobody: the plant then waits its ``lockstep_timeout`` for
it. So the node creates its sample subscriptions only once every reader of
``motor_voltage``, the plant's among them, is matched by its publisher.
"""

from __future__ import annotations

from collections.abc import Callable

from rclpy.node import Node
from rclpy.publisher import Publisher


def join_when_the_plant_hears(node: Node, publisher: Publisher,
                              subscribe: Callable[[], object]) -> None:
    """Call ``subscribe`` (which creates the sample subscriptions) once every reader of
    ``publisher``'s topic is matched by it and one of them is the plant's (a node that
    publishes ``encoders``); checked every 10 ms."""
    def check() -> None:
        plant = {(i.node_namespace, i.node_name) for i in
                 node.get_publishers_info_by_topic(node.resolve_topic_name("encoders"))}
        readers = {(i.node_namespace, i.node_name) for i in
                   node.get_subscriptions_info_by_topic(publisher.topic_name)}
        if plant & readers and publisher.get_subscription_count() >= len(readers):
            timer.cancel()
            subscribe()
    timer = node.create_timer(0.01, check)
