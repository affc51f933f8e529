"""The example LQR as a plain rclpy node, written from docs/contract.md alone (no kit).

    PYTHONPATH=. python examples/trms_lqr_node.py --ros-args -p pitch_offset:=0.0
    PYTHONPATH=. rig trms --controller "python examples/trms_lqr_node.py" --mode lockstep

What any node needs to be a controller of the rig: subscribe ``encoders`` and
``tachometers`` (RELIABLE, VOLATILE: the plant starts once the node that publishes
``motor_voltage`` subscribes both), pair them by stamp, answer each sample once with
``motor_voltage`` (``data = [main, tail]`` in V); subscribe the samples only once the
plant's reader of ``motor_voltage`` is matched, so that the first answer reaches it.
``examples/trms_lqr.py`` does the same through the controller kit in a dozen lines; this
is the long way, for a node that cannot use the kit (another language, an existing node).
"""

from __future__ import annotations

import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from examples.joining import join_when_the_plant_hears
from examples.trms_lqr import TrmsLqr
from rotor_base import contract
from rotor_base.protocols import ControllerContext, Sample


class LqrNode(Node):
    """Pairs each encoder sample with the tachometer sample of the same stamp and answers
    it with the LQR's command."""

    def __init__(self) -> None:
        super().__init__("lqr_node", namespace="/trms")
        pitch = self.declare_parameter("pitch_offset", 0.0).value
        yaw = self.declare_parameter("yaw_offset", 0.0).value
        ts = self.declare_parameter("sample_period", 0.002).value
        ctx = ControllerContext("trms", contract.TRMS, float(ts),
                                contract.TRMS.voltage_limits, (float(pitch), float(yaw)))
        self.law = TrmsLqr(ctx)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.pub = self.create_publisher(Float64MultiArray, "motor_voltage", qos)
        self.encoders: dict[tuple[int, int], JointState] = {}
        self.tachometers: dict[tuple[int, int], JointState] = {}
        join_when_the_plant_hears(self, self.pub, lambda: (
            self.create_subscription(JointState, "encoders", self.on_encoders, qos),
            self.create_subscription(JointState, "tachometers", self.on_tachometers, qos)))

    def on_encoders(self, msg: JointState) -> None:
        """An encoder sample: answered once its tachometer sample is here."""
        self._pair(msg, self.encoders, self.tachometers, encoder_first=True)

    def on_tachometers(self, msg: JointState) -> None:
        """A tachometer sample: answered once its encoder sample is here."""
        self._pair(msg, self.tachometers, self.encoders, encoder_first=False)

    def _pair(self, msg: JointState, mine: dict, other: dict, encoder_first: bool) -> None:
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        partner = other.pop(key, None)
        if partner is None:
            mine.clear()              # an older sample whose partner never came is dropped
            mine[key] = msg
            return
        enc, tach = (msg, partner) if encoder_first else (partner, msg)
        angles = [enc.position[list(enc.name).index(j)] for j in contract.TRMS.encoder_joints]
        speeds = [tach.velocity[list(tach.name).index(j)] for j in contract.TRMS.tacho_joints]
        t = key[0] + key[1] * 1e-9
        out = self.law.command_for(Sample(t, tuple(angles), tuple(speeds)))
        self.pub.publish(Float64MultiArray(data=list(out.voltage)))


def main() -> None:
    """Init, spin, clean exit on Ctrl-C or shutdown (the rclpy pattern)."""
    rclpy.init(args=sys.argv)
    node = LqrNode()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
