"""The helicopter's example LQR as a plain rclpy node, written from docs/contract.md alone
(no kit): the helicopter's twin of ``examples/trms_lqr_node.py``.

    PYTHONPATH=. rig heli3dof --controller "python examples/heli_lqr_node.py" --mode lockstep

What any node needs to be a controller of the helicopter: subscribe ``encoders``
(RELIABLE, VOLATILE: the plant starts once the node that publishes ``motor_voltage``
subscribes them; the rig has no tachometers), answer each sample once with
``motor_voltage`` (``data = [front, back]`` in V; the samples subscribed only once the
plant's reader of ``motor_voltage`` is matched, so that the first answer reaches it), and
track the scenario's reference,
which the graph publishes on ``reference`` (``reference_node``: one JointState per
sample, stamped with it, the reference model's elevation and travel in ``position``,
their rates in ``velocity``; TRANSIENT_LOCAL, so a reader that matched late still gets
the first). This node pairs the two by stamp and answers a sample once its reference
has come, so in lock-step it waits for it; it knows nothing of the reference model.
``examples/heli_lqr.py`` is the same law on the controller kit (``heli_law_node``, which
computes the reference itself); this is the long way, for a node that cannot use the
kit.
"""

from __future__ import annotations

import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from examples.heli_lqr import HeliLqr
from examples.joining import join_when_the_plant_hears
from rotor_base import contract
from rotor_base.protocols import ControllerContext, Sample


def _stamp(msg: JointState) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


class HeliLqrNode(Node):
    """Answers each encoder sample with the LQR's command, once its reference is here."""

    def __init__(self) -> None:
        super().__init__("lqr_node", namespace="/heli3dof")
        ts = float(self.declare_parameter("sample_period", 0.002).value)
        ctx = ControllerContext("heli3dof", contract.HELI3DOF, ts,
                                contract.HELI3DOF.voltage_limits, (0.0, 0.0, 0.0))
        self.law = HeliLqr(ctx)
        # Samples and references not yet answered, by stamp [ns].
        self.samples: dict[int, JointState] = {}
        self.refs: dict[int, JointState] = {}
        self.last = -1
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        ref_qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub = self.create_publisher(Float64MultiArray, "motor_voltage", qos)
        self.create_subscription(JointState, "reference", self.on_reference, ref_qos)
        join_when_the_plant_hears(self, self.pub, lambda: self.create_subscription(
            JointState, "encoders", self.on_encoders, qos))

    def on_encoders(self, msg: JointState) -> None:
        """A sample: answered when its reference is here."""
        self.samples[_stamp(msg)] = msg
        self.answer()

    def on_reference(self, msg: JointState) -> None:
        """The reference of a sample."""
        self.refs[_stamp(msg)] = msg
        self.answer()

    def answer(self) -> None:
        """One answer per sample that has its reference, oldest first."""
        for ns in sorted(self.samples.keys() & self.refs.keys()):
            msg, ref = self.samples.pop(ns), self.refs.pop(ns)
            names = list(msg.name)
            angles = tuple(msg.position[names.index(j)]
                           for j in contract.HELI3DOF.encoder_joints)
            t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            out = self.law.command_with(Sample(t, angles), ref.position, ref.velocity)
            self.pub.publish(Float64MultiArray(data=list(out.voltage)))
            self.last = ns
        # In real time a sample or its reference can be lost: what is older than the
        # newest sample answered can no longer be answered.
        self.samples = {k: v for k, v in self.samples.items() if k > self.last}
        self.refs = {k: v for k, v in self.refs.items() if k > self.last}


def main() -> None:
    """Init, spin, clean exit on Ctrl-C or shutdown (the rclpy pattern)."""
    rclpy.init(args=sys.argv)
    node = HeliLqrNode()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
