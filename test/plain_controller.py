"""A user's controller as a plain rclpy node, written from docs/contract.md alone (no kit):
for the tests of ``rig --controller``. ``python plain_controller.py HOW``:

- ``hold``: answers every sample with the hover guess, 1 V main, 0 V tail (a bad
  controller, but a well-behaved node);
- ``short``: answers every sample with one entry instead of two (wrong length);
- ``silent``: publishes ``motor_voltage`` (so the plant starts) but never answers;
- ``stray``: not a controller but what a `ros2 topic pub` left running is: [2.5, 2.5] V
  on ``motor_voltage`` at 50 Hz, whatever the samples.
"""

from __future__ import annotations

import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

ANSWERS = {"hold": [1.0, 0.0], "short": [1.0], "silent": None, "stray": [2.5, 2.5]}


class Plain(Node):
    def __init__(self, how: str) -> None:
        super().__init__("plain_controller")
        self.answer = ANSWERS[how]
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.pub = self.create_publisher(Float64MultiArray, "motor_voltage", qos)
        if how == "stray":
            self.create_timer(0.02, lambda: self.pub.publish(
                Float64MultiArray(data=ANSWERS["stray"])))
            return
        self.create_subscription(JointState, "encoders", self.on_sample, qos)
        # Unused here, but the contract's: the plant starts once the node that commands
        # the motors subscribes every sample topic (docs/contract.md).
        self.create_subscription(JointState, "tachometers", lambda msg: None, qos)

    def on_sample(self, msg: JointState) -> None:
        del msg
        if self.answer is not None:
            self.pub.publish(Float64MultiArray(data=self.answer))


def main() -> None:
    how = sys.argv[1]
    rclpy.init(args=sys.argv)
    node = Plain(how)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
